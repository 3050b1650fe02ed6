#!/usr/bin/env python3
"""./qm demo: the paper's end-effector push (config/scenarios/ee_push.toml: 50 N along x on the
end-effector for 2 s from t = 3 s) for both controller modes, ours and cI, in simulation
(lockstep); prints the metrics table and writes the plots, renders and logs to results/ee_push/.
The same as `./qm experiment ee_push`."""

import argparse
import sys
import time

from qmtools.experiments import experiment
from qmtools.paths import SOURCE_DIR as SOURCE


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(SOURCE / "build"))
    ap.add_argument("--out", default=None, help="results folder (default results/ee_push)")
    ap.add_argument("--port", type=int, default=7667, help="LCM UDP port of the first run (+1 for the second)")
    ap.add_argument("--no-render", action="store_true", help="skip the robot renders")
    args = ap.parse_args()
    t0 = time.monotonic()
    _, ok = experiment.run_experiment("ee_push", args.out, args.build_dir, args.port, render=not args.no_render)
    print("[demo] wall time %.1f s" % (time.monotonic() - t0))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
