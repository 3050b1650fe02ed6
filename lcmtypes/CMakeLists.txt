# Generates the C++ (header-only) and Python bindings of every .lcm file at build time.
# Nothing generated is committed: outputs live in the build tree only.
file(GLOB QM_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)

set(cpp_dir ${CMAKE_BINARY_DIR}/lcmtypes/cpp)
set(py_dir ${CMAKE_BINARY_DIR}/python)
set(outputs)
set(cpp_headers)
foreach(f ${QM_LCM_FILES})
  get_filename_component(type ${f} NAME_WE)
  list(APPEND outputs ${cpp_dir}/qm/${type}.hpp ${py_dir}/qm/${type}.py)
  list(APPEND cpp_headers ${cpp_dir}/qm/${type}.hpp)
endforeach()

add_custom_command(
  OUTPUT ${outputs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${cpp_dir} ${py_dir}
  COMMAND ${LCM_GEN} -x --cpp-std=c++11 --cpp-hpath ${cpp_dir} ${QM_LCM_FILES}
  COMMAND ${CMAKE_COMMAND} "-DHEADERS=${cpp_headers}" -P ${CMAKE_CURRENT_SOURCE_DIR}/harden_decoders.cmake
  COMMAND ${LCM_GEN} -p --ppath ${py_dir} ${QM_LCM_FILES}
  DEPENDS ${QM_LCM_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/harden_decoders.cmake
  COMMENT "lcm-gen: C++ and Python bindings for qm messages (C++ string decoding hardened)"
  VERBATIM)
add_custom_target(qm_lcmtypes_gen ALL DEPENDS ${outputs})

add_library(qm_lcmtypes INTERFACE)
add_dependencies(qm_lcmtypes qm_lcmtypes_gen)
target_include_directories(qm_lcmtypes INTERFACE ${cpp_dir})
target_link_libraries(qm_lcmtypes INTERFACE PkgConfig::LCM)

# The jar of the types for the stock Java tools (lcm-spy): java/.
add_subdirectory(java)
