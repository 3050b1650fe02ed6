"""qmtools.experiments.metrics on synthetic responses: how a run on the estimator is judged."""

import math

import numpy as np

from qmtools.experiments import metrics


def response(overshoot=0.0, offset=0.0):
    """1 kHz samples, pushed from 1 s to 2 s to a 10 mm peak, back at the target at the release,
    then past it by `overshoot` (a half sine of 0.3 s) and resting at `offset` from 2.5 s [m]."""
    t = np.arange(0, 5.0, 0.001)
    e = np.zeros_like(t)
    pushed = (t >= 1.0) & (t < 2.0)
    e[pushed] = 0.010 * np.minimum(1.0, (t[pushed] - 1.0) / 0.2)
    after = t >= 2.0
    ta = t[after] - 2.0
    e[after] = -overshoot * np.sin(np.minimum(math.pi, ta / 0.3 * math.pi)) * (ta < 0.3)
    e[t >= 2.5] = offset
    return t, e


def test_the_overshoot_is_the_crossing_past_the_noise_floor_in_percent_of_the_peak():
    t, e = response(overshoot=0.003)
    assert abs(metrics.response_metrics(t, e, 1.0, 2.0, 0.02)["overshoot_pct"] - 30.0) < 0.5
    assert abs(metrics.response_metrics(t, e, 1.0, 2.0, 0.02, noise_floor=0.001)["overshoot_pct"] - 20.0) < 0.5


def test_an_offset_inside_the_floor_settles_and_one_outside_does_not():
    t, e = response(offset=0.0015)
    assert metrics.response_metrics(t, e, 1.0, 2.0, 0.02)["settling_time_s"] is None  # 2 % of 10 mm: 0.2 mm
    inside = metrics.response_metrics(t, e, 1.0, 2.0, 0.02, noise_floor=0.002)
    assert inside["settling_time_s"] is not None and inside["settling_time_s"] < 0.5
    assert inside["band_m"] == 0.002


def test_leaving_the_band_counts_only_past_the_noise_floor_beyond_it():
    # The noise floor (2 mm) is the least band and the hysteresis on leaving it: an excursion to
    # 3.5 mm is inside band + floor, one to 4.5 mm is an exit; with ideal sensors (no floor) the
    # 2 % band of the 10 mm peak is 0.2 mm, and 2.5 mm leaves it.
    t, e = response(offset=0.0)
    for level, floor, exits in ((0.0035, 0.002, 0), (0.0045, 0.002, 1), (0.0025, 0.0, 1)):
        x = e.copy()
        x[(t > 3.0) & (t < 3.2)] = level
        assert metrics.response_metrics(t, x, 1.0, 2.0, 0.02, noise_floor=floor)["band_exits"] == exits, (level, floor)


def test_on_the_estimator_the_hand_is_judged_on_the_believed_trunk_pose():
    # The true trunk turned 0.1 rad about z and moved; the estimate has the pose but 2 mm off in
    # x and 0.01 rad off in heading. The believed hand: the true hand relative to the true trunk,
    # on the estimated pose.
    n = 3
    yaw = 0.1
    q_true = np.tile([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)], (n, 1))
    q_est = np.tile([math.cos((yaw + 0.01) / 2), 0, 0, math.sin((yaw + 0.01) / 2)], (n, 1))
    p_true = np.tile([0.1, 0.0, 0.37], (n, 1))
    rel_body = np.array([0.6, 0.0, 0.2])
    R = metrics.rotation_matrices(q_true)[0]
    ee_true = p_true + R @ rel_body
    S = {"est_pos": p_true + [0.002, 0, 0], "est_quat": q_est, "base_pos": p_true, "base_quat": q_true,
         "ee_pos": ee_true}
    ee, base = metrics.believed(S)
    R_est = metrics.rotation_matrices(q_est)[0]
    assert np.allclose(base, p_true + [0.002, 0, 0])
    assert np.allclose(ee[0], p_true[0] + [0.002, 0, 0] + R_est @ rel_body)
    # A missing estimate falls back to the truth for that tick.
    S["est_pos"] = S["est_pos"].copy()
    S["est_pos"][1] = np.nan
    S["est_quat"] = S["est_quat"].copy()
    S["est_quat"][1] = np.nan
    ee, base = metrics.believed(S)
    assert np.allclose(ee[1], ee_true[1]) and np.allclose(base[1], p_true[1])


def test_the_rest_that_judges_the_noise_runs_from_the_first_second_to_the_push():
    t = np.arange(0, 5.0, 0.001)
    w = metrics.rest_window(t, 3.0)
    assert abs(t[w][0] - 1.0) < 1e-9 and t[w][-1] < 3.0 and np.count_nonzero(w) == 2000
    w = metrics.rest_window(t, 1.5)  # an early push: at least the second before it
    assert abs(t[w][0] - 0.5) < 1e-9 and np.count_nonzero(w) == 1000


def test_a_log_whose_messages_do_not_decode_is_refused_naming_the_channel(tmp_path):
    # A log from a build whose PROXY type differs (another fingerprint) names the problem instead
    # of failing on a None deep inside.
    import pytest
    import qm
    from qmtools.lcmlog import write_event

    def sim_truth(seq):
        m = qm.sim_truth_t()
        m.seq, m.utime = seq, 1000 * seq
        m.base_orientation_wxyz = [1.0, 0.0, 0.0, 0.0]
        return m.encode()

    alien = b"\x01\x02\x03\x04\x05\x06\x07\x08" + bytes(64)  # a fingerprint no qm type has
    log = tmp_path / "alien.lcmlog"
    with open(log, "wb") as f:
        for k in range(3):
            write_event(f, 2 * k, 1000 * k, "SIM_TRUTH", sim_truth(k))
            write_event(f, 2 * k + 1, 1000 * k, "PROXY", alien)
    with pytest.raises(ValueError, match="none of its 3 PROXY messages decodes"):
        metrics.load_series(log)


def test_a_trot_push_must_end_back_where_it_rested_where_the_scenario_bounds_it():
    # max_final_error_m (trunk_push_trot's [acceptance]): a run that walked away and did not come
    # back fails it; a bound is applied only where the scenario states one.
    M = {"fell": False, "arm_within_limits": True, "arm_joints": [{"max_applied_Nm": 5.0, "limit_Nm": 20.0}],
         "overshoot_pct": 0.0, "band_exits": 0, "settling_time_s": None, "final_error_m": 3.53}
    scn = {"acceptance": {"max_overshoot_pct": 5.0, "max_band_exits": 1, "max_final_error_m": 0.05}}
    assert metrics.acceptance(scn, M)["final_error_m"] == (False, 3.53, 0.05)
    M["final_error_m"] = -0.02
    assert metrics.acceptance(scn, M)["final_error_m"][0]
    assert "final_error_m" not in metrics.acceptance({"acceptance": {}}, M)
