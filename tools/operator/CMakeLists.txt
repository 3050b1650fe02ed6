# qm_operator: gait and velocity commands (OPERATOR_CMD) from a schedule or the command line.
add_library(qm_operator_schedule src/schedule.cpp)
target_include_directories(qm_operator_schedule PUBLIC include)
target_link_libraries(qm_operator_schedule PUBLIC qm_common qm_gait_command)

add_library(qm_operator_node src/operator_node.cpp)
target_link_libraries(qm_operator_node PUBLIC qm_operator_schedule qm_process qm_robot_model)

add_executable(qm_operator src/operator_main.cpp)
target_link_libraries(qm_operator PRIVATE qm_operator_node)
qm_add_gtest(operator_schedule_test SOURCES test/schedule_test.cpp LIBS qm_operator_schedule)
