# qm_admittance_lib: the set-valued admittance of the 12 admittance coordinates (no LCM).
add_library(qm_admittance_lib src/set_valued_admittance.cpp src/admittance_bank.cpp
                              src/commanded_force.cpp)
target_include_directories(qm_admittance_lib PUBLIC include)
target_link_libraries(qm_admittance_lib PUBLIC qm_common qm_robot_model qm_gait)

qm_add_gtest(set_valued_admittance_test SOURCES test/set_valued_admittance_test.cpp LIBS qm_admittance_lib)
qm_add_gtest(admittance_bank_test SOURCES test/admittance_bank_test.cpp LIBS qm_admittance_lib)
qm_add_gtest(commanded_force_test SOURCES test/commanded_force_test.cpp LIBS qm_admittance_lib)

# qm_admittance_node: the process's logic over LCM (qm/admittance/admittance_node.hpp).
add_library(qm_admittance_node src/admittance_node.cpp)
target_link_libraries(qm_admittance_node PUBLIC qm_admittance_lib qm_process qm_gait_inbox)

add_executable(qm_admittance src/admittance_main.cpp)
target_link_libraries(qm_admittance PRIVATE qm_admittance_node)
qm_add_gtest(admittance_node_test SOURCES test/admittance_node_test.cpp LIBS qm_admittance_node qm_node_testing)

# Benchmark (not a test): step time of the 12 coordinates and of tau_d.
add_executable(qm_bench_admittance bench/bench_admittance.cpp)
target_link_libraries(qm_bench_admittance PRIVATE qm_admittance_lib)
target_compile_definitions(qm_bench_admittance PRIVATE QM_SOURCE_DIR="${QM_SOURCE_DIR}")
