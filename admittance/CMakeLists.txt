# qm_admittance_lib: the set-valued admittance of the 12 admittance coordinates (no LCM).
add_library(qm_admittance_lib src/set_valued_admittance.cpp src/admittance_bank.cpp)
target_include_directories(qm_admittance_lib PUBLIC include)
target_link_libraries(qm_admittance_lib PUBLIC qm_common)

qm_add_gtest(set_valued_admittance_test SOURCES test/set_valued_admittance_test.cpp LIBS qm_admittance_lib)
qm_add_gtest(admittance_bank_test SOURCES test/admittance_bank_test.cpp LIBS qm_admittance_lib)
