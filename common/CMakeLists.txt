# qm_common: config, joint order, statistics (no LCM). qm_process: LCM process plumbing and what
# every node shares (qm/common/node.hpp).
add_library(qm_common src/config.cpp src/robot_config.cpp src/fitted_params.cpp src/log_reader.cpp)
target_include_directories(qm_common PUBLIC include)
target_link_libraries(qm_common PUBLIC tomlplusplus::tomlplusplus)

# For test and benchmark binaries only: replaces malloc to count allocations (see the header).
add_library(qm_allocation_counter STATIC src/allocation_counter.cpp)
target_include_directories(qm_allocation_counter PUBLIC include)

add_library(qm_process src/process.cpp src/node.cpp src/loop_trace.cpp)
target_link_libraries(qm_process PUBLIC qm_common qm_lcmtypes CLI11::CLI11)

qm_add_gtest(common_test SOURCES test/config_test.cpp test/window_stats_test.cpp test/lcm_url_test.cpp
                         test/joint_velocity_filter_test.cpp
                         test/fitted_params_test.cpp LIBS qm_common)

# For node tests only: an in-process memq:// bus and a channel recorder (qm/testing/memq_bus.hpp).
add_library(qm_node_testing INTERFACE)
target_include_directories(qm_node_testing INTERFACE testing)
target_link_libraries(qm_node_testing INTERFACE qm_process)
qm_add_gtest(decoding_subscriber_test SOURCES test/decoding_subscriber_test.cpp LIBS qm_node_testing)
