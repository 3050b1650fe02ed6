qm_add_pytest(admittance_replay ${CMAKE_CURRENT_SOURCE_DIR}/test_admittance_replay.py RUN_SERIAL TIMEOUT 600)
