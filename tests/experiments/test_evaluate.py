"""qm evaluate (qmtools/experiments/evaluate.py): the draw is fixed by its seed, a push is judged
along its own direction, and a short draw runs through the real stack for mode ours with the
scenarios' acceptance."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

SOURCE = Path(os.environ.get("QM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("QM_BUILD_DIR", SOURCE / "build"))
from qmtools.experiments import evaluate

PORT = 7934  # 7934-7935


def test_the_draw_is_fixed_by_its_seed_and_covers_both_bodies():
    a, b = evaluate.draw_cases(10, 2024), evaluate.draw_cases(10, 2024)
    assert a == b
    assert a != evaluate.draw_cases(10, 2025)
    assert {c["body"] for c in a} == {"ee", "trunk"}
    assert [c["gait"] for c in a] == ["stand"] * 6 + ["trot"] * 2 + ["stand"] * 2
    assert len({c["pose"] for c in evaluate.draw_cases(40, 2024)}) == len(evaluate.ARM_POSES)
    for c in a:
        bound = min(c["friction_bound_N"], c["tipping_bound_N"] or math.inf, c["stance_bound_N"] or math.inf)
        assert 10 <= c["force_N"] <= min(60, evaluate.STABILITY_MARGIN * bound) + 0.05, c
        assert 0.1 <= c["duration_s"] <= 2.0 and 2.5 <= c["start_s"] <= 4.0
        assert c["body"] == "ee" or c["elevation_deg"] == 0.0


def direction(azimuth_deg, elevation_deg):
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]


def test_every_arm_pose_meets_the_rule_that_admits_it():
    for pose in evaluate.ARM_POSES:
        problems, torques = evaluate.pose_check(pose)
        assert not problems, (pose, problems)
        st = evaluate.stance(pose)
        moved = math.dist(st["point"]["ee"], evaluate.stance()["point"]["ee"])
        assert pose == "nominal" or 0.15 < moved < 0.25, (pose, moved)
    # The rule can fail: the arm stretched out forward holds more than half its limit at joint 2.
    evaluate.ARM_POSE_OFFSETS["stretched"] = (0.0, 0.9, 1.2)
    try:
        problems, torques = evaluate.pose_check("stretched")
    finally:
        del evaluate.ARM_POSE_OFFSETS["stretched"]
    assert any("joint 2" in p for p in problems), (problems, torques)


def test_the_bounds_put_the_centre_of_pressure_on_the_support_edge():
    mu = 0.3
    st = evaluate.stance()
    w = st["mass"] * evaluate.GRAVITY
    # Horizontal: friction is mu m g whatever the azimuth; the tipping bound is where the centre
    # of pressure reaches the edge the push points at.
    f, t = evaluate.push_bounds(direction(90, 0), "ee", mu, st)
    assert f == pytest.approx(mu * w)
    cop = evaluate.centre_of_pressure([t * v for v in direction(90, 0)], st["point"]["ee"], st)
    assert cop[1] == pytest.approx(st["support_y"][1], abs=1e-9)
    # Across, the support is 0.28 m wide against 0.48 m long: a sideways push on the end-effector
    # (0.89 m up) tips the robot at 42 N, 60 % of a forward one (70 N).
    forward = evaluate.push_bounds(direction(0, 0), "ee", mu, st)[1]
    assert 40 < t < 44 and 68 < forward < 72 and t < 0.62 * forward, (t, forward)
    # Lifting pushes unload the feet, and friction follows the normal force.
    f_up, _ = evaluate.push_bounds(direction(0, 20), "ee", mu, st)
    assert f_up == pytest.approx(mu * w / (math.cos(math.radians(20)) + mu * math.sin(math.radians(20))))
    # A push straight down adds normal force only: it never slides the feet.
    assert evaluate.push_bounds([0, 0, -1], "trunk", mu, st) == (math.inf, math.inf)
    # The arm raised 0.21 m gives a forward push a longer lever: it tips the robot at a lower force.
    assert evaluate.push_bounds(direction(0, 0), "ee", mu, evaluate.stance("high"))[1] < 0.85 * forward


def test_the_stance_capacity_is_a_holding_set_of_foot_forces_and_never_above_the_tipping_bound():
    mu = 0.3
    st = evaluate.stance()
    for az in range(0, 360, 15):
        d = direction(az, 0)
        _, tipping = evaluate.push_bounds(d, "ee", mu, st)
        capacity = evaluate.stance_capacity(d, "ee", mu, st)
        # Feet with f_z >= 0 hold a moment only with the centre of pressure inside their rectangle.
        assert capacity <= tipping + 1e-6, (az, capacity, tipping)
    # Backward and to the left on the lowered hand (randomized case 3 of seed 2024, which fell at
    # 58 N): the push unloads the right front foot, and the three others' pyramids hold 60 N, not
    # the 78 N of friction on the whole weight nor the 97 N of tipping.
    low = evaluate.stance("low")
    d = direction(149.7, 9.1)
    friction, tipping = evaluate.push_bounds(d, "ee", mu, low)
    capacity = evaluate.stance_capacity(d, "ee", mu, low)
    assert 57 < capacity < 63 and capacity < 0.8 * friction and capacity < 0.7 * tipping, (capacity, friction, tipping)
    # The legs' torque limits are in it. The knees hold the standing robot at a fifth of their
    # strength, not at a tenth; at 30 % a forward push on the hand is held to 38 N, not 69 N.
    def legs_at(share):
        return dict(st, legs=[[(o, a, share * lim) for o, a, lim in leg] for leg in st["legs"]])

    assert evaluate.stance_capacity(direction(0, 0), "trunk", mu, legs_at(0.1)) is None  # cannot even stand
    full = evaluate.stance_capacity(direction(0, 0), "ee", mu, st)
    assert 68 < full < 71 and 35 < evaluate.stance_capacity(direction(0, 0), "ee", mu, legs_at(0.3)) < 0.6 * full


def test_the_two_pushes_that_fell_in_both_modes_were_beyond_the_tipping_bound():
    # The draw of 2026-12-17 (before the bounds): cases 9 and 11, 53.4 N and 50.2 N on the
    # end-effector, mostly sideways, fell with ours and with cI. Their tipping bounds are below.
    for force, az, el in ((53.4, 113.9, -11.4), (50.2, 114.9, 18.4)):
        _, t = evaluate.push_bounds(direction(az, el), "ee", 0.3, evaluate.stance())
        assert t < force, (force, t)


def test_a_case_pushes_and_is_judged_along_its_own_direction():
    c = evaluate.draw_cases(2, 2024)[1]
    scn = evaluate.scenario_for(c)
    d = scn["scenario"]["direction"]
    assert abs(math.hypot(*d) - 1) < 1e-12
    f = scn["disturbance"][0]["force"]
    assert all(abs(fi - c["force_N"] * di) < 1e-9 for fi, di in zip(f, d))
    assert scn["scenario"]["duration"] == round(c["start_s"] + c["duration_s"] + 5.0, 3)
    assert scn["target"]["arm_joint_positions"] == evaluate.arm_joint_positions(c["pose"])
    # A trotting case is trunk_push_trot with the case's push, where the body's scenario applies it.
    trot = next(c for c in evaluate.draw_cases(8, 2024) if c["gait"] == "trot" and c["body"] == "ee")
    scn = evaluate.scenario_for(trot)
    assert scn["command"][0]["gait"] == "trot" and scn["scenario"]["response"] == "ee"
    assert scn["disturbance"][0]["body"] == "j2n6s300_end_effector"
    assert scn["scenario"]["duration"] == round(trot["start_s"] + trot["duration_s"] + 8.0, 3)


def test_a_case_is_written_as_a_scenario_with_its_fields_changed(tmp_path):
    import tomllib
    out = tmp_path / "case7.toml"
    evaluate.main(["--write-scenario", "7", str(out), "--set", "force_N=0.5", "--set", "pose=left",
                   "--sensors", "datasheet", "--state", "estimator"])
    scn = tomllib.loads(out.read_text())
    case = evaluate.draw_cases(7, 2024)[6]
    assert case["gait"] == "trot" and scn["command"][0]["gait"] == "trot"
    assert math.hypot(*scn["disturbance"][0]["force"]) == pytest.approx(0.5)
    assert scn["disturbance"][0]["start"] == case["start_s"]
    assert scn["target"]["arm_joint_positions"] == evaluate.arm_joint_positions("left")
    assert scn["scenario"]["sensors"] == "datasheet" and scn["scenario"]["state"] == "estimator"
    for bad in (["--set", "pose=up"], ["--set", "case=3"], ["--set", "force_N=strong"]):
        with pytest.raises(SystemExit) as e:
            evaluate.main(["--write-scenario", "7", str(out)] + bad)
        assert e.value.code == 2


def test_a_short_draw_runs_and_ours_meets_the_acceptance(tmp_path):
    r = subprocess.run([sys.executable, "-m", "qmtools.experiments.evaluate", "--cases", "2", "--modes", "ours",
                        "--build-dir", str(BUILD), "--out", str(tmp_path), "--port", str(PORT), "--keep-logs"],
                       capture_output=True, text=True, timeout=600)
    print(r.stdout[-4000:])
    assert r.returncode == 0, r.stderr[-4000:]
    result = json.loads((tmp_path / "evaluate.json").read_text())
    assert [run["case"]["body"] for run in result["runs"]] == ["ee", "trunk"]
    for run in result["runs"]:
        m = run["metrics"]
        # Along its own direction the push moves the robot (a trunk push of 37 N: about 0.5 mm), far
        # more than the offset before it; judged along a wrong axis it would barely show.
        assert m["peak_deviation_m"] > 10 * max(m["pre_push_offset_m"] or 0.0, 1e-5), m["peak_deviation_m"]
        failed = [k for k, v in run["acceptance"].items() if not v["pass"]]
        assert not failed, (run["case"], failed)
    assert "| every criterion | 2 |" in (tmp_path / "evaluate.md").read_text()

    # The stance the bounds are computed on (evaluate.stance, forward kinematics of the case's arm
    # pose) is the robot of this run before the push.
    from qmtools.lcmlog import Decoder, LogReader
    dec, before = Decoder(), None
    for ev in LogReader(str(tmp_path / "runs" / "case01_ours" / "run.lcmlog")):
        if ev.channel == "SIM_TRUTH":
            m = dec.decode(ev.data)
            if m.utime > 1e6 * (result["runs"][0]["case"]["start_s"] - 0.1):
                break
            before = m
    st = evaluate.stance(result["runs"][0]["case"]["pose"])
    for foot in before.foot_position:
        assert min(abs(foot[0] - e) for e in st["support_x"]) < 0.005, before.foot_position
        assert min(abs(foot[1] - e) for e in st["support_y"]) < 0.005, before.foot_position
    normal = sum(f[2] for f in before.foot_force)
    cop = [sum(f[2] * p[k] for f, p in zip(before.foot_force, before.foot_position)) / normal for k in (0, 1)]
    assert math.dist(cop, st["com"][:2]) < 0.005, cop
    assert math.dist(before.ee_position, st["point"]["ee"]) < 0.005, list(before.ee_position)
    assert math.dist(before.base_position, st["point"]["trunk"]) < 0.005, list(before.base_position)

    # Case 2 pushes the trunk at azimuth 273 deg, mostly along -y: judged along its direction, its
    # peak is the trunk's largest excursion that way; along x (the scenarios' axis) it is a fifth.
    from qmtools.experiments import metrics
    trunk = result["runs"][1]
    S = metrics.load_series(tmp_path / "runs" / "case02_ours" / "run.lcmlog")
    d = trunk["case"]["azimuth_deg"]
    along = S["base_pos"][:, :2] @ [math.cos(math.radians(d)), math.sin(math.radians(d))]
    peak = trunk["metrics"]["peak_deviation_m"]
    assert abs(peak) <= abs(along - along[0]).max() + 1e-6
    x = S["base_pos"][:, 0]
    assert abs(x - x[0]).max() < 0.5 * abs(peak), "the x excursion of a push mostly along -y"

    # --from-logs judges the kept logs again without running anything, to the same figures.
    again = subprocess.run([sys.executable, "-m", "qmtools.experiments.evaluate", "--cases", "2", "--modes", "ours",
                            "--out", str(tmp_path), "--from-logs"], capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-4000:]
    rejudged = json.loads((tmp_path / "evaluate.json").read_text())
    assert [r["metrics"] for r in rejudged["runs"]] == [r["metrics"] for r in result["runs"]]
    # --plot-worst lists the failing runs (none here) and a push's figure is drawn from its log.
    plotted = subprocess.run([sys.executable, "-m", "qmtools.experiments.evaluate", "--cases", "2", "--modes", "ours",
                              "--out", str(tmp_path), "--from-logs", "--plot-worst", "2"],
                             capture_output=True, text=True, timeout=120)
    assert plotted.returncode == 0, plotted.stderr[-4000:]
    assert "- ours, standing: none failed" in (tmp_path / "evaluate.md").read_text()
    from qmtools.experiments import plots
    scn = evaluate.scenario_for(trunk["case"])
    plots.push_response(scn, {"ours": S}, {"ours": trunk["metrics"]}, tmp_path / "case02.png")
    assert (tmp_path / "case02.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    missing = subprocess.run([sys.executable, "-m", "qmtools.experiments.evaluate", "--cases", "3", "--modes", "ours",
                              "--out", str(tmp_path), "--from-logs"], capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "case03_ours" in missing.stderr, missing.stderr

    # --resume runs again only what has no complete run (here case 2, its HAL stats removed) and
    # judges the rest from its log; a lockstep run repeats to the same figures.
    log1 = tmp_path / "runs" / "case01_ours" / "run.lcmlog"
    before = log1.stat().st_mtime_ns
    (tmp_path / "runs" / "case02_ours" / "hal_stats.json").unlink()
    resumed = subprocess.run([sys.executable, "-m", "qmtools.experiments.evaluate", "--cases", "2", "--modes", "ours",
                              "--build-dir", str(BUILD), "--out", str(tmp_path), "--port", str(PORT), "--resume"],
                             capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-4000:]
    assert log1.stat().st_mtime_ns == before, "case 1 was judged from its log, not run again"
    assert (tmp_path / "runs" / "case02_ours" / "hal_stats.json").is_file(), "case 2 ran again"
    again = json.loads((tmp_path / "evaluate.json").read_text())
    assert [r["metrics"] for r in again["runs"]] == [r["metrics"] for r in result["runs"]]


def test_the_worst_runs_are_the_falls_first_then_the_most_criteria_failed():
    cases = [{"case": n} for n in range(1, 7)]
    ok, bad = (True, 0, 0), (False, 0, 0)
    results = {
        (1, "ours"): ({"fell": False, "overshoot_pct": 1.0}, {"no_fall": ok, "overshoot_pct": ok}),  # passes
        (2, "ours"): ({"fell": True, "fell_time_s": 5.0}, {"no_fall": bad, "overshoot_pct": ok}),
        (3, "ours"): ({"fell": False, "overshoot_pct": 40.0, "band_exits": 3},
                      {"no_fall": ok, "overshoot_pct": bad, "band_exits": bad}),
        (4, "ours"): ({"fell": True, "fell_time_s": 3.5}, {"no_fall": bad}),
        (5, "ours"): ({"fell": False, "overshoot_pct": 90.0}, {"no_fall": ok, "overshoot_pct": bad}),
        (6, "ours"): (None, {}),  # a run that failed to run is not judged, so not among the worst
    }
    assert evaluate.worst_cases(results, cases, "ours", 10) == [4, 2, 3, 5]
    assert evaluate.worst_cases(results, cases, "ours", 2) == [4, 2]
    assert evaluate.worst_cases(results, cases, "ci", 3) == []


def test_a_kept_run_knows_how_it_ended_and_an_unfinished_one_is_none(tmp_path):
    from qmtools.experiments.experiment import run_outcome
    (tmp_path / "run.lcmlog").write_bytes(b"")
    assert evaluate.kept_run(tmp_path) is None, "no hal_stats.json: the HAL never finished"
    (tmp_path / "hal_stats.json").write_text('{"timeouts": 0}')
    (tmp_path / "supervisor.stderr.txt").write_text("qm run: FAILED: process 'controller' missed heartbeat\n")
    r = evaluate.kept_run(tmp_path)
    assert r["returncode"] == 1 and run_outcome(r["returncode"], r["stderr_tail"]) == "failed"
    assert evaluate.kept_run(tmp_path, returncode=0)["returncode"] == 0  # the earlier evaluate.json wins
    (tmp_path / "supervisor.stderr.txt").write_text("DEGRADED: wbc: QP failed repeatedly\n")
    assert run_outcome(evaluate.kept_run(tmp_path)["returncode"], "DEGRADED: x").startswith("degraded")
