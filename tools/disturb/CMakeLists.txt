add_executable(qm_disturb disturb_main.cpp)
target_link_libraries(qm_disturb PRIVATE qm_process CLI11::CLI11)
