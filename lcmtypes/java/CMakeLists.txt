# qm_lcmtypes_java: a jar of qm's message types (lcm-gen --java, javac against Debian's lcm.jar)
# for the stock Java tools: `qm spy --gui` puts it on lcm-spy's classpath, which then decodes qm's
# channels. Built where a JDK and liblcm-java are installed (./qm setup installs both).
find_package(Java COMPONENTS Development QUIET)
find_file(QM_LCM_JAR lcm.jar PATHS /usr/share/java NO_DEFAULT_PATH)
if(NOT Java_JAVAC_EXECUTABLE OR NOT Java_JAR_EXECUTABLE OR NOT QM_LCM_JAR)
  message(STATUS "qm_lcmtypes_java: no JDK or no lcm.jar (liblcm-java): the jar of qm's types is not built")
  return()
endif()

set(java_src ${CMAKE_BINARY_DIR}/lcmtypes/java/src)
set(java_classes ${CMAKE_BINARY_DIR}/lcmtypes/java/classes)
set(QM_LCMTYPES_JAR ${CMAKE_BINARY_DIR}/lcmtypes/java/qm_lcmtypes.jar CACHE INTERNAL "jar of qm's LCM types")
set(java_files)
foreach(f ${QM_LCM_FILES})
  get_filename_component(type ${f} NAME_WE)
  list(APPEND java_files ${java_src}/qm/${type}.java)
endforeach()
add_custom_command(
  OUTPUT ${QM_LCMTYPES_JAR}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${java_src} ${java_classes}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${java_src} ${java_classes}
  COMMAND ${LCM_GEN} --java --jpath ${java_src} ${QM_LCM_FILES}
  COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -cp ${QM_LCM_JAR} -d ${java_classes} ${java_files}
  COMMAND ${Java_JAR_EXECUTABLE} cf ${QM_LCMTYPES_JAR} -C ${java_classes} .
  DEPENDS ${QM_LCM_FILES}
  COMMENT "lcm-gen --java + javac + jar: qm_lcmtypes.jar for lcm-spy"
  VERBATIM)
add_custom_target(qm_lcmtypes_java ALL DEPENDS ${QM_LCMTYPES_JAR})
