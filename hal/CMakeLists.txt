# qm_can: CAN wire protocols (pure codecs), the bus layout config, the CanBus interface with its
# SocketCAN and userspace implementations (no LCM, no physics). Shared by the HAL and the virtual robot.
add_library(qm_can src/can/protocol.cpp src/can/can_bus.cpp src/can/layout.cpp)
target_include_directories(qm_can PUBLIC include)
target_link_libraries(qm_can PUBLIC qm_common)

# qm_hal_lib: backend interface, joint control law, command arbiter, sim and CAN backends (no LCM).
add_library(qm_hal_lib src/joint_control.cpp src/command_arbiter.cpp src/sim_backend.cpp
                       src/hal_config.cpp src/can_backend.cpp)
target_include_directories(qm_hal_lib PUBLIC include)
target_link_libraries(qm_hal_lib PUBLIC qm_common qm_sim qm_can)

# qm_hal_node: the process's logic over LCM (qm/hal/hal_node.hpp); qm_hal is a thin main over it.
add_library(qm_hal_node src/hal_node.cpp)
target_link_libraries(qm_hal_node PUBLIC qm_hal_lib qm_sim_messages qm_process)

add_executable(qm_hal src/hal_main.cpp)
target_link_libraries(qm_hal PRIVATE qm_hal_node)

qm_add_gtest(hal_test SOURCES test/joint_control_test.cpp test/command_arbiter_test.cpp
                              test/sim_backend_test.cpp
             LIBS qm_hal_lib)

qm_add_gtest(hal_node_test SOURCES test/hal_node_test.cpp LIBS qm_hal_node qm_node_testing)

qm_add_gtest(can_protocol_test SOURCES test/can_protocol_test.cpp test/can_bus_test.cpp LIBS qm_can)
qm_add_gtest(can_backend_test SOURCES test/can_backend_test.cpp LIBS qm_hal_lib qm_virtual_robot_lib)
