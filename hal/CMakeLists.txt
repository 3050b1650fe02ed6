# qm_hal_lib: backend interface, joint control law, command arbiter, sim backend (no LCM).
add_library(qm_hal_lib src/joint_control.cpp src/command_arbiter.cpp src/sim_backend.cpp
                       src/hal_config.cpp)
target_include_directories(qm_hal_lib PUBLIC include)
target_link_libraries(qm_hal_lib PUBLIC qm_common qm_sim)

add_executable(qm_hal src/hal_main.cpp)
target_link_libraries(qm_hal PRIVATE qm_hal_lib qm_process CLI11::CLI11)

qm_add_gtest(hal_test SOURCES test/joint_control_test.cpp test/command_arbiter_test.cpp
                              test/sim_backend_test.cpp
             LIBS qm_hal_lib)
