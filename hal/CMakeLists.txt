# qm_hal_core: the backend interface every robot implements (hardware_interface.hpp), the joint
# control law, the command arbiter and the loop settings (no LCM, no physics, no CAN).
add_library(qm_hal_core src/joint_control.cpp src/command_arbiter.cpp src/hal_config.cpp)
target_include_directories(qm_hal_core PUBLIC include)
target_link_libraries(qm_hal_core PUBLIC qm_common)

# qm_hal_can: the robot on CAN buses (CanBackend), over can/.
add_library(qm_hal_can src/can_backend.cpp)
target_link_libraries(qm_hal_can PUBLIC qm_hal_core qm_can)

# qm_hal_node: the process's logic over LCM (qm/hal/hal_node.hpp), choosing the backend: the
# simulator's (sim_mujoco/, which implements qm_hal_core's interface) or the CAN one.
add_library(qm_hal_node src/hal_node.cpp)
target_link_libraries(qm_hal_node PUBLIC qm_hal_can qm_sim_backend qm_sim_messages qm_process)

add_executable(qm_hal src/hal_main.cpp)
target_link_libraries(qm_hal PRIVATE qm_hal_node)

qm_add_gtest(hal_test SOURCES test/joint_control_test.cpp test/command_arbiter_test.cpp LIBS qm_hal_core)
qm_add_gtest(hal_config_test SOURCES test/hal_config_test.cpp LIBS qm_hal_can qm_sim_backend)
qm_add_gtest(hal_node_test SOURCES test/hal_node_test.cpp LIBS qm_hal_node qm_node_testing)
qm_add_gtest(can_backend_test SOURCES test/can_backend_test.cpp LIBS qm_hal_can qm_sim_backend qm_virtual_robot_lib)

# The machine's floor for a 1 kHz loop (./qm bench prints it with the loop's figures).
add_executable(qm_bench_tick bench/bench_tick.cpp)
target_link_libraries(qm_bench_tick PRIVATE qm_process CLI11::CLI11)
