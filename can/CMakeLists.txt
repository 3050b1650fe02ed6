# qm_can: the CAN wire protocols (pure codecs), the bus layout config, and the CanBus interface
# with its SocketCAN and userspace implementations. No LCM, no physics, no HAL: both the HAL's CAN
# backend (hal/) and the virtual robot (sim_mujoco/) build on it. Protocols: CAN_PROTOCOL.md.
add_library(qm_can src/protocol.cpp src/can_bus.cpp src/layout.cpp)
target_include_directories(qm_can PUBLIC include)
target_link_libraries(qm_can PUBLIC qm_common)

qm_add_gtest(can_protocol_test SOURCES test/can_protocol_test.cpp test/can_bus_test.cpp LIBS qm_can)
