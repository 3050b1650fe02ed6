# Issue 17's acceptance through the real parts: an identification run (real MuJoCo, the sim HAL and
# qm_excite over real LCM, under the supervisor), fitted by qm_fit (real Ceres); a held-out run
# judged with the fitted file; qm_fit's error paths on real logs. LCM ports 7921-7929.
qm_add_pytest(identification_recovery ${CMAKE_CURRENT_SOURCE_DIR}/test_identification.py RUN_SERIAL TIMEOUT 900)
