# qm_estimator_lib: base state estimator (no LCM). qm_estimator: the process.
add_library(qm_estimator_lib src/kalman_filter.cpp src/base_estimator.cpp)
target_include_directories(qm_estimator_lib PUBLIC include)
target_link_libraries(qm_estimator_lib PUBLIC qm_common qm_robot_model Eigen3::Eigen)

# qm_estimator_node: the process's logic over LCM (qm/estimator/estimator_node.hpp).
add_library(qm_estimator_node src/estimator_node.cpp)
target_link_libraries(qm_estimator_node PUBLIC qm_estimator_lib qm_process qm_gait_inbox)

add_executable(qm_estimator src/estimator_main.cpp)
target_link_libraries(qm_estimator PRIVATE qm_estimator_node)
qm_add_gtest(estimator_node_test SOURCES test/estimator_node_test.cpp LIBS qm_estimator_node qm_node_testing)

add_executable(qm_bench_estimator bench/bench_estimator.cpp)
target_link_libraries(qm_bench_estimator PRIVATE qm_estimator_lib qm_sim)
target_compile_definitions(qm_bench_estimator PRIVATE QM_SOURCE_DIR="${QM_SOURCE_DIR}")

qm_add_gtest(estimator_test SOURCES test/kalman_filter_test.cpp test/base_estimator_test.cpp
             LIBS qm_estimator_lib qm_sim)
# BaseEstimator::step bit for bit against estimator/test/data/base_estimator_golden.bin.
qm_add_gtest(estimator_golden_test SOURCES test/base_estimator_golden_test.cpp LIBS qm_estimator_lib)

# The closed-loop tests live in tests/estimator/ (registered here so that the top-level
# tests/CMakeLists.txt need not change).
qm_add_pytest(estimator_integration ${CMAKE_SOURCE_DIR}/tests/estimator/test_estimator_loop.py
              RUN_SERIAL TIMEOUT 900)
set_tests_properties(estimator_integration PROPERTIES
  REQUIRED_FILES "${CMAKE_BINARY_DIR}/bin/qm_supervisor;${CMAKE_BINARY_DIR}/bin/qm_estimator;${CMAKE_BINARY_DIR}/bin/qm_hal;${CMAKE_BINARY_DIR}/bin/qm_stand")
