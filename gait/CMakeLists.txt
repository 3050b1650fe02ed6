# qm_gait: the gait schedule, trunk reference, foot placement and swing trajectories shared by the
# WBC, the admittance and the estimator (no LCM, no model: docs/gait.md).
add_library(qm_gait src/gait_plan.cpp src/trunk_reference.cpp src/swing_trajectory.cpp src/foothold.cpp
                    src/locomotion_planner.cpp src/stance_reference.cpp)
target_include_directories(qm_gait PUBLIC include)
target_link_libraries(qm_gait PUBLIC Eigen3::Eigen)

qm_add_gtest(gait_plan_test SOURCES test/gait_plan_test.cpp LIBS qm_gait)
qm_add_gtest(trunk_reference_test SOURCES test/trunk_reference_test.cpp LIBS qm_gait)
qm_add_gtest(swing_trajectory_test SOURCES test/swing_trajectory_test.cpp LIBS qm_gait)
qm_add_gtest(foothold_test SOURCES test/foothold_test.cpp LIBS qm_gait)
qm_add_gtest(locomotion_planner_test SOURCES test/locomotion_planner_test.cpp LIBS qm_gait)
qm_add_gtest(stance_reference_test SOURCES test/stance_reference_test.cpp LIBS qm_gait)

# qm_gait_command: OPERATOR_CMD checked and converted once for every node, and the queue that
# applies commands at their utime (the message type only; no LCM transport).
add_library(qm_gait_command src/operator_command.cpp)
target_link_libraries(qm_gait_command PUBLIC qm_gait qm_lcmtypes)
qm_add_gtest(operator_command_test SOURCES test/operator_command_test.cpp LIBS qm_gait_command mujoco::mujoco)

# qm_gait_inbox: OPERATOR_CMD received the same way by every node (checked, counted in the
# heartbeat, queued); the only part of gait/ that knows about processes.
add_library(qm_gait_inbox src/operator_inbox.cpp)
target_link_libraries(qm_gait_inbox PUBLIC qm_gait_command qm_process)
