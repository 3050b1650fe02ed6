# Issue 17's acceptance through the real parts: an identification run (real MuJoCo, the sim HAL and
# qm_excite over real LCM, under the supervisor), fitted by qm_fit (real Ceres); a held-out run
# judged with the fitted file; qm_fit's error paths on real logs. LCM ports 7921-7929.
qm_add_pytest(identification_recovery ${CMAKE_CURRENT_SOURCE_DIR}/test_identification.py RUN_SERIAL TIMEOUT 900)
# The drives' PD through real SocketCAN in the qemu guest of tests/vcan/ (skips where no guest boots).
qm_add_pytest(identification_vcan_drive_pd ${CMAKE_CURRENT_SOURCE_DIR}/test_vcan_drive_pd.py RUN_SERIAL TIMEOUT 1800)
