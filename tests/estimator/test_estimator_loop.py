"""The base state estimator in the full process loop: qm_supervisor + qm_hal (sim, lockstep) +
qm_stand + qm_estimator over real LCM, each run on its own port, asserted from the recorded log
against SIM_TRUTH (same seq).

Acceptance bounds (issue 3): horizontal position error < 2 cm, height error < 1 cm, velocity RMS
error < 0.05 m/s, orientation error < 1 degree -- over the whole run, standing 10 s and under a
50 N push on the trunk for 2 s.
"""

import math
import subprocess

from qmtools.stack import BUILD_DIR, SOURCE_DIR, Log, run_stack

LAUNCH = "sim_estimator_lockstep"
HORIZONTAL_MAX = 0.02
HEIGHT_MAX = 0.01
VELOCITY_RMS_MAX = 0.05
ORIENTATION_MAX_DEG = 1.0


def counter(heartbeat, name):
    return heartbeat.counter_value[heartbeat.counter_name.index(name)]


def quat_angle_deg(a, b):
    dot = abs(sum(x * y for x, y in zip(a, b)))
    na = math.sqrt(sum(x * x for x in a))
    nb = math.sqrt(sum(x * x for x in b))
    return math.degrees(2 * math.acos(min(1.0, dot / (na * nb))))


def errors(log):
    """Per-run error figures of BASE_STATE against SIM_TRUTH of the same seq."""
    truth = {t.seq: t for t in log.channel("SIM_TRUTH")}
    est = log.channel("BASE_STATE")
    assert est, "no BASE_STATE recorded"
    seqs = [e.seq for e in est]
    assert len(seqs) == len(set(seqs)), "a ROBOT_STATE was answered more than once"
    out = {"n": 0, "horizontal": 0.0, "height": 0.0, "vel_sq": 0.0, "orientation_deg": 0.0,
           "worst_seq": {}}
    for e in est:
        assert e.source == e.SOURCE_ESTIMATE
        t = truth.get(e.seq)
        assert t is not None, "BASE_STATE seq %d has no SIM_TRUTH" % e.seq
        assert e.utime == t.utime
        h = math.hypot(e.position[0] - t.base_position[0], e.position[1] - t.base_position[1])
        z = abs(e.position[2] - t.base_position[2])
        o = quat_angle_deg(e.orientation_wxyz, t.base_orientation_wxyz)
        for key, val in (("horizontal", h), ("height", z), ("orientation_deg", o)):
            if val > out[key]:
                out[key] = val
                out["worst_seq"][key] = e.seq
        out["vel_sq"] += sum((e.linear_velocity[i] - t.base_linear_velocity[i]) ** 2 for i in range(3))
        out["n"] += 1
    out["velocity_rms"] = math.sqrt(out["vel_sq"] / out["n"])
    return out


def check_answers_every_state(log, ticks):
    """Every state the estimator received is answered exactly once. Nothing waits for BASE_STATE
    yet (the WBC will), so on a loaded 2-core machine the lockstep HAL can run ahead of a
    descheduled estimator and LCM may lose states before they reach it; those are counted by the
    estimator itself (missed_states) and must account for every gap, and stay rare."""
    states = {s.seq for s in log.channel("ROBOT_STATE")}
    answered = [e.seq for e in log.channel("BASE_STATE")]
    assert len(answered) == len(set(answered)), "a state was answered twice"
    assert set(answered) <= states
    # The answers to the last states may come after the run stopped (the HAL ends the run when
    # its last tick is sent; a descheduled estimator is then a few states behind): a tail after
    # the last answer, up to 50 ms long, is not a loss. Every other state is answered unless the
    # estimator reports it lost.
    assert answered, "the estimator answered no state"
    missing = sorted(set(range(ticks)) - set(answered))
    tail = [k for k in missing if k > max(answered)]
    assert len(tail) <= 50, "the estimator stopped %d states behind the HAL" % len(tail)
    missing = [k for k in missing if k <= max(answered)]
    missed = counter(log.heartbeats("estimator")[-1], "missed_states")
    assert len(missing) <= missed, "%d ROBOT_STATE seqs without BASE_STATE (estimator missed %d), first %s" % (
        len(missing), missed, missing[:10])
    assert len(missing) <= ticks // 20, "the estimator lost %d of %d states" % (len(missing), ticks)
    if missing:
        print("estimator missed %d states (LCM, CPU load)" % len(missing))


def check_bounds(e, what):
    report = ("%s: horizontal %.4f m, height %.4f m, velocity RMS %.4f m/s, orientation %.4f deg "
              "(n = %d, worst at %s)" % (what, e["horizontal"], e["height"], e["velocity_rms"],
                                         e["orientation_deg"], e["n"], e["worst_seq"]))
    print(report)
    assert e["horizontal"] < HORIZONTAL_MAX, report
    assert e["height"] < HEIGHT_MAX, report
    assert e["velocity_rms"] < VELOCITY_RMS_MAX, report
    assert e["orientation_deg"] < ORIENTATION_MAX_DEG, report


def test_standing_10_s(tmp_path):
    run = run_stack(LAUNCH, tmp_path, port=7841, sim_duration=10)
    assert run.returncode == 0, run.stderr[-3000:]
    log = Log(run.log_path)
    assert not log.reader.truncated
    check_answers_every_state(log, 10000)
    check_bounds(errors(log), "standing 10 s")
    hb = log.heartbeats("estimator")[-1]
    assert counter(hb, "rejected_imu_samples") == 0
    assert counter(hb, "rejected_joint_samples") == 0


def test_50_N_push_on_the_trunk_for_2_s(tmp_path):
    # Forward (x) from 2 s to 4 s, then sideways (y) from 5 s to 7 s: 50 N each, on the trunk.
    scenario = tmp_path / "push.toml"
    scenario.write_text(
        '[[disturbance]]\nbody = "base"\nforce = [50.0, 0.0, 0.0]\nstart = 2.0\nduration = 2.0\n\n'
        '[[disturbance]]\nbody = "base"\nforce = [0.0, 50.0, 0.0]\nstart = 5.0\nduration = 2.0\n')
    run = run_stack(LAUNCH, tmp_path, port=7842, sim_duration=9,
                    extra_args={"hal": ["--disturbances", str(scenario)]})
    assert run.returncode == 0, run.stderr[-3000:]
    log = Log(run.log_path)
    check_answers_every_state(log, 9000)
    truth = log.channel("SIM_TRUTH")
    # The pushes happened, for 2 s each, and moved the trunk.
    pushed_x = [t for t in truth if abs(t.disturbance_force[0] - 50.0) < 1e-9]
    pushed_y = [t for t in truth if abs(t.disturbance_force[1] - 50.0) < 1e-9]
    assert abs(len(pushed_x) - 2000) <= 2 and abs(len(pushed_y) - 2000) <= 2
    x0 = truth[0].base_position[0]
    moved = max(abs(t.base_position[0] - x0) for t in pushed_x)
    assert moved > 0.002, "the push did not move the trunk (%.4f m)" % moved
    e = errors(log)
    print("trunk moved up to %.4f m in x under the push" % moved)
    check_bounds(e, "50 N pushes")


def test_truth_mode_forwards_sim_truth_marked_as_truth(tmp_path):
    run = run_stack(LAUNCH, tmp_path, port=7843, sim_duration=1,
                    extra_args={"estimator": ["--truth"]})
    assert run.returncode == 0, run.stderr[-3000:]
    log = Log(run.log_path)
    truth = {t.seq: t for t in log.channel("SIM_TRUTH")}
    est = log.channel("BASE_STATE")
    assert len(est) >= 999
    assert len({e.seq for e in est}) == len(est)
    for e in est:
        assert e.source == e.SOURCE_TRUTH
        t = truth[e.seq]
        assert list(e.position) == list(t.base_position)
        assert list(e.orientation_wxyz) == list(t.base_orientation_wxyz)
        assert list(e.linear_velocity) == list(t.base_linear_velocity)
        assert list(e.angular_velocity) == list(t.base_angular_velocity)
    hbs = log.heartbeats("estimator")
    # Truth mode is what the launch asked for, so it is RUNNING (a run on it can succeed), and
    # the status says it is the simulator's state.
    assert hbs and all(h.state in (h.STATE_RUNNING, h.STATE_STOPPING) for h in hbs)
    assert any(h.state == h.STATE_RUNNING and "truth" in h.status.lower() for h in hbs)


def test_bad_config_is_refused_at_start_naming_the_value(tmp_path):
    text = (SOURCE_DIR / "config" / "estimator.toml").read_text()
    text = text.replace('model = "../robots/scene.xml"', 'model = "%s/robots/scene.xml"' % SOURCE_DIR)
    bad = tmp_path / "estimator.toml"
    bad.write_text(text.replace("kinematic_velocity_stddev = 0.0 ", "kinematic_velocity_stddev = -0.02 "))
    p = subprocess.run([str(BUILD_DIR / "bin" / "qm_estimator"), "--config", str(bad)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "measurement.kinematic_velocity_stddev" in p.stderr and str(bad) in p.stderr, p.stderr
