# Fuzz targets (tests/fuzz/README.md): each a libFuzzer-style entry point linked with qm's own
# seeded mutation driver; a short bounded run of each is a ctest (label "fuzz"), the long run is
# `./qm fuzz`.
add_library(qm_fuzz_driver STATIC fuzz_driver.cpp)
target_link_libraries(qm_fuzz_driver PUBLIC CLI11::CLI11)

# qm_add_fuzzer(<name> RUNS <n> LIBS ...): bin/fuzz_<name> from fuzz_<name>.cpp, and ctest
# fuzz_<name> running its corpus and <n> mutations of it.
function(qm_add_fuzzer name)
  cmake_parse_arguments(ARG "" "RUNS" "LIBS" ${ARGN})
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE qm_fuzz_driver ${ARG_LIBS})
  target_compile_definitions(fuzz_${name} PRIVATE QM_SOURCE_DIR="${QM_SOURCE_DIR}")
  add_test(NAME fuzz_${name}
           COMMAND fuzz_${name} --runs ${ARG_RUNS} --corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
                   --failure-dir ${CMAKE_BINARY_DIR}/Testing/fuzz)
  set_tests_properties(fuzz_${name} PROPERTIES TIMEOUT 300 LABELS "fuzz;unit")
  add_dependencies(qm_unit_tests fuzz_${name})
endfunction()

qm_add_fuzzer(can_frames RUNS 200000 LIBS qm_can)
qm_add_fuzzer(lcm_messages RUNS 20000
              LIBS qm_hal_node qm_estimator_node qm_gait_inbox qm_sim_messages qm_node_testing)
qm_add_fuzzer(config RUNS 20000
              LIBS qm_hal_can qm_sim_backend qm_virtual_robot_lib qm_estimator_lib qm_admittance_lib qm_wbc_lib
                   qm_operator_schedule qm_supervisor_lib qm_can)

# The Python log reader (qmtools.lcmlog) and message decoder: the same mutations and report.
add_test(NAME fuzz_log_reader
         COMMAND ${QM_PYTHON} -m qmtools.fuzz_log --runs 3000 --corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/log_reader
                 --failure-dir ${CMAKE_BINARY_DIR}/Testing/fuzz)
set_tests_properties(fuzz_log_reader PROPERTIES ENVIRONMENT "PYTHONPATH=${QM_PYTHONPATH}" TIMEOUT 300 LABELS fuzz)

# The C++ tools' log reader (qm::LogReader), on the same corpus as the Python one's.
add_executable(fuzz_log_file fuzz_log_file.cpp)
target_link_libraries(fuzz_log_file PRIVATE qm_fuzz_driver qm_common)
add_test(NAME fuzz_log_file
         COMMAND fuzz_log_file --runs 20000 --corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/log_reader
                 --failure-dir ${CMAKE_BINARY_DIR}/Testing/fuzz)
set_tests_properties(fuzz_log_file PROPERTIES TIMEOUT 300 LABELS "fuzz;unit")
add_dependencies(qm_unit_tests fuzz_log_file)
