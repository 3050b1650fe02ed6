# The paper's experiments (issue 6) through the real command: both scenarios, both modes.
qm_add_pytest(experiments ${CMAKE_CURRENT_SOURCE_DIR}/test_experiments.py RUN_SERIAL TIMEOUT 900)
