qm_add_pytest(wbc_stack ${CMAKE_CURRENT_SOURCE_DIR}/test_wbc_stack.py RUN_SERIAL TIMEOUT 900)
