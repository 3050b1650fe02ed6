# qm_add_gtest(<name> SOURCES ... LIBS ...): one gtest binary, its cases registered with ctest
# under the label "unit", and a dependency of the target qm_unit_tests (what `./qm sanitize` builds).
function(qm_add_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE QM_SOURCE_DIR="${QM_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS unit)
  if(NOT TARGET qm_unit_tests)
    add_custom_target(qm_unit_tests)
  endif()
  add_dependencies(qm_unit_tests ${name})
endfunction()

# qm_add_pytest(<name> <file> [LABELS ...]): a pytest file run by the project's Python with the
# generated LCM bindings (package qm) and qmtools importable (QM_PYTHONPATH, the one place).
function(qm_add_pytest name file)
  cmake_parse_arguments(ARG "RUN_SERIAL" "TIMEOUT" "LABELS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  add_test(NAME ${name}
           COMMAND ${QM_PYTHON} -m pytest -q -p no:cacheprovider ${file}
           WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(${name} PROPERTIES
    ENVIRONMENT "PYTHONPATH=${QM_PYTHONPATH};QM_BUILD_DIR=${CMAKE_BINARY_DIR};QM_SOURCE_DIR=${QM_SOURCE_DIR}"
    TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
  if(ARG_RUN_SERIAL)
    set_tests_properties(${name} PROPERTIES RUN_SERIAL TRUE)
  endif()
endfunction()
