# Robot description: URDF (source of truth), generated MJCF, scene; consistency tests.
qm_add_gtest(robot_description_test
  SOURCES test/robot_description_test.cpp
  LIBS mujoco::mujoco urdfdom::urdfdom_model Eigen3::Eigen tomlplusplus::tomlplusplus)

# The checked-in MJCF must be what generate_mjcf.py produces from the URDF and config/robot.toml.
add_test(NAME robots_mjcf_up_to_date
         COMMAND ${QM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/generate_mjcf.py --check)
set_tests_properties(robots_mjcf_up_to_date PROPERTIES TIMEOUT 60)
