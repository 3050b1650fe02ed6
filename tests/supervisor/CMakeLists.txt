# Tests of tools/supervisor (qm_supervisor) and the log tools (python/qmtools/lcmlog.py, qmlog.py).

# Fixture: a fake qm process with scripted failures, used by test_supervisor.py.
add_executable(qm_test_heartbeat_process heartbeat_process.cpp)
target_link_libraries(qm_test_heartbeat_process PRIVATE qm_lcmtypes CLI11::CLI11)

qm_add_gtest(qm_supervisor_unit_tests
  SOURCES test_launch.cpp test_shutdown.cpp
  LIBS qm_supervisor_lib)

qm_add_pytest(supervisor_integration ${CMAKE_CURRENT_SOURCE_DIR}/test_supervisor.py RUN_SERIAL TIMEOUT 600)
qm_add_pytest(log_tools ${CMAKE_CURRENT_SOURCE_DIR}/test_lcmlog.py RUN_SERIAL TIMEOUT 300)
# The pytest files run binaries; make sure a plain `ctest` after a build finds them built.
set_tests_properties(supervisor_integration log_tools PROPERTIES
  REQUIRED_FILES "${CMAKE_BINARY_DIR}/bin/qm_supervisor;${CMAKE_BINARY_DIR}/bin/qm_test_heartbeat_process")
