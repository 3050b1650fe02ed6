# Offline identification (docs/identification.md): the excitation of an identification run
# (qm_excite) and the Ceres fit of joint friction and actuator gains from its log (qm_fit).
find_package(Ceres 2.0 REQUIRED)

# qm_excitation: the excitation trajectory (pure, no LCM).
add_library(qm_excitation src/excitation.cpp)
target_include_directories(qm_excitation PUBLIC include)
target_link_libraries(qm_excitation PUBLIC qm_common)

# qm_excite: the process that drives the joints through it.
add_library(qm_excite_node src/excite_node.cpp)
target_link_libraries(qm_excite_node PUBLIC qm_excitation qm_robot_model qm_process PRIVATE mujoco::mujoco)
add_executable(qm_excite src/excite_main.cpp)
target_link_libraries(qm_excite PRIVATE qm_excite_node)

# qm_identification: log reading, preprocessing, the Ceres fit, the fitted file, the report.
add_library(qm_identification src/log_data.cpp src/friction_fit.cpp src/params_file.cpp src/report.cpp src/fit_tool.cpp)
target_include_directories(qm_identification PUBLIC include)
target_link_libraries(qm_identification PUBLIC qm_robot_model qm_sim qm_can qm_lcmtypes Ceres::ceres PkgConfig::LCM)
add_executable(qm_fit src/fit_main.cpp)
target_link_libraries(qm_fit PRIVATE qm_identification CLI11::CLI11)
target_compile_definitions(qm_fit PRIVATE QM_SOURCE_DIR="${QM_SOURCE_DIR}")

qm_add_gtest(identification_test SOURCES test/friction_fit_test.cpp test/excitation_test.cpp
             LIBS qm_identification qm_excitation)

# The drives' PD over the CAN path (the HAL's CAN backend against the virtual robot, userspace buses).
qm_add_gtest(identification_drive_pd_test SOURCES test/drive_pd_test.cpp
             LIBS qm_identification qm_excite_node qm_hal_can qm_virtual_robot_lib qm_sim_backend)
