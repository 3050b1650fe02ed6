# qm_sim: MuJoCo physics of the robot (no LCM, no processes).
add_library(qm_sim src/mujoco_sim.cpp src/disturbance_schedule.cpp)
target_include_directories(qm_sim PUBLIC include)
target_link_libraries(qm_sim PUBLIC qm_common mujoco::mujoco)

qm_add_gtest(mujoco_sim_test SOURCES test/mujoco_sim_test.cpp test/disturbance_schedule_test.cpp LIBS qm_sim)
