# The paper's experiments (issue 6) through the real command: both scenarios, both modes.
qm_add_pytest(experiments ${CMAKE_CURRENT_SOURCE_DIR}/test_experiments.py RUN_SERIAL TIMEOUT 1200)
# How a scenario becomes a launch file (no processes run).
qm_add_pytest(experiment_runner ${CMAKE_CURRENT_SOURCE_DIR}/test_runner.py TIMEOUT 120)
qm_add_pytest(experiment_metrics ${CMAKE_CURRENT_SOURCE_DIR}/test_metrics.py TIMEOUT 60)
# The randomized evaluation (qm evaluate): its draw, and two of its pushes through the real stack.
qm_add_pytest(experiments_evaluate ${CMAKE_CURRENT_SOURCE_DIR}/test_evaluate.py RUN_SERIAL TIMEOUT 600)
