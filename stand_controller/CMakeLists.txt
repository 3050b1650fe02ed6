add_library(qm_stand_lib src/stand_controller.cpp)
target_include_directories(qm_stand_lib PUBLIC include)
target_link_libraries(qm_stand_lib PUBLIC qm_common)

# qm_stand_node: the process's logic over LCM (qm/stand/stand_node.hpp).
add_library(qm_stand_node src/stand_node.cpp)
target_link_libraries(qm_stand_node PUBLIC qm_stand_lib qm_process)

add_executable(qm_stand src/stand_main.cpp)
target_link_libraries(qm_stand PRIVATE qm_stand_node)

qm_add_gtest(stand_controller_test SOURCES test/stand_controller_test.cpp LIBS qm_stand_lib)
