#!/usr/bin/env python3
"""qm sweep: outcomes of the push experiments over force x friction x body x mode.

Each point is one scenario run (ee_push for the end-effector, trunk_push_stance for the trunk)
with the force magnitude replaced and the friction set both in the simulator (the floor) and in
the controllers (mu of the friction pyramids and of the trunk's admittance bounds): the
controllers know the floor they stand on. The push is always 2 s from t = 3 s; 10 s simulated.

Writes results/sweep/: sweep.json (every metric of every run), sweep.md (the outcome table:
fell, slipped, overshoot, band exits, settling) and runs/<point>/ (logs; --keep-logs to keep
them, otherwise only their metrics). Defaults: forces 25 50 100 150 N, frictions 0.1 0.3 0.6,
both bodies, both modes: 48 runs, about 12 to 15 s each. Not part of ctest.
"""

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from qmtools.experiments import runner

SOURCE = runner.SOURCE
BODIES = {"ee": "ee_push", "trunk": "trunk_push_stance"}


def outcome_cell(m):
    if m is None:
        return "—"
    if m.get("fell"):
        return "**fell**" + (" (diverged)" if m.get("diverged") else "")
    parts = []
    if m.get("slipped"):
        parts.append("slip %.0f mm" % (1e3 * m["max_foot_slip_m"]))
    ov = m.get("overshoot_pct")
    parts.append("ov %.0f %%" % ov if ov is not None else "ov —")
    parts.append("exits %s" % m.get("band_exits", "—"))
    st = m.get("settling_time_s")
    parts.append("settled %.1f s" % st if st is not None else "not settled")
    return ", ".join(parts)


def table(points, forces, frictions, modes):
    out = []
    for body in BODIES:
        out += ["", "#### push on the %s (peak deviation, outcome)" % ("end-effector" if body == "ee" else "trunk"), "",
                "| force | friction | " + " | ".join("cI" if m == "ci" else m for m in modes) + " |",
                "|---|---|" + "---|" * len(modes)]
        for f in forces:
            for mu in frictions:
                cells = []
                for mode in modes:
                    m = points.get((body, f, mu, mode))
                    if m is None:
                        cells.append("—")
                        continue
                    pk = m.get("peak_deviation_m")
                    cells.append(("%.0f mm: " % (1e3 * pk) if pk is not None else "") + outcome_cell(m))
                out.append("| %g N | %g | %s |" % (f, mu, " | ".join(cells)))
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(SOURCE / "build"))
    ap.add_argument("--out", default=str(SOURCE / "results" / "sweep"))
    ap.add_argument("--forces", default="25,50,100,150", help="comma-separated [N]")
    ap.add_argument("--frictions", default="0.1,0.3,0.6", help="comma-separated floor = controller friction")
    ap.add_argument("--bodies", default="ee,trunk")
    ap.add_argument("--modes", default="ours,ci")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds per run (default: the scenario's)")
    ap.add_argument("--port", type=int, default=7890)
    ap.add_argument("--keep-logs", action="store_true")
    ap.add_argument("--random", type=int, metavar="N", help="instead of the grid: N pushes drawn at random "
                    "(qmtools.experiments.evaluate, `./qm evaluate`), with --seed")
    ap.add_argument("--seed", type=int, default=2024, help="with --random: the draw's seed (default 2024)")
    args = ap.parse_args(argv)
    if args.random is not None:
        from qmtools.experiments import evaluate
        return evaluate.main(["--cases", str(args.random), "--seed", str(args.seed), "--modes", args.modes,
                              "--build-dir", args.build_dir, "--port", str(args.port)] +
                             (["--keep-logs"] if args.keep_logs else []))
    runner.setup_paths(args.build_dir)
    from qmtools.experiments import metrics as metrics_mod
    forces = [float(x) for x in args.forces.split(",")]
    frictions = [float(x) for x in args.frictions.split(",")]
    bodies = args.bodies.split(",")
    modes = args.modes.split(",")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    points, rows = {}, []
    total = len(forces) * len(frictions) * len(bodies) * len(modes)
    t_start = time.monotonic()
    k = 0
    for body in bodies:
        for f in forces:
            for mu in frictions:
                for mode in modes:
                    k += 1
                    _, scn = runner.load_scenario(BODIES[body])
                    scn["scenario"]["floor_friction"] = mu
                    scn["scenario"]["controller_mu"] = mu
                    if args.duration:
                        scn["scenario"]["duration"] = args.duration
                    for d in scn["disturbance"]:
                        n = sum(v * v for v in d["force"]) ** 0.5
                        d["force"] = [f * v / n for v in d["force"]]
                    run_dir = out / "runs" / ("%s_%gN_mu%g_%s" % (body, f, mu, mode))
                    r = runner.run(scn, mode, run_dir, args.port + (k % 2))
                    S = metrics_mod.load_series(r["log"])
                    m = metrics_mod.compute(scn, S, mode)
                    st = r["hal_stats"]
                    m["timing"] = {"wall_s": round(r["wall_s"], 2), "returncode": r["returncode"],
                                   "real_time_factor": (st["ticks"] / st["wall_time_s"] / 1000.0) if st.get("wall_time_s") else None}
                    points[(body, f, mu, mode)] = m
                    rows.append({"body": body, "force_N": f, "friction": mu, "mode": mode, "metrics": m})
                    if not args.keep_logs:
                        shutil.rmtree(run_dir, ignore_errors=True)
                    print("[sweep] %2d/%d %-5s %5.0f N mu %.1f %-4s: %s (%.1f s wall)" % (
                        k, total, body, f, mu, mode, outcome_cell(m), r["wall_s"]), flush=True)
    (out / "sweep.json").write_text(json.dumps(rows, indent=1, default=str) + "\n")
    md = ("Sweep: push along x for 2 s from t = 3 s; friction = floor = controllers' mu. Cells: peak deviation "
          "while pushed; fell / foot slip / overshoot after release (% of peak) / exits from the ±2 % band / "
          "2 % settling time after release.\n" + table(points, forces, frictions, modes))
    md += "\n%d runs in %.0f s wall.\n" % (total, time.monotonic() - t_start)
    (out / "sweep.md").write_text(md)
    print(md)
    print("[sweep] results in %s" % out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
