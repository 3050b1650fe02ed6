"""The full stack in lockstep, both controller modes: qm_hal (sim) -> qm_estimator ->
[qm_admittance] -> qm_wbc -> qm_hal over real LCM under the supervisor, judged on SIM_TRUTH."""

import math
import tomllib

import pytest

from qmtools.stack import SOURCE_DIR, Log, run_stack

NOMINAL = tomllib.loads((SOURCE_DIR / "config" / "robot.toml").read_text())["nominal"]
PORTS = {"ours": 7851, "ci": 7853}


def dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def counter(hb, name):
    return hb.counter_value[hb.counter_name.index(name)]


def no_qp_failure(log):
    wbc = log.heartbeats("wbc")[-1]
    assert counter(wbc, "qp_failures") == 0
    assert counter(wbc, "non_finite_inputs") == 0
    assert all(d.consecutive_failures == 0 for d in log.channel("WBC_DEBUG"))
    hal = log.heartbeats("hal")[-1]
    assert hal.timeouts == 0 and counter(hal, "watchdog_trips") == 0


@pytest.mark.parametrize("mode", ["ours", "ci"])
def test_stands_10_s_holding_the_end_effector(tmp_path, mode):
    run = run_stack("sim_wbc_%s_lockstep" % mode, tmp_path, port=PORTS[mode], sim_duration=10)
    assert run.returncode == 0, run.stderr[-3000:]
    log = Log(run.log_path)
    truth = log.channel("SIM_TRUTH")
    assert len(truth) == 10001
    target = truth[0].ee_position  # the start pose is the nominal pose, the default target
    ee_err = max(dist(t.ee_position, target) for t in truth)
    # The robot is spawned at the nominal pose and lands on its feet in the first ticks: the trunk
    # sags and comes back at the trunk proxy's slow pole (0.73 1/s in ours; with its z proxy as
    # heavy as the robot, Mo >= Ms, the sag is 20 mm, measured 2026-12-18). The landing is bounded
    # on its own; from the first second on the trunk stands within 1 cm.
    landing_err = max(dist(t.base_position, NOMINAL["base_position"]) for t in truth)
    base_err = max(dist(t.base_position, NOMINAL["base_position"]) for t in truth if t.utime >= 1e6)
    print("%s: max end-effector error %.2f mm, max trunk error %.2f mm (%.2f mm with the landing)" % (
        mode, 1e3 * ee_err, 1e3 * base_err, 1e3 * landing_err))
    assert ee_err < 0.005
    assert landing_err < 0.025
    assert base_err < 0.01
    no_qp_failure(log)
    cmds = log.channel("JOINT_CMD")
    assert sorted(c.seq for c in cmds) == list(range(len(cmds))), "every state answered once"


@pytest.mark.parametrize("mode", ["ours", "ci"])
def test_a_20_N_push_on_the_end_effector_is_yielded_to_and_recovered_from(tmp_path, mode):
    scenario = tmp_path / "push.toml"
    scenario.write_text('[[disturbance]]\nbody = "j2n6s300_end_effector"\nsite = "end_effector"\n'
                        'force = [20.0, 0.0, 0.0]\nstart = 1.0\nduration = 1.0\n')
    run = run_stack("sim_wbc_%s_lockstep" % mode, tmp_path, port=PORTS[mode] + 1, sim_duration=5,
                    extra_args={"hal": ["--disturbances", str(scenario)]})
    assert run.returncode == 0, run.stderr[-3000:]
    log = Log(run.log_path)
    truth = log.channel("SIM_TRUTH")
    x0 = truth[0].ee_position[0]
    pushed = [t.ee_position[0] - x0 for t in truth if 1.0 < t.utime * 1e-6 <= 2.0]
    after = [dist(t.ee_position, truth[0].ee_position) for t in truth if t.utime * 1e-6 > 4.0]
    print("%s: displacement while pushed %.2f mm, error 2-3 s after release %.2f mm" % (mode, 1e3 * max(pushed), 1e3 * max(after)))
    # Yielded: moved along the push (a stiff position controller would hold within ~0.1 mm). The
    # 2000 N/m impedance alone gives F / K = 1 cm at equilibrium; cI gets there within the second,
    # ours approaches it through its overdamped proxy (Do) and gets ~2 mm in 1 s.
    assert max(pushed) > 0.001
    # Recovered: back within the 5 mm holding tolerance.
    assert max(after) < 0.005
    # Unsaturated: the arm stayed inside its limits and nothing failed.
    no_qp_failure(log)
    limit = 20.0
    assert all(abs(c.tau_ff[12 + i]) <= limit + 1e-6 for c in log.channel("JOINT_CMD") for i in range(6))


def test_qp_failures_are_never_silent_and_end_in_damping(tmp_path):
    # Fault injection: the solutions of 20 ticks from seq 1500 count as failed. The first
    # failure.max_in_a_row - 1 answers repeat the last valid torques with damping; then the WBC
    # asks the HAL for damping until it is restarted, which the HAL applies and reports.
    wbc = tomllib.loads((SOURCE_DIR / "config" / "wbc.toml").read_text())
    n = wbc["failure"]["max_in_a_row"]
    run = run_stack("sim_wbc_ours_lockstep", tmp_path, port=7857, sim_duration=2,
                    extra_args={"wbc": ["--inject-qp-failures", "1500", "20"]})
    # The run ends on schedule, in the damping the WBC asked for: the supervisor says so (exit 3).
    assert run.returncode == 3, run.stderr[-3000:]
    assert "DEGRADED: process 'hal' ended in a safe or fallback mode: damping: the controller asked for it" in run.stderr \
        or "DEGRADED: process 'wbc'" in run.stderr, run.stderr[-3000:]
    assert "QP failed at seq 1500" in run.stderr
    log = Log(run.log_path)
    cmds = {c.seq: c for c in log.channel("JOINT_CMD")}
    good = cmds[1499]
    for k in range(1500, 1500 + n - 1):
        c = cmds[k]
        assert c.mode == c.MODE_TORQUE
        assert list(c.tau_ff) == list(good.tau_ff), "the last valid torques"
        assert list(c.kd) == wbc["failure"]["fallback_kd"]
    # ... and keeps asking (latched) after the failures stop.
    for k in range(1500 + n - 1, max(cmds) + 1):
        assert cmds[k].mode == cmds[k].MODE_DAMPING
    debug = {d.seq: d for d in log.channel("WBC_DEBUG")}
    assert [debug[k].consecutive_failures for k in range(1499, 1502)] == [0, 1, 2]
    hb = log.heartbeats("wbc")[-1]
    assert counter(hb, "qp_failures") == 20
    assert counter(hb, "damping_requests") == 1
    states = log.channel("ROBOT_STATE")
    assert any(s.hal_state == s.HAL_DAMPING for s in states if s.seq > 1505)
