# qm_controller: the estimator, admittance and WBC nodes composed in one process
# (qm/controller/controller_node.hpp; why: docs/performance.md).
add_library(qm_controller_node src/controller_node.cpp)
target_include_directories(qm_controller_node PUBLIC include)
target_link_libraries(qm_controller_node PUBLIC qm_estimator_node qm_admittance_node qm_wbc_node)

add_executable(qm_controller src/controller_main.cpp)
target_link_libraries(qm_controller PRIVATE qm_controller_node)

qm_add_gtest(controller_node_test SOURCES test/controller_node_test.cpp LIBS qm_controller_node qm_node_testing)
target_compile_definitions(controller_node_test PRIVATE QM_SOURCE_DIR="${QM_SOURCE_DIR}")
