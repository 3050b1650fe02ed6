# The log inspection and replay tools (docs/tools.md): qm spy, qm log plot, qm replay, qm redrive,
# lcm-spy on qm's types, log splitting. LCM ports 7950-7999. Three rows of the fault matrix
# (./qm faults, docs/reliability.md): LCM ports 7640-7649.
qm_add_pytest(tools_spy ${CMAKE_CURRENT_SOURCE_DIR}/test_spy.py RUN_SERIAL TIMEOUT 300)
qm_add_pytest(tools_spy_stack ${CMAKE_CURRENT_SOURCE_DIR}/test_spy_stack.py RUN_SERIAL TIMEOUT 600)
qm_add_pytest(tools_logplot ${CMAKE_CURRENT_SOURCE_DIR}/test_logplot.py TIMEOUT 300)
qm_add_pytest(tools_looptrace ${CMAKE_CURRENT_SOURCE_DIR}/test_looptrace.py TIMEOUT 60)
qm_add_pytest(tools_kinematics ${CMAKE_CURRENT_SOURCE_DIR}/test_kinematics.py TIMEOUT 60)
qm_add_pytest(tools_bench ${CMAKE_CURRENT_SOURCE_DIR}/test_bench.py TIMEOUT 60)
qm_add_pytest(tools_replay ${CMAKE_CURRENT_SOURCE_DIR}/test_replay.py RUN_SERIAL TIMEOUT 600)
qm_add_pytest(tools_redrive ${CMAKE_CURRENT_SOURCE_DIR}/test_redrive.py RUN_SERIAL TIMEOUT 900)
qm_add_pytest(tools_log_split ${CMAKE_CURRENT_SOURCE_DIR}/test_log_split.py RUN_SERIAL TIMEOUT 600)
set_tests_properties(tools_spy_stack tools_redrive tools_log_split PROPERTIES
  REQUIRED_FILES "${CMAKE_BINARY_DIR}/bin/qm_supervisor;${CMAKE_BINARY_DIR}/bin/qm_redrive")
qm_add_pytest(tools_faults ${CMAKE_CURRENT_SOURCE_DIR}/test_faults.py RUN_SERIAL TIMEOUT 120)
set_tests_properties(tools_faults PROPERTIES
  REQUIRED_FILES "${CMAKE_BINARY_DIR}/bin/qm_supervisor;${CMAKE_BINARY_DIR}/bin/qm_hal;${CMAKE_BINARY_DIR}/bin/qm_wbc")
# lcm-spy under Xvfb: where Xvfb, java and the jar of the types are there.
find_program(QM_XVFB Xvfb)
if(QM_XVFB AND TARGET qm_lcmtypes_java)
  qm_add_pytest(tools_spy_gui ${CMAKE_CURRENT_SOURCE_DIR}/test_spy_gui.py RUN_SERIAL TIMEOUT 600)
endif()
