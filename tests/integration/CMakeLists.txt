qm_add_pytest(integration_sim_stand ${CMAKE_CURRENT_SOURCE_DIR}/test_sim_stand.py RUN_SERIAL TIMEOUT 900)
# Trot in place for 4 s through the real processes, the estimator in the loop.
qm_add_pytest(integration_trot ${CMAKE_CURRENT_SOURCE_DIR}/test_trot.py RUN_SERIAL TIMEOUT 600)
