# qm_common: config, joint order, statistics (no LCM). qm_process: LCM process plumbing.
add_library(qm_common src/config.cpp src/robot_config.cpp)
target_include_directories(qm_common PUBLIC include)
target_link_libraries(qm_common PUBLIC tomlplusplus::tomlplusplus)

add_library(qm_process src/process.cpp)
target_link_libraries(qm_process PUBLIC qm_common qm_lcmtypes)

qm_add_gtest(common_test SOURCES test/config_test.cpp test/window_stats_test.cpp LIBS qm_common)
