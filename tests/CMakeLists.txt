# Integration tests across processes (unit tests sit beside their code).
foreach(dir supervisor integration estimator admittance wbc vcan experiments)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
