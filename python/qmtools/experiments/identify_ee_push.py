#!/usr/bin/env python3
"""The end-effector push with the identified friction (docs/identification.md, "Use"): ee_push
(mode ours, composed, lockstep) three times, writing results/identify_ee_push/ (or --out):

  nominal      the robot as shipped (no injected friction or gain)
  truth        config/identification/truth_sim.toml injected (friction, gain 0.9, offsets, noise)
  compensated  the same truth, the HAL compensating it with a fitted file (--params), friction at
               the measured velocity (--velocity; the WBC sends pure torques with qd_des = 0)

and prints the ee_push metrics of the three side by side.

    python -m qmtools.experiments.identify_ee_push --params results/identify_sim/params.toml
"""

import argparse
import json
import sys
import tomllib
from pathlib import Path

from qmtools.paths import SOURCE_DIR, use_build_dir

KEYS = [("peak deviation while pushed [mm]", "peak_deviation_m", 1e3),
        ("pre-push offset from target [mm]", "pre_push_offset_m", 1e3),
        ("overshoot after release [%]", "overshoot_pct", 1),
        ("2 % settling time after release [s]", "settling_time_s", 1),
        ("final error [mm]", "final_error_m", 1e3),
        ("band exits after release", "band_exits", None),
        ("fell", "fell", None)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", required=True, help="fitted file (qm fit --out)")
    ap.add_argument("--velocity", default="measured", choices=["desired", "measured"],
                    help="the velocity the HAL evaluates friction at (the WBC sends qd_des = 0)")
    ap.add_argument("--out", default=str(SOURCE_DIR / "results" / "identify_ee_push"))
    ap.add_argument("--port", type=int, default=7925)
    ap.add_argument("--build-dir")
    a = ap.parse_args(argv)
    use_build_dir(a.build_dir)
    from qmtools import toml_write
    from qmtools.experiments import metrics, runner
    from qmtools.stack import Run, write_launch
    name, scn = runner.load_scenario("ee_push")
    out = Path(a.out).resolve()
    truth = SOURCE_DIR / "config" / "identification" / "truth_sim_overlay.toml"
    results = {}
    for variant in ("nominal", "truth", "compensated"):
        run_dir = out / variant
        run_dir.mkdir(parents=True, exist_ok=True)
        launch_path = runner.derive_run_launch(scn, "ours", run_dir, layout="composed")
        launch = tomllib.loads(Path(launch_path).read_text())
        for p in launch["process"]:
            if p["name"] != "hal":
                continue
            extra = []
            if variant != "nominal":
                extra += ["--config", str(truth)]
            if variant == "compensated":
                comp = toml_write.write({"friction_compensation": {"file": str(Path(a.params).resolve()),
                                                              "velocity": a.velocity}},
                                        run_dir / "compensation_overlay.toml")
                extra += ["--config", str(comp)]
            i = len(p["args"]) - p["args"][::-1].index("--config") + 1  # after the last --config
            p["args"] = p["args"][:i] + extra + p["args"][i:]
        write_launch(launch, run_dir / "launch.toml")
        log = run_dir / "run.lcmlog"
        if log.exists():
            log.unlink()
        print("[identify_ee_push] %s ..." % variant, file=sys.stderr, flush=True)
        r = Run(run_dir / "launch.toml", log, a.port, supervisor_args=("--quiet",)).wait()
        (run_dir / "supervisor.stderr.txt").write_text(r.stderr)
        if r.returncode not in (0, 3):
            sys.exit("%s: supervisor exit %d\n%s" % (variant, r.returncode, r.stderr[-3000:]))
        results[variant] = metrics.compute(scn, metrics.load_series(log), "ours")
        results[variant]["supervisor_exit"] = r.returncode
    (out / "metrics.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    print("| ee_push, mode ours | nominal | truth injected | truth + compensation |")
    print("|---|---|---|---|")
    for label, key, scale in KEYS:
        vals = []
        for v in ("nominal", "truth", "compensated"):
            x = results[v].get(key)
            if scale is not None and isinstance(x, (int, float)) and not isinstance(x, bool):
                x = "%.4g" % (x * scale)
            vals.append(str(x))
        print("| %s | %s |" % (label, " | ".join(vals)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
