# Integration tests across processes (unit tests sit beside their code).
foreach(dir supervisor integration estimator admittance wbc vcan experiments identification fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
add_subdirectory(tools)

# The C++ follows .clang-format; checked where clang-format is installed (./qm setup installs it).
if(QM_CLANG_FORMAT)
  add_test(NAME format_check COMMAND ${CMAKE_SOURCE_DIR}/tools/format/format.sh --check)
  set_tests_properties(format_check PROPERTIES ENVIRONMENT "CLANG_FORMAT=${QM_CLANG_FORMAT}" TIMEOUT 120)
endif()
