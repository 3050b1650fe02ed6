# qm_common: config, joint order, statistics (no LCM). qm_process: LCM process plumbing.
add_library(qm_common src/config.cpp src/robot_config.cpp)
target_include_directories(qm_common PUBLIC include)
target_link_libraries(qm_common PUBLIC tomlplusplus::tomlplusplus)

# For test and benchmark binaries only: replaces malloc to count allocations (see the header).
add_library(qm_allocation_counter STATIC src/allocation_counter.cpp)
target_include_directories(qm_allocation_counter PUBLIC include)

add_library(qm_process src/process.cpp)
target_link_libraries(qm_process PUBLIC qm_common qm_lcmtypes)

qm_add_gtest(common_test SOURCES test/config_test.cpp test/window_stats_test.cpp LIBS qm_common)
