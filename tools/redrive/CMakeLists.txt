# qm_redrive: a node (WBC, admittance, estimator) re-driven in-process by a recorded run's inputs;
# `qm redrive` (python/qmtools/redrive.py) compares its outputs with the logged ones.
add_executable(qm_redrive redrive_main.cpp)
target_link_libraries(qm_redrive PRIVATE qm_wbc_node qm_admittance_node qm_estimator_node CLI11::CLI11)
