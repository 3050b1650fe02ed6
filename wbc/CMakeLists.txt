# qm_wbc_lib: hierarchical QP (qpOASES), the whole-body tasks, both controller modes (no LCM).
find_package(qpOASES 3.2 REQUIRED)

add_library(qm_hqp src/hierarchical_qp.cpp src/level_rows.cpp)
target_include_directories(qm_hqp PUBLIC include)
target_include_directories(qm_hqp SYSTEM PRIVATE ${qpOASES_INCLUDE_DIR})
target_link_libraries(qm_hqp PUBLIC Eigen3::Eigen PRIVATE ${qpOASES_LIBRARY})

qm_add_gtest(hierarchical_qp_test SOURCES test/hierarchical_qp_test.cpp LIBS qm_hqp)

add_library(qm_wbc_lib src/whole_body_controller.cpp)
target_include_directories(qm_wbc_lib PUBLIC include)
target_link_libraries(qm_wbc_lib PUBLIC qm_hqp qm_admittance_lib qm_robot_model qm_gait)

qm_add_gtest(level_rows_test SOURCES test/level_rows_test.cpp LIBS qm_hqp)
qm_add_gtest(whole_body_controller_test SOURCES test/whole_body_controller_test.cpp LIBS qm_wbc_lib mujoco::mujoco)

# The 1 kHz path must not allocate: counted with the counting malloc, qpOASES's calls apart
# (the test wraps them, so it needs qpOASES's headers).
qm_add_gtest(wbc_no_alloc_test SOURCES test/no_alloc_test.cpp LIBS qm_wbc_lib qm_allocation_counter ${qpOASES_LIBRARY} ${CMAKE_DL_LIBS})
target_include_directories(wbc_no_alloc_test SYSTEM PRIVATE ${qpOASES_INCLUDE_DIR})

add_library(qm_wbc_messages src/message_inputs.cpp)
target_link_libraries(qm_wbc_messages PUBLIC qm_wbc_lib qm_lcmtypes PRIVATE mujoco::mujoco)

# qm_wbc_node: the process's logic over LCM (qm/wbc/wbc_node.hpp); qm_wbc is a thin main over it.
add_library(qm_wbc_node src/wbc_node.cpp)
target_link_libraries(qm_wbc_node PUBLIC qm_wbc_messages qm_process qm_gait_inbox PRIVATE mujoco::mujoco)

add_executable(qm_wbc src/wbc_main.cpp)
target_link_libraries(qm_wbc PRIVATE qm_wbc_node)
qm_add_gtest(wbc_node_test SOURCES test/wbc_node_test.cpp LIBS qm_wbc_node qm_admittance_node qm_node_testing)

# Benchmark (not a test): the controller alone on the states of a recorded run.
add_executable(qm_bench_wbc bench/bench_wbc.cpp)
target_link_libraries(qm_bench_wbc PRIVATE qm_wbc_messages qm_allocation_counter CLI11::CLI11 mujoco::mujoco)
