"""The identification benchmark (`./qm bench --identification`; docs/identification.md, "Fit
time"): records the identify_sim run (or takes --log), then times qm_fit on it `repeat` times:
per joint (the two Ceres solves, the condition number and the covariance) and for the whole
robot (reading the log, filtering, robot_model's M and n at every sample, all joints), with
the sample counts. Medians over the repeats."""

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from qmtools.paths import SOURCE_DIR


def run(build_dir, log=None, repeat=3, port=7929):
    from qmtools.experiments import identify
    build = Path(build_dir)
    with tempfile.TemporaryDirectory() as tmp:
        if log is None:
            out = Path(tmp) / "run"
            print("[bench] recording identify_sim (48.8 s of robot time) ...", file=sys.stderr, flush=True)
            rc = identify.main(["excite", "identify_sim", "--out", str(out), "--port", str(port),
                                "--build-dir", str(build)])
            if rc != 0:
                sys.exit("identification run failed (supervisor exit %d)" % rc)
            log = out / "run.lcmlog"
        runs = []
        for i in range(repeat):
            print("[bench] qm_fit, run %d of %d ..." % (i + 1, repeat), file=sys.stderr, flush=True)
            js = Path(tmp) / ("fit%d.json" % i)
            r = subprocess.run([str(build / "bin" / "qm_fit"), str(log), "--out", str(Path(tmp) / "p.toml"),
                                "--json", str(js)], capture_output=True, text=True, timeout=900)
            if r.returncode not in (0, 3):
                sys.exit("qm_fit failed:\n" + r.stderr)
            runs.append(json.loads(js.read_text()))
    med = statistics.median
    joints = list(runs[0]["joints"])
    res = {"samples": runs[0]["samples"], "repeat": repeat,
           "whole_robot_s": med(r["fit_time_s"] for r in runs),
           "model_s": med(r["model_time_s"] for r in runs),
           "joints": {j: {"samples": runs[0]["joints"][j]["samples"],
                          "excited": runs[0]["joints"][j]["excited"],
                          "fit_s": med(r["joints"][j]["fit_time_s"] for r in runs)} for j in joints}}
    return res


def print_table(res):
    print("identification fit (qm_fit on identify_sim, %d samples in the window, median of %d)" % (
        res["samples"], res["repeat"]))
    print("%-18s %9s %10s" % ("joint", "samples", "fit [ms]"))
    for j, v in res["joints"].items():
        print("%-18s %9d %10.1f%s" % (j, v["samples"], 1e3 * v["fit_s"], "" if v["excited"] else "  (not identified)"))
    per = [v["fit_s"] for v in res["joints"].values()]
    print("per joint: median %.0f ms, max %.0f ms" % (1e3 * statistics.median(per), 1e3 * max(per)))
    print("whole robot (read log, filter, M and n at every sample, 18 joints): %.2f s, of which M and n %.2f s" % (
        res["whole_robot_s"], res["model_s"]))


if __name__ == "__main__":
    import argparse
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--build-dir", default=str(SOURCE_DIR / "build"))
    ap.add_argument("--log")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    from qmtools.paths import use_build_dir
    use_build_dir(a.build_dir)
    print_table(run(a.build_dir, a.log, a.repeat))
