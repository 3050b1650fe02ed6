#!/usr/bin/env python3
"""qm evaluate: the push acceptance on pushes nobody tuned for, drawn at random with a fixed seed.

Every gain and threshold of qm is set by a rule from the model (docs/algorithm.md), and the
scenarios of docs/experiments.md push along x. This draws --cases pushes, each from ee_push or
trunk_push_stance (standing, the simulator's state) with the push changed:

  body        end-effector or trunk, alternating
  direction   azimuth uniform in [0, 360) deg; on the end-effector also an elevation uniform in
              [-20, 20] deg (the trunk is pushed horizontally)
  strength    uniform in [10, F_max] N, F_max = min(60 N, 0.8 x the push's stance bound): the
              largest force of that direction and point at which the stance holds quasi-statically,
              the smaller of two (push_bounds, both printed per case):
                friction  |F_horizontal| <= mu (m g - F_z)
                tipping   the centre of pressure of weight and push stays in the support rectangle
              0.8 is the stability margin: the push's moment may use at most 80 % of what tips
              the robot (the controller needs the rest to move the trunk and arm while pushed)
  duration    uniform in [0.1, 2.0] s
  start       uniform in [2.5, 4.0] s; the run ends 5 s after the release

and runs each in every mode. The response is judged along the push's own direction, against the
scenario's [acceptance] (no fall, arm torques within limits, overshoot <= 5 %, <= 1 band exit,
settled within 3 s). The acceptance is asserted for mode ours only where the scenarios assert it;
here it is counted for both modes, and the exit code is 0 whenever every run ran.

Writes <out>/evaluate.json (cases and every metric) and <out>/evaluate.md (one row per case, the
pass counts per criterion and mode). Defaults: 20 cases, seed 2024, both modes, about 15 s of wall
time per run on a 2-core machine (10 minutes on a quiet one). Not part of ctest (tests/experiments runs a short
draw). `./qm sweep --random N --seed S` runs the same.
"""

import argparse
import json
import math
import random
import shutil
import sys
import time
from pathlib import Path

from qmtools.experiments import runner

SOURCE = runner.SOURCE
BASE_SCENARIO = {"ee": "ee_push", "trunk": "trunk_push_stance"}
TOTAL_MASS_KG = 27.37  # robots/scene.xml: trunk, legs and arm (the mass matrix's x entry, docs/algorithm.md)
GRAVITY = 9.81
FORCE_RANGE_N = (10.0, 60.0)
STABILITY_MARGIN = 0.8  # a push may use at most this fraction of its stance bound (module docstring)

# The standing robot of the base scenarios before the push (SIM_TRUTH of ee_push at 2.9 s, the
# nominal pose: ctest experiments_evaluate checks these against the log of its own run):
STANCE = {
    "support_x": (-0.2405, 0.2410),  # foot centres, the support rectangle's edges [m]
    "support_y": (-0.1378, 0.1378),
    "com_xy": (0.0097, -0.0010),  # centre of pressure of the standing robot = its CoM's projection [m]
    "point": {"ee": (0.333, 0.0, 0.893),  # where the push acts: the end-effector site
              "trunk": (0.0, 0.0, 0.375)},  # the trunk's origin (body 'base')
}
CRITERIA = ("no_fall", "arm_torques_within_limits", "overshoot_pct", "band_exits", "settling_time_s")


def centre_of_pressure(force, point, stance=STANCE, mass=TOTAL_MASS_KG):
    """Where the ground's resultant acts when the robot stands still under its weight and `force`
    at `point` (moments about the ground's origin; None once the push lifts the robot off)."""
    fx, fy, fz = force
    px, py, pz = point
    w = mass * GRAVITY
    normal = w - fz
    if normal <= 0:
        return None
    cx, cy = stance["com_xy"]
    return ((w * cx + pz * fx - px * fz) / normal, (w * cy + pz * fy - py * fz) / normal)


def push_bounds(direction, body, mu, stance=STANCE, mass=TOTAL_MASS_KG):
    """(friction, tipping): the largest force along the unit vector `direction` on `body` at which
    the standing robot neither slides (|F_horizontal| <= mu (m g - F_z)) nor tips (the centre of
    pressure inside the support rectangle), quasi-statically. The centre of pressure moves along a
    straight line as the force grows, so the tipping bound is the one crossing, found by bisection."""
    w = mass * GRAVITY
    horizontal = math.hypot(direction[0], direction[1])
    denominator = horizontal + mu * direction[2]
    friction = mu * w / denominator if denominator > 0 else math.inf
    (x0, x1), (y0, y1) = stance["support_x"], stance["support_y"]

    def holds(s):
        cop = centre_of_pressure([s * d for d in direction], stance["point"][body], stance, mass)
        return cop is not None and x0 <= cop[0] <= x1 and y0 <= cop[1] <= y1

    lo, hi = 0.0, 10.0 * w
    if holds(hi):
        return friction, math.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return friction, lo


def draw_cases(n, seed, mu=None):
    """The pushes: a list of dicts, the same for the same (n, seed). The force is drawn in
    [10, F_max] (module docstring) with the same random number as an unbounded draw in [10, 60]."""
    if mu is None:
        mu = friction_bound()[1]
    rng = random.Random(seed)
    cases = []
    for i in range(n):
        body = "ee" if i % 2 == 0 else "trunk"
        azimuth = rng.uniform(0.0, 360.0)
        elevation = rng.uniform(-20.0, 20.0) if body == "ee" else 0.0
        u = rng.random()
        friction, tipping = push_bounds(direction_of({"azimuth_deg": azimuth, "elevation_deg": elevation}), body, mu)
        upper = min(FORCE_RANGE_N[1], STABILITY_MARGIN * min(friction, tipping))
        cases.append({
            "case": i + 1,
            "body": body,
            "azimuth_deg": round(azimuth, 1),
            "elevation_deg": round(elevation, 1),
            "force_N": round(FORCE_RANGE_N[0] + u * (upper - FORCE_RANGE_N[0]), 1),
            "duration_s": round(rng.uniform(0.1, 2.0), 2),
            "start_s": round(rng.uniform(2.5, 4.0), 2),
            "friction_bound_N": round(friction, 1),
            "tipping_bound_N": round(tipping, 1) if math.isfinite(tipping) else None,
        })
    return cases


def friction_bound():
    """(mu m g, mu, m): the most horizontal force the stance can oppose in the base scenarios."""
    _, scn = runner.load_scenario(BASE_SCENARIO["ee"])
    mu = float(scn["scenario"]["controller_mu"])
    return mu * TOTAL_MASS_KG * GRAVITY, mu, TOTAL_MASS_KG


def direction_of(case):
    az, el = math.radians(case["azimuth_deg"]), math.radians(case["elevation_deg"])
    return [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]


def scenario_for(case, trunk_force_estimate=None, sensors=None, state=None):
    """The base scenario with this case's push, judged along the push (and, if given, another
    admittance.trunk_force_estimate than the shipped one, a sensor profile of config/sensors/,
    another state than the base scenario's: "truth" or "estimator")."""
    _, scn = runner.load_scenario(BASE_SCENARIO[case["body"]])
    if trunk_force_estimate is not None:
        scn["scenario"]["trunk_force_estimate"] = trunk_force_estimate
    if sensors is not None:
        scn["scenario"]["sensors"] = sensors
    if state is not None:
        scn["scenario"]["state"] = state
    d = direction_of(case)
    scn["scenario"]["direction"] = d
    scn["scenario"]["duration"] = round(case["start_s"] + case["duration_s"] + 5.0, 3)
    scn["scenario"]["description"] = "case %d: %g N on the %s, azimuth %g deg, elevation %g deg, %g s from t = %g s" % (
        case["case"], case["force_N"], "end-effector" if case["body"] == "ee" else "trunk", case["azimuth_deg"],
        case["elevation_deg"], case["duration_s"], case["start_s"])
    push = scn["disturbance"][0]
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


def report(cases, results, modes, seed, wall_s, lockstep_timeouts=None):
    lines = ["Randomized pushes (`./qm evaluate --cases %d --seed %d`): %d runs in %.0f s wall. The stance's "
             "friction bound for a horizontal push mu m g: %.1f N (mu %g, m %.2f kg); each case's force is at most "
             "%g x the smaller of its friction and tipping bounds (and 60 N)." % (
                 len(cases), seed, len(cases) * len(modes), wall_s, *friction_bound(), STABILITY_MARGIN), "",
        "| # | body | force | bounds: friction / tipping | azimuth / elevation | push | "
        + " | ".join("cI" if m == "ci" else m for m in modes) + " |",
        "|---|---|---|---|---|---|" + "---|" * len(modes)]
    for c in cases:
        cells = [cell(*results.get((c["case"], m), (None, {})), (lockstep_timeouts or {}).get((c["case"], m), 0))
                 for m in modes]
        lines.append("| %d | %s | %g N | %g / %s N | %g° / %g° | %g s at %g s | %s |" % (
            c["case"], "end-effector" if c["body"] == "ee" else "trunk", c["force_N"], c["friction_bound_N"],
            "%g" % c["tipping_bound_N"] if c["tipping_bound_N"] is not None else "none", c["azimuth_deg"],
            c["elevation_deg"], c["duration_s"], c["start_s"], " | ".join(cells)))
    lines += ["", "Passed, of %d cases:" % len(cases), "",
              "| criterion | " + " | ".join("cI" if m == "ci" else m for m in modes) + " |",
              "|---|" + "---|" * len(modes)]
    for k in CRITERIA + ("all",):
        row = []
        for mode in modes:
            n = 0
            for c in cases:
                _, acc = results.get((c["case"], mode), (None, {}))
                if not acc:
                    continue
                n += all(ok for ok, _, _ in acc.values()) if k == "all" else (k in acc and acc[k][0])
            row.append(str(n))
        lines.append("| %s | %s |" % ("every criterion" if k == "all" else k, " | ".join(row)))
    late = [key for key, n in (lockstep_timeouts or {}).items() if n]
    lines += ["", "Runs in which the HAL went on without a command (lockstep timeouts; not the reproducible "
              "experiment, rerun them on a quieter machine): %d%s" % (
                  len(late), (" (" + ", ".join("case %d %s" % k for k in sorted(late)) + ")") if late else "")]
    return "\n".join(lines) + "\n"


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
    ap.add_argument("--trunk-force-estimate", choices=("gravity", "gravity_and_wrist", "stance", "zero"),
                    help="override admittance.trunk_force_estimate (config/admittance.toml) in every run")
    runner.add_sensor_and_state_arguments(ap)
    args = ap.parse_args(argv)
    if args.sensors is not None:
        runner.sensor_profile_path(args.sensors)
    if args.cases < 1:
        ap.error("--cases must be at least 1")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    for m in modes:
        if m not in ("ours", "ci"):
            ap.error("unknown mode '%s' (ours, ci)" % m)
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
            if not (args.keep_logs or args.from_logs or args.resume) and m is not None:
                shutil.rmtree(run_dir, ignore_errors=True)
            elapsed = time.monotonic() - t_start
            print("[evaluate] %2d/%d case %2d %-5s %4.0f N az %5.1f %-4s: %s (%.0f s, ~%.0f s left)" % (
                k, total, c["case"], c["body"], c["force_N"], c["azimuth_deg"], mode, cell(m, acc, timeouts), r["wall_s"],
                elapsed / k * (total - k)), flush=True)
    md = report(cases, results, modes, args.seed, time.monotonic() - t_start, lockstep_timeouts)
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
