qm_add_pytest(integration_sim_stand ${CMAKE_CURRENT_SOURCE_DIR}/test_sim_stand.py RUN_SERIAL TIMEOUT 900)
