#!/usr/bin/env python3
"""qm excite / qm fit: identification runs and their fit (docs/identification.md).

  qm excite [<scenario>] [--out DIR] [--no-truth] [--compensate PARAMS]
      records an identification run of config/scenarios/<scenario>.toml (default identify_sim):
      the sim HAL with the robot hung up (robots/scene_identify.xml) and, unless --no-truth, the
      scenario's known friction and actuator values injected; qm_excite drives every joint
      through the excitation. Writes DIR (default results/<scenario>/): run.lcmlog, launch.toml,
      scenario files, supervisor.stderr.txt, run.json. --compensate: the HAL applies the friction
      compensation and gain correction of a fitted file (the before/after experiment).
  qm fit <log> [qm_fit options] [--report DIR]
      runs the C++ Ceres program qm_fit (build/bin/qm_fit --help) and, with --report, draws the
      report's plots (qmtools.experiments.identify_report).

Exit code: qm_fit's, or the supervisor's for excite (0: the run reached its end).
"""

import argparse
import json
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from qmtools.paths import SOURCE_DIR, use_build_dir

SCENARIO_DIR = SOURCE_DIR / "config" / "scenarios"
IDENT_DIR = SOURCE_DIR / "config" / "identification"
DEFAULT_PORT = 7920  # 7920-7929: identification runs and tests/identification


def scenario_layers(name_or_path):
    """The scenario files of a run, base first ([scenario] base = "<file>" layers one over
    another); returns (name, [paths], merged [scenario] table)."""
    p = Path(name_or_path)
    if not p.suffix:
        p = SCENARIO_DIR / (str(name_or_path) + ".toml")
    if not p.exists():
        known = ", ".join(sorted(x.stem for x in SCENARIO_DIR.glob("identify_*.toml")))
        raise SystemExit("no identification scenario '%s' (known: %s)" % (name_or_path, known))
    layers, seen = [], set()
    cur = p.resolve()
    while True:
        if cur in seen:
            raise SystemExit("%s: [scenario] base loops" % cur)
        seen.add(cur)
        layers.insert(0, cur)
        base = tomllib.loads(cur.read_text()).get("scenario", {}).get("base")
        if not base:
            break
        cur = (cur.parent / base).resolve()
    merged = {}
    for layer in layers:
        merged.update(tomllib.loads(layer.read_text()).get("scenario", {}))
    return p.stem, layers, merged


def truth_file(layers, merged):
    """The scenario's truth file (resolved against the file that names it), or None."""
    for layer in reversed(layers):
        t = tomllib.loads(layer.read_text()).get("scenario", {}).get("truth")
        if t is not None:
            return (layer.parent / t).resolve() if t else None
    return None


def excite(args):
    build = use_build_dir(args.build_dir)
    from qmtools import toml_write
    from qmtools.stack import Run

    name, layers, merged = scenario_layers(args.scenario)
    out = Path(args.out or SOURCE_DIR / "results" / name)
    out.mkdir(parents=True, exist_ok=True)
    model = SOURCE_DIR / "robots" / "scene.xml"
    scen_args = []
    for layer in layers:
        scen_args += ["--scenario", str(layer)]
    dur = subprocess.run([str(build / "bin" / "qm_excite"), "--model", str(model), *scen_args, "--print-duration"],
                         capture_output=True, text=True)
    if dur.returncode != 0:
        raise SystemExit(dur.stderr.strip() or "qm_excite --print-duration failed")
    duration = float(dur.stdout.strip())
    truth = None if args.no_truth else truth_file(layers, merged)
    launch = tomllib.loads((IDENT_DIR / "sim_identify_lockstep.toml").read_text())
    for p in launch["process"]:
        if p["name"] == "hal":
            p["args"] = list(p["args"])
            if truth is not None:
                overlay = out / "truth_overlay.toml"
                toml_write.write({"sim": {"actuator_truth": str(truth)}}, overlay)
                p["args"] += ["--config", str(overlay)]
            if args.compensate:
                # The HAL's friction compensation from a fitted file (docs/identification.md, "Use").
                comp = out / "compensation_overlay.toml"
                toml_write.write({"friction_compensation": {"file": str(Path(args.compensate).resolve())}}, comp)
                p["args"] += ["--config", str(comp)]
            p["args"] += ["--duration", repr(duration), "--stats", str(out / "hal_stats.json")]
        if p["name"] == "excite":
            p["args"] = list(p["args"]) + scen_args
    launch_path = toml_write.write({"run": launch["run"], "process": launch["process"]}, out / "launch.toml")
    log_path = out / "run.lcmlog"
    if log_path.exists():
        log_path.unlink()
    print("qm excite: %s, %.1f s of robot time, truth %s -> %s" % (name, duration, truth or "none", log_path),
          file=sys.stderr)
    t0 = time.monotonic()
    r = Run(launch_path, log_path, args.port, supervisor_args=("--quiet",)).wait(timeout=args.timeout)
    wall = time.monotonic() - t0
    (out / "supervisor.stderr.txt").write_text(r.stderr)
    info = {"compensation": args.compensate, "scenario": name, "layers": [str(x) for x in layers], "truth": str(truth) if truth else None,
            "duration_s": duration, "wall_s": wall, "returncode": r.returncode, "log": str(log_path)}
    (out / "run.json").write_text(json.dumps(info, indent=2) + "\n")
    print("qm excite: supervisor exit %d after %.1f s wall; log %s" % (r.returncode, wall, log_path), file=sys.stderr)
    if r.returncode != 0:
        print(r.stderr[-3000:], file=sys.stderr)
    return r.returncode


def fit(argv, build_dir):
    build = use_build_dir(build_dir)
    r = subprocess.run([str(build / "bin" / "qm_fit"), *argv])
    if "--report" in argv and r.returncode in (0, 3):
        report = argv[argv.index("--report") + 1]
        from qmtools.experiments import identify_report
        identify_report.plot(report)
    return r.returncode


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "fit":
        ap = argparse.ArgumentParser(prog="qm fit", add_help=False)
        ap.add_argument("--build-dir")
        known, rest = ap.parse_known_args(argv[1:])
        return fit(rest, known.build_dir)
    if argv and argv[0] == "excite":
        argv = argv[1:]
    ap = argparse.ArgumentParser(prog="qm excite", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("scenario", nargs="?", default="identify_sim", help="config/scenarios/<name>.toml or a path")
    ap.add_argument("--out", help="run folder (default results/<scenario>/)")
    ap.add_argument("--no-truth", action="store_true", help="no injected friction / actuator values")
    ap.add_argument("--compensate", help="a fitted file (qm fit --out): the HAL compensates friction and gains with it")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT, help="LCM port of the run")
    ap.add_argument("--timeout", type=float, default=900, help="bound on the run's wall time [s]")
    ap.add_argument("--build-dir")
    return excite(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
