# qm_supervisor: the `qm run` process supervisor and LCM logger.
# The logic lives in qm_supervisor_lib so tests/supervisor/ can unit-test it; main.cpp is a thin CLI.
add_library(qm_supervisor_lib STATIC
  src/launch.cpp
  src/process.cpp
  src/log_writer.cpp
  src/supervisor.cpp)
target_include_directories(qm_supervisor_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(qm_supervisor_lib PUBLIC qm_common qm_lcmtypes PkgConfig::LCM tomlplusplus::tomlplusplus Threads::Threads)
# Defaults for ${QM_SOURCE_DIR} / ${QM_BUILD_DIR} in launch files; env vars of the same name override.
target_compile_definitions(qm_supervisor_lib PRIVATE
  QM_DEFAULT_SOURCE_DIR="${QM_SOURCE_DIR}"
  QM_DEFAULT_BUILD_DIR="${CMAKE_BINARY_DIR}")

add_executable(qm_supervisor main.cpp)
target_link_libraries(qm_supervisor PRIVATE qm_supervisor_lib CLI11::CLI11)
