#!/usr/bin/env python3
"""qm evaluate: the push acceptance on pushes nobody tuned for, drawn at random with a fixed seed.

Every gain and threshold of qm is set by a rule from the model (docs/algorithm.md), and the
scenarios of docs/experiments.md push along x in one pose. This draws --cases pushes, each from
ee_push or trunk_push_stance (standing) or trunk_push_trot (trotting in place) with the push and
the arm's pose changed:

  body        end-effector or trunk, alternating
  gait        standing, or trotting in place for cases 7 and 8 of every 8 (a quarter)
  arm pose    one of ARM_POSES, uniformly: the start pose and the controllers' target (the
              nominal pose and the end-effector moved ~0.2 m left, right, up, down and forward;
              the rule that admits a pose is in ARM_POSES' comment, checked by ctest)
  direction   azimuth uniform in [0, 360) deg; on the end-effector also an elevation uniform in
              [-20, 20] deg (the trunk is pushed horizontally)
  strength    uniform in [10, F_max] N, F_max = min(60 N, 0.8 x the push's stance bound): the
              largest force of that direction and point at which the stance holds quasi-statically,
              the smallest of three (on the pose's stance from qmtools.kinematics, all printed per
              case):
                friction  |F_horizontal| <= mu (m g - F_z)
                tipping   the centre of pressure of weight and push stays in the support rectangle
                stance    some foot forces hold the robot still as the WBC models them: each foot
                          in its friction pyramid, forces and moments in balance, every leg joint
                          within its torque limit (stance_capacity, a linear programme). Where
                          friction and tipping interact it is the smaller: a push that unloads a
                          foot leaves the other pyramids to carry it (60 N instead of 78 N)
              0.8 is the stability margin: the push may use at most 80 % of what the stance can
              hold (the controller needs the rest to move the trunk and arm while pushed).
              A trot gets the same bound: the same weight rests on two feet under the same hips,
              and its foot placement, not a static support, answers the moment.
  duration    uniform in [0.1, 2.0] s
  start       uniform in [2.5, 4.0] s; the run ends 5 s after the release (8 s in a trot, which
              yields by stepping and walks back)

and runs each in every mode. The response is judged along the push's own direction, against the
base scenario's [acceptance] (standing: no fall, arm torques within limits, overshoot <= 5 %, <= 1
band exit, settled within 3 s; trotting: the same without the settling time, trunk_push_trot.toml
says why). The acceptance is asserted for mode ours only where the scenarios assert it; here it is
counted for both modes, per gait and in all, and the exit code is 0 whenever every run ran.

Writes <out>/evaluate.json (cases and every metric) and <out>/evaluate.md (one row per case, the
pass counts per criterion and mode). With --plot-worst K, also a figure of each mode's K worst
failing runs, standing and trotting (<out>/worst/caseNN.png: the error along the push of every
mode, the bands, the trunk's height and tilt), listed at the end of evaluate.md. Defaults: 20
cases, seed 2024, both modes, about 15 s of wall time per standing run on a 2-core machine (about
25 s trotting). Not part of ctest (tests/experiments runs a short draw). `./qm sweep --random N
--seed S` runs the same.
"""

import argparse
import json
import math
import random
import shutil
import sys
import time
import tomllib
from functools import lru_cache
from pathlib import Path

import numpy as np

from qmtools import kinematics, toml_write
from qmtools.experiments import runner

SOURCE = runner.SOURCE
BASE_SCENARIO = {("stand", "ee"): "ee_push", ("stand", "trunk"): "trunk_push_stance",
                 ("trot", "ee"): "trunk_push_trot", ("trot", "trunk"): "trunk_push_trot"}
SETTLE_AFTER_S = {"stand": 5.0, "trot": 8.0}  # how long a run goes on after the release
GRAVITY = kinematics.GRAVITY
FORCE_RANGE_N = (10.0, 60.0)
STABILITY_MARGIN = 0.8  # a push may use at most this fraction of its stance bound (module docstring)

# The arm's start poses of the draw: joints 1, 2, 3 of the nominal pose (config/robot.toml)
# turned by the offsets given [rad], wrist as nominal. The end-effector (forward kinematics, at
# the nominal trunk) moves by about 0.2 m each way. The rule that admits a pose (ctest
# experiments_evaluate): inside the URDF's joint limits; gravity needs at most half of the arm's
# 20 N m torque limit at every joint (the other half is left to the push and the motion); the
# end-effector at least 0.3 m above the trunk's origin and in front of the arm's base, where the
# arm works on this robot.
ARM_POSE_OFFSETS = {
    "nominal": (0.0, 0.0, 0.0),   # end-effector (0.333, 0.000, 0.893) m
    "left": (-0.6, 0.0, 0.0),     # (0.275, 0.188, 0.893)
    "right": (0.6, 0.0, 0.0),     # (0.275, -0.188, 0.893)
    "high": (0.0, 0.0, 0.6),      # (0.360, -0.027, 1.106)
    "low": (0.0, 0.4, -0.3),      # (0.318, 0.015, 0.726)
    "forward": (-0.35, 0.5, 0.6),  # (0.510, 0.022, 0.921)
}
ARM_POSES = tuple(ARM_POSE_OFFSETS)
ARM_POSE_GRAVITY_SHARE = 0.5
FOOT_RADIUS_M = 0.0265  # robots/README.md
ARM_POSE_MIN_HEIGHT_M = 0.3


def nominal():
    """config/robot.toml's [nominal] section."""
    return tomllib.loads((SOURCE / "config" / "robot.toml").read_text())["nominal"]


def arm_joint_positions(pose):
    """The arm's 6 start angles [rad] of a pose of ARM_POSES."""
    arm = list(nominal()["joint_positions"][12:18])
    for i, d in enumerate(ARM_POSE_OFFSETS[pose]):
        arm[i] = round(arm[i] + d, 6)
    return arm


@lru_cache(maxsize=1)
def _model():
    return kinematics.Kinematics()


def _posed(pose):
    """(the 18 joint angles, the kinematics.Pose) of the robot standing in `pose` at the nominal trunk."""
    n = nominal()
    q = list(n["joint_positions"][:12]) + arm_joint_positions(pose)
    return q, _model().pose(q, n["base_position"])


def stance(pose="nominal"):
    """The standing robot in `pose` before a push, from the URDF's forward kinematics at the
    nominal trunk: the support rectangle (foot centres), the centre of mass's projection (= the
    centre of pressure at rest) and the points the pushes act at (ctest experiments_evaluate checks
    them against SIM_TRUTH of a run)."""
    _, p = _posed(pose)
    feet = [p.point(f) for f in kinematics.FEET]
    legs = [[(p.joint_frame[j][0], p.joint_frame[j][1], _model().joints[j]["effort"])
             for j in kinematics.HAL_JOINTS[3 * i:3 * i + 3]] for i in range(4)]
    return {
        "com": tuple(float(v) for v in p.com),
        "contacts": [f - [0.0, 0.0, FOOT_RADIUS_M] for f in feet],  # where the feet touch the floor
        "legs": legs,  # per foot: (origin, axis, torque limit) of HAA, HFE, KFE
        "support_x": (min(f[0] for f in feet), max(f[0] for f in feet)),
        "support_y": (min(f[1] for f in feet), max(f[1] for f in feet)),
        "point": {"ee": tuple(float(v) for v in p.point(kinematics.END_EFFECTOR)),
                  "trunk": tuple(float(v) for v in p.point(_model().root))},
        "mass": _model().total_mass,
    }


def pose_check(pose):
    """The reasons `pose` is not admissible by ARM_POSES' rule (empty: admissible), and its
    gravity torques [N m] per arm joint."""
    q, p = _posed(pose)
    n = nominal()
    problems = ["%s outside its limits" % j for j in _model().out_of_limits(q)]
    torques = [p.gravity_torque(j) for j in kinematics.HAL_JOINTS[12:]]
    limit = tomllib.loads((SOURCE / "config" / "wbc.toml").read_text())["limits"]["arm_torque_limit"]
    for j, (tau, lim) in enumerate(zip(torques, limit)):
        if abs(tau) > ARM_POSE_GRAVITY_SHARE * lim:
            problems.append("joint %d holds %.1f N m against gravity, over %g %% of %g N m" % (
                j + 1, tau, 100 * ARM_POSE_GRAVITY_SHARE, lim))
    ee, base = p.point(kinematics.END_EFFECTOR), p.point("j2n6s300_link_base")
    if ee[2] - n["base_position"][2] < ARM_POSE_MIN_HEIGHT_M:
        problems.append("end-effector %.3f m above the trunk's origin" % (ee[2] - n["base_position"][2]))
    if ee[0] <= base[0]:
        problems.append("end-effector behind the arm's base")
    return problems, torques


CRITERIA = ("no_fall", "arm_torques_within_limits", "overshoot_pct", "band_exits", "settling_time_s",
            "final_error_m")


def centre_of_pressure(force, point, stance):
    """Where the ground's resultant acts when the robot stands still under its weight and `force`
    at `point` (moments about the ground's origin; None once the push lifts the robot off)."""
    fx, fy, fz = force
    px, py, pz = point
    w = stance["mass"] * GRAVITY
    normal = w - fz
    if normal <= 0:
        return None
    cx, cy = stance["com"][:2]
    return ((w * cx + pz * fx - px * fz) / normal, (w * cy + pz * fy - py * fz) / normal)


def push_bounds(direction, body, mu, stance):
    """(friction, tipping): the largest force along the unit vector `direction` on `body` at which
    the standing robot neither slides (|F_horizontal| <= mu (m g - F_z)) nor tips (the centre of
    pressure inside the support rectangle), quasi-statically. The centre of pressure moves along a
    straight line as the force grows, so the tipping bound is the one crossing, found by bisection."""
    w = stance["mass"] * GRAVITY
    horizontal = math.hypot(direction[0], direction[1])
    denominator = horizontal + mu * direction[2]
    friction = mu * w / denominator if denominator > 0 else math.inf
    (x0, x1), (y0, y1) = stance["support_x"], stance["support_y"]

    def holds(s):
        cop = centre_of_pressure([s * d for d in direction], stance["point"][body], stance)
        return cop is not None and x0 <= cop[0] <= x1 and y0 <= cop[1] <= y1

    lo, hi = 0.0, 10.0 * w
    if holds(hi):
        return friction, math.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return friction, lo


def stance_capacity(direction, body, mu, stance):
    """The largest force along the unit vector `direction` on `body` that some set of foot forces
    holds still, as the WBC models them: each foot inside its friction pyramid (|f_x|, |f_y| <=
    mu f_z, f_z >= 0), the forces and moments of weight, push and feet in balance, and every leg
    joint inside its torque limit (the URDF's effort). The friction and tipping bounds are two
    projections of this one; it is smaller than both where they interact (a push that unloads
    two feet leaves the others' pyramids to carry it). A linear programme in the 12 foot forces and
    the push's strength (scipy's HiGHS); None if the robot cannot stand at all."""
    from scipy.optimize import linprog

    d = np.asarray(direction, dtype=float)
    com = np.asarray(stance["com"])
    n = 13  # 12 foot forces, then the strength

    def cross_matrix(r):
        return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])

    A_eq, b_eq = np.zeros((6, n)), np.zeros(6)
    for i, r in enumerate(stance["contacts"]):
        A_eq[0:3, 3 * i:3 * i + 3] = np.eye(3)
        A_eq[3:6, 3 * i:3 * i + 3] = cross_matrix(np.asarray(r) - com)
    A_eq[0:3, 12] = d
    A_eq[3:6, 12] = np.cross(np.asarray(stance["point"][body]) - com, d)
    b_eq[2] = stance["mass"] * GRAVITY  # moments about the centre of mass: the weight has none
    A_ub, b_ub = [], []
    for i, r in enumerate(stance["contacts"]):
        for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            row = np.zeros(n)
            row[3 * i:3 * i + 3] = (sx, sy, -mu)
            A_ub.append(row)
            b_ub.append(0.0)
        row = np.zeros(n)
        row[3 * i + 2] = -1.0
        A_ub.append(row)
        b_ub.append(0.0)
        for origin, axis, limit in stance["legs"][i]:
            # The joint's torque that holds the foot's force: axis . ((r - origin) x f).
            g = np.cross(np.asarray(r) - origin, axis)
            for sign in (1.0, -1.0):
                row = np.zeros(n)
                row[3 * i:3 * i + 3] = sign * g
                A_ub.append(row)
                b_ub.append(limit)
    cost = np.zeros(n)
    cost[12] = -1.0
    res = linprog(cost, A_ub=np.array(A_ub), b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                  bounds=[(None, None)] * 12 + [(0.0, 10.0 * stance["mass"] * GRAVITY)], method="highs")
    if res.status != 0:
        return None
    return float(res.x[12]) if res.x[12] < 10.0 * stance["mass"] * GRAVITY - 1e-6 else math.inf


def draw_cases(n, seed, mu=None):
    """The pushes: a list of dicts, the same for the same (n, seed). The force is drawn in
    [10, F_max] (module docstring) with the same random number as an unbounded draw in [10, 60]."""
    if mu is None:
        mu = friction_bound()[1]
    rng = random.Random(seed)
    stances = {pose: stance(pose) for pose in ARM_POSES}
    cases = []
    for i in range(n):
        body = "ee" if i % 2 == 0 else "trunk"
        gait = "trot" if (i // 2) % 4 == 3 else "stand"
        azimuth = rng.uniform(0.0, 360.0)
        elevation = rng.uniform(-20.0, 20.0) if body == "ee" else 0.0
        u = rng.random()
        duration, start = rng.uniform(0.1, 2.0), rng.uniform(2.5, 4.0)
        pose = rng.choice(ARM_POSES)
        d = direction_of({"azimuth_deg": azimuth, "elevation_deg": elevation})
        friction, tipping = push_bounds(d, body, mu, stances[pose])
        capacity = stance_capacity(d, body, mu, stances[pose])
        if capacity is None:
            raise SystemExit("evaluate: the arm pose '%s' cannot stand (no foot forces hold it)" % pose)
        upper = min(FORCE_RANGE_N[1], STABILITY_MARGIN * min(friction, tipping, capacity))
        cases.append({
            "case": i + 1,
            "body": body,
            "gait": gait,
            "pose": pose,
            "azimuth_deg": round(azimuth, 1),
            "elevation_deg": round(elevation, 1),
            "force_N": round(FORCE_RANGE_N[0] + u * (upper - FORCE_RANGE_N[0]), 1),
            "duration_s": round(duration, 2),
            "start_s": round(start, 2),
            "friction_bound_N": round(friction, 1),
            "tipping_bound_N": round(tipping, 1) if math.isfinite(tipping) else None,
            "stance_bound_N": round(capacity, 1) if math.isfinite(capacity) else None,
        })
    return cases


def friction_bound():
    """(mu m g, mu, m): the most horizontal force the stance can oppose in the base scenarios."""
    _, scn = runner.load_scenario(BASE_SCENARIO[("stand", "ee")])
    mu = float(scn["scenario"]["controller_mu"])
    m = _model().total_mass
    return mu * m * GRAVITY, mu, m


def direction_of(case):
    az, el = math.radians(case["azimuth_deg"]), math.radians(case["elevation_deg"])
    return [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]


def scenario_for(case, trunk_force_estimate=None, sensors=None, state=None):
    """The base scenario with this case's push and arm pose, judged along the push (and, if given,
    another admittance.trunk_force_estimate than the shipped one, a sensor profile of
    config/sensors/, another state than the base scenario's: "truth" or "estimator")."""
    gait = case.get("gait", "stand")
    _, scn = runner.load_scenario(BASE_SCENARIO[(gait, case["body"])])
    _, ee_scn = runner.load_scenario(BASE_SCENARIO[("stand", "ee")])
    if trunk_force_estimate is not None:
        scn["scenario"]["trunk_force_estimate"] = trunk_force_estimate
    if sensors is not None:
        scn["scenario"]["sensors"] = sensors
    if state is not None:
        scn["scenario"]["state"] = state
    if case.get("pose", "nominal") != "nominal":
        scn.setdefault("target", {})["arm_joint_positions"] = arm_joint_positions(case["pose"])
    d = direction_of(case)
    scn["scenario"]["direction"] = d
    scn["scenario"]["response"] = case["body"]
    scn["scenario"]["duration"] = round(case["start_s"] + case["duration_s"] + SETTLE_AFTER_S[gait], 3)
    scn["scenario"]["description"] = "case %d: %g N on the %s, azimuth %g deg, elevation %g deg, %g s from t = %g s, %s, arm %s" % (
        case["case"], case["force_N"], "end-effector" if case["body"] == "ee" else "trunk", case["azimuth_deg"],
        case["elevation_deg"], case["duration_s"], case["start_s"], "trotting" if gait == "trot" else "standing",
        case.get("pose", "nominal"))
    # The push of the base scenario of this body (the trot's pushes the trunk): where it acts.
    push = dict((ee_scn if case["body"] == "ee" else scn)["disturbance"][0])
    push["force"] = [case["force_N"] * v for v in d]
    push["start"] = case["start_s"]
    push["duration"] = case["duration_s"]
    scn["disturbance"] = [push]
    return scn


def kept_run(run_dir, returncode=None):
    """A run's result from the files an earlier run left in run_dir (runner.run's dict), or None
    when it has no complete log (hal_stats.json is written at the HAL's end). The exit code from
    the earlier evaluate.json, else from what the supervisor printed (qm run: FAILED / DEGRADED)."""
    log, stats, stderr_file = run_dir / "run.lcmlog", run_dir / "hal_stats.json", run_dir / "supervisor.stderr.txt"
    if not (log.is_file() and stats.is_file()):
        return None
    text = stderr_file.read_text() if stderr_file.is_file() else ""
    if returncode is None:
        returncode = 1 if "qm run: FAILED" in text else 3 if "DEGRADED:" in text else 0
    return {"log": log, "returncode": returncode, "wall_s": 0.0, "stderr_tail": text,
            "hal_stats": json.loads(stats.read_text())}


def cell(m, acc, timeouts=0):
    if m is None:
        return "—"
    late = " (%d lockstep timeouts: not reproducible)" % timeouts if timeouts else ""
    if m.get("fell"):
        return "**fell**" + late
    failed = [k for k in CRITERIA if k in acc and not acc[k][0]]
    ov = m.get("overshoot_pct")
    st = m.get("settling_time_s")
    text = "%.1f mm, ov %s, exits %s, %s" % (1e3 * (m.get("peak_deviation_m") or 0.0),
                                          "%.1f %%" % ov if ov is not None else "—", m.get("band_exits", "—"),
                                          "settled %.2f s" % st if st is not None else "not settled")
    return text + (" — **fails " + ", ".join(failed) + "**" if failed else "") + late


def passed(results, cases, mode, criterion):
    """How many of `cases` the runs of `mode` pass on `criterion` ("all": every one), and of how
    many judged runs."""
    n = judged = 0
    for c in cases:
        _, acc = results.get((c["case"], mode), (None, {}))
        if not acc:
            continue
        judged += 1
        n += all(ok for ok, _, _ in acc.values()) if criterion == "all" else (criterion in acc and acc[criterion][0])
    return n, judged


def worst_cases(results, cases, mode, k):
    """The k failing runs of `mode` that failed worst, as case numbers: falls first (the earliest
    first), then by the number of criteria failed, then by overshoot and band exits."""
    def badness(c):
        m, acc = results.get((c["case"], mode), (None, {}))
        failed = sum(1 for ok, _, _ in acc.values() if not ok)
        if m is None or not failed:
            return None
        fell = m.get("fell_time_s")
        return (0 if m.get("fell") else 1, fell if fell is not None else 0.0, -failed,
                -(m.get("overshoot_pct") or 0.0), -(m.get("band_exits") or 0), c["case"])
    ranked = sorted((b, c["case"]) for c in cases if (b := badness(c)) is not None)
    return [case for _, case in ranked[:k]]


def plot_worst(cases, results, modes, out, k, scenario_of):
    """--plot-worst: a figure of each of the k worst runs of every mode, with every mode of the
    same case whose log is in `out` (plots.push_response). Returns the report's section."""
    from qmtools.experiments import metrics as metrics_mod, plots
    by_case = {c["case"]: c for c in cases}
    (out / "worst").mkdir(exist_ok=True)
    lines = ["", "The worst runs of each mode and gait (`--plot-worst %d`: falls first, then by criteria failed, "
             "overshoot and band exits):" % k, ""]
    drawn = {}
    for mode, gait in [(m, g) for m in modes for g in ("stand", "trot")]:
        group = [c for c in cases if c.get("gait", "stand") == gait]
        if not group:
            continue
        picked = worst_cases(results, group, mode, k)
        lines.append("- %s, %s: %s" % ("cI" if mode == "ci" else mode, "standing" if gait == "stand" else "trotting",
                                       ", ".join("[case %d](worst/case%02d.png)" % (n, n) for n in picked)
                                       or "none failed"))
        for n in picked:
            if n in drawn:
                continue
            series = {}
            for m in modes:
                log = out / "runs" / ("case%02d_%s" % (n, m)) / "run.lcmlog"
                if log.is_file() and results.get((n, m), (None,))[0] is not None:
                    series[m] = metrics_mod.load_series(log)
            if not series:
                continue
            path = out / "worst" / ("case%02d.png" % n)
            plots.push_response(scenario_of(by_case[n]), series, {m: results[(n, m)][0] for m in series}, path)
            drawn[n] = path
    return "\n".join(lines) + "\n", drawn


def report(cases, results, modes, seed, wall_s, lockstep_timeouts=None):
    names = ["cI" if m == "ci" else m for m in modes]
    lines = ["Randomized pushes (`./qm evaluate --cases %d --seed %d`): %d runs in %.0f s wall. The stance's "
             "friction bound for a horizontal push mu m g: %.1f N (mu %g, m %.2f kg); each case's force is at most "
             "%g x the smallest of its friction, tipping and stance bounds (and 60 N), computed on its arm pose." % (
                 len(cases), seed, len(cases) * len(modes), wall_s, *friction_bound(), STABILITY_MARGIN), "",
        "| # | body | gait | arm | force | bounds: friction / tipping / stance | azimuth / elevation | push | "
        + " | ".join(names) + " |",
        "|---|---|---|---|---|---|---|---|" + "---|" * len(modes)]
    for c in cases:
        cells = [cell(*results.get((c["case"], m), (None, {})), (lockstep_timeouts or {}).get((c["case"], m), 0))
                 for m in modes]
        lines.append("| %d | %s | %s | %s | %g N | %g / %s / %s N | %g° / %g° | %g s at %g s | %s |" % (
            c["case"], "end-effector" if c["body"] == "ee" else "trunk", c.get("gait", "stand"),
            c.get("pose", "nominal"), c["force_N"], c["friction_bound_N"],
            "%g" % c["tipping_bound_N"] if c["tipping_bound_N"] is not None else "none",
            "%g" % c["stance_bound_N"] if c.get("stance_bound_N") is not None else "none", c["azimuth_deg"],
            c["elevation_deg"], c["duration_s"], c["start_s"], " | ".join(cells)))
    lines += ["", "Passed, of %d cases:" % len(cases), "",
              "| criterion | " + " | ".join(names) + " |",
              "|---|" + "---|" * len(modes)]
    for k in CRITERIA + ("all",):
        row = [str(passed(results, cases, mode, k)[0]) for mode in modes]
        lines.append("| %s | %s |" % ("every criterion" if k == "all" else k, " | ".join(row)))
    groups = [("standing", [c for c in cases if c.get("gait", "stand") == "stand"]),
              ("trotting", [c for c in cases if c.get("gait") == "trot"])]
    groups += [("arm %s" % pose, [c for c in cases if c.get("pose", "nominal") == pose]) for pose in ARM_POSES]
    lines += ["", "Every criterion passed, per group (passed / judged runs):", "",
              "| group | cases | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(modes)]
    for name, group in groups:
        if group:
            lines.append("| %s | %d | %s |" % (name, len(group), " | ".join(
                "%d / %d" % passed(results, group, mode, "all") for mode in modes)))
    late = [key for key, n in (lockstep_timeouts or {}).items() if n]
    lines += ["", "Runs in which the HAL went on without a command (lockstep timeouts; not the reproducible "
              "experiment, rerun them on a quieter machine): %d%s" % (
                  len(late), (" (" + ", ".join("case %d %s" % k for k in sorted(late)) + ")") if late else "")]
    return "\n".join(lines) + "\n"


def write_case_scenario(args, ap):
    """--write-scenario CASE FILE [--set FIELD=VALUE ...]: one case as a scenario file."""
    try:
        k = int(args.write_scenario[0])
    except ValueError:
        ap.error("--write-scenario: CASE must be a case number, got %r" % args.write_scenario[0])
    if k < 1:
        ap.error("--write-scenario: cases are numbered from 1")
    case = dict(draw_cases(k, args.seed)[k - 1])
    for item in args.set:
        field, sep, text = item.partition("=")
        if not sep or field not in case or field in ("case", "friction_bound_N", "tipping_bound_N", "stance_bound_N"):
            ap.error("--set %s: FIELD=VALUE with FIELD one of body, gait, pose, azimuth_deg, elevation_deg, "
                     "force_N, duration_s, start_s" % item)
        if field in ("body", "gait", "pose"):
            allowed = {"body": ("ee", "trunk"), "gait": ("stand", "trot"), "pose": ARM_POSES}[field]
            if text not in allowed:
                ap.error("--set %s: %s is one of %s" % (item, field, ", ".join(allowed)))
            case[field] = text
        else:
            try:
                case[field] = float(text)
            except ValueError:
                ap.error("--set %s: %s needs a number" % (item, field))
    scn = scenario_for(case, args.trunk_force_estimate, args.sensors, args.state)
    path = toml_write.write(scn, args.write_scenario[1])
    print("[evaluate] case %d%s -> %s" % (k, " with " + ", ".join(args.set) if args.set else "", path))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(SOURCE / "build"))
    ap.add_argument("--out", default=str(SOURCE / "results" / "evaluate"))
    ap.add_argument("--cases", type=int, default=20, help="number of pushes (default 20)")
    ap.add_argument("--seed", type=int, default=2024, help="random seed of the draw (default 2024)")
    ap.add_argument("--modes", default="ours,ci")
    ap.add_argument("--port", type=int, default=7930, help="LCM UDP port (two are used)")
    ap.add_argument("--list", action="store_true", help="print the drawn cases and exit")
    ap.add_argument("--keep-logs", action="store_true")
    ap.add_argument("--from-logs", action="store_true",
                    help="judge again the logs an earlier --keep-logs run left in --out (same --cases, --seed, "
                         "--modes and options), without running anything: after a change of the metrics")
    ap.add_argument("--resume", action="store_true",
                    help="judge the runs an earlier --keep-logs run of --out completed, and run the others (the "
                         "missing and the failed ones)")
    ap.add_argument("--write-scenario", nargs=2, metavar=("CASE", "FILE"),
                    help="write case CASE of the draw as a scenario file (with --sensors, --state and "
                         "--trunk-force-estimate) to FILE and exit; run it with ./qm experiment FILE")
    ap.add_argument("--plot-worst", type=int, default=0, metavar="K",
                    help="draw the K worst failing runs of each mode and gait, every mode of the case in one figure, to "
                         "<out>/worst/caseNN.png and list them in evaluate.md (the drawn cases' logs are kept)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="with --write-scenario: change a field of the case first (e.g. force_N=0.5, pose=left)")
    ap.add_argument("--trunk-force-estimate", choices=("gravity", "gravity_and_wrist", "stance", "zero"),
                    help="override admittance.trunk_force_estimate (config/admittance.toml) in every run")
    runner.add_sensor_and_state_arguments(ap)
    args = ap.parse_args(argv)
    if args.sensors is not None:
        runner.sensor_profile_path(args.sensors)
    if args.cases < 1:
        ap.error("--cases must be at least 1")
    if args.plot_worst < 0:
        ap.error("--plot-worst must not be negative")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    for m in modes:
        if m not in ("ours", "ci"):
            ap.error("unknown mode '%s' (ours, ci)" % m)
    if args.write_scenario:
        return write_case_scenario(args, ap)
    cases = draw_cases(args.cases, args.seed)
    if args.list:
        for c in cases:
            print(json.dumps(c))
        return 0
    runner.setup_paths(args.build_dir)
    from qmtools.experiments import metrics as metrics_mod
    from qmtools.experiments.experiment import run_outcome
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    earlier = {}  # (case, mode) -> the supervisor's exit code of the run that wrote the log
    if (args.from_logs or args.resume) and (out / "evaluate.json").is_file():
        for row in json.loads((out / "evaluate.json").read_text()).get("runs", []):
            earlier[(row["case"]["case"], row["mode"])] = row.get("returncode", 0)
    results, rows, lockstep_timeouts = {}, [], {}
    total = len(cases) * len(modes)
    t_start = time.monotonic()
    k = 0
    failed_runs = 0
    for c in cases:
        scn = scenario_for(c, args.trunk_force_estimate, args.sensors, args.state)
        for mode in modes:
            k += 1
            run_dir = out / "runs" / ("case%02d_%s" % (c["case"], mode))
            kept = kept_run(run_dir, earlier.get((c["case"], mode)))
            if args.resume and kept is not None and run_outcome(kept["returncode"], kept["stderr_tail"]) == "failed":
                kept = None  # resumed: a run that failed is run again
            if args.from_logs and kept is None:
                ap.error("--from-logs: %s is missing (was %s run with --keep-logs?)" % (run_dir / "run.lcmlog", out))
            if kept is not None and (args.from_logs or args.resume):
                r = kept
            else:
                r = runner.run(scn, mode, run_dir, args.port + (k % 2))
                if run_outcome(r["returncode"], r["stderr_tail"]) == "failed":
                    # The experiment failed, not the controller (e.g. a heartbeat missed on an
                    # overloaded machine): its log is no result. Once more, then reported.
                    print("[evaluate] case %d %s: the run failed (%s); once more" % (
                        c["case"], mode, (r["stderr_tail"].strip().splitlines() or ["?"])[-1]), file=sys.stderr)
                    r = runner.run(scn, mode, run_dir, args.port + (k % 2))
            stderr = r["stderr_tail"]
            if run_outcome(r["returncode"], stderr) == "failed":
                failed_runs += 1
                results[(c["case"], mode)] = (None, {})
                lockstep_timeouts[(c["case"], mode)] = 0
                rows.append({"case": c, "mode": mode, "returncode": r["returncode"], "metrics": None,
                             "acceptance": {}, "failed": (stderr.strip().splitlines() or ["?"])[-1]})
                print("[evaluate] case %d %s: the run failed, not judged; see %s" % (c["case"], mode, run_dir),
                      file=sys.stderr)
                continue
            try:
                S = metrics_mod.load_series(r["log"])
                m = metrics_mod.compute(scn, S, mode)
                acc = metrics_mod.acceptance(scn, m)
            except Exception as e:  # noqa: BLE001 - a run without a usable log is reported, not hidden
                failed_runs += 1
                m, acc = None, {}
                print("[evaluate] case %d %s: no metrics (%s: %s); see %s" % (c["case"], mode, type(e).__name__, e,
                                                                              run_dir), file=sys.stderr)
            timeouts = int(r.get("hal_stats", {}).get("timeouts") or 0)
            results[(c["case"], mode)] = (m, acc)
            lockstep_timeouts[(c["case"], mode)] = timeouts
            rows.append({"case": c, "mode": mode, "returncode": r["returncode"], "lockstep_timeouts": timeouts,
                         "metrics": m,
                         "acceptance": {key: {"pass": bool(ok), "value": v, "bound": b}
                                        for key, (ok, v, b) in acc.items()}})
            if not (args.keep_logs or args.from_logs or args.resume or args.plot_worst) and m is not None:
                shutil.rmtree(run_dir, ignore_errors=True)
            elapsed = time.monotonic() - t_start
            print("[evaluate] %2d/%d case %2d %-5s %-5s %-7s %4.0f N az %5.1f %-4s: %s (%.0f s, ~%.0f s left)" % (
                k, total, c["case"], c["body"], c["gait"], c["pose"], c["force_N"], c["azimuth_deg"], mode, cell(m, acc, timeouts), r["wall_s"],
                elapsed / k * (total - k)), flush=True)
    md = report(cases, results, modes, args.seed, time.monotonic() - t_start, lockstep_timeouts)
    if args.plot_worst:
        section, drawn = plot_worst(cases, results, modes, out, args.plot_worst,
                                    lambda c: scenario_for(c, args.trunk_force_estimate, args.sensors, args.state))
        md += section
        if not (args.keep_logs or args.from_logs or args.resume):  # only the drawn cases' logs stay
            for c in cases:
                for mode in modes:
                    if c["case"] not in drawn:
                        shutil.rmtree(out / "runs" / ("case%02d_%s" % (c["case"], mode)), ignore_errors=True)
    if args.trunk_force_estimate:
        md = "The trunk's measured force: `%s` (`--trunk-force-estimate`).\n\n" % args.trunk_force_estimate + md
    if args.sensors or args.state:
        md = "Sensors: `%s`; state: `%s` (`--sensors`, `--state`).\n\n" % (args.sensors or "ideal",
                                                                            args.state or "the base scenarios'") + md
    (out / "evaluate.json").write_text(json.dumps({"seed": args.seed, "cases": cases, "runs": rows}, indent=1,
                                                  default=str) + "\n")
    (out / "evaluate.md").write_text(md)
    print(md)
    print("[evaluate] results in %s" % out)
    return 1 if failed_runs else 0


if __name__ == "__main__":
    sys.exit(main())
