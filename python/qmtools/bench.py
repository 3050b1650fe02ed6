#!/usr/bin/env python3
"""Loop benchmarks of the running stack (HAL + stand controller over LCM, under the supervisor):

  lockstep  throughput in ticks per second over --lockstep-seconds of simulated time, i.e. the
            real-time factor of lockstep runs (1000 ticks/s = real time)
  realtime  over --realtime-seconds: overrun count and the state-to-command latency
            distribution (median, p99, max) measured by the HAL
  stack     the full stack (estimator, admittance, WBC mode ours) in realtime mode for
            --stack-seconds: overruns and state-to-command latency (skip with --stack-seconds 0)
  wbc       the WBC alone on the states of a recorded lockstep run, both modes (qm_bench_wbc)

Usage: ./qm bench [--lockstep-seconds 20] [--realtime-seconds 10] [--stack-seconds 60] [--repeat 3] [--json FILE]
Figures are medians over the repeats; the machine is shared, so read them as such.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from qmtools.paths import SOURCE_DIR as SOURCE
from qmtools.stack import lcm_url, write_launch


def run(build, launch_name, hal_args, port, tmp):
    launch = tomllib.loads((SOURCE / "config" / "launch" / (launch_name + ".toml")).read_text())
    for p in launch["process"]:
        if p["name"] == "hal":
            p["args"] = list(p["args"]) + hal_args
    path = write_launch(launch, Path(tmp) / (launch_name + ".toml"))
    cmd = [str(Path(build) / "bin" / "qm_supervisor"), str(path), "--quiet",
           "--log", str(Path(tmp) / "bench.lcmlog"),
           "--lcm-url", lcm_url(port)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        sys.exit("benchmark run failed (%d):\n%s" % (r.returncode, r.stderr[-3000:]))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(SOURCE / "build"))
    ap.add_argument("--lockstep-seconds", type=float, default=20.0)
    ap.add_argument("--realtime-seconds", type=float, default=10.0)
    ap.add_argument("--stack-seconds", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()

    lock, rt = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            stats = Path(tmp) / "lock.json"
            run(args.build_dir, "sim_stand_lockstep",
                ["--duration", str(args.lockstep_seconds), "--stats", str(stats)], 7901, tmp)
            lock.append(json.loads(stats.read_text()))
            stats = Path(tmp) / "rt.json"
            run(args.build_dir, "sim_stand_realtime",
                ["--duration", str(args.realtime_seconds), "--stats", str(stats)], 7902, tmp)
            rt.append(json.loads(stats.read_text()))

        stack = None
        wbc_lines = []
        if args.stack_seconds > 0:
            stats = Path(tmp) / "stack.json"
            run(args.build_dir, "sim_wbc_ours_realtime",
                ["--duration", str(args.stack_seconds), "--stats", str(stats)], 7903, tmp)
            stack = json.loads(stats.read_text())
            # The WBC alone, both modes, on the states of a recorded lockstep run.
            run(args.build_dir, "sim_wbc_ours_lockstep", ["--duration", "10"], 7904, tmp)
            r = subprocess.run([str(Path(args.build_dir) / "bin" / "qm_bench_wbc"), "--log", str(Path(tmp) / "bench.lcmlog"),
                                "--config", str(SOURCE / "config" / "wbc.toml"),
                                "--admittance", str(SOURCE / "config" / "admittance.toml"),
                                "--model", str(SOURCE / "robots" / "scene.xml")], capture_output=True, text=True, timeout=600)
            if r.returncode != 0:
                sys.exit("qm_bench_wbc failed:\n" + r.stderr)
            wbc_lines = r.stdout.strip().splitlines()

    rates = [s["ticks"] / s["wall_time_s"] for s in lock]
    med = statistics.median
    out = {
        "lockstep": {"sim_seconds": args.lockstep_seconds, "repeats": args.repeat,
                     "ticks_per_s_median": med(rates), "ticks_per_s_min": min(rates),
                     "ticks_per_s_max": max(rates), "real_time_factor_median": med(rates) / 1000.0,
                     "timeouts": [s["timeouts"] for s in lock]},
        "realtime": {"seconds": args.realtime_seconds, "repeats": args.repeat,
                     "overruns": [s["overruns"] for s in rt],
                     "latency_us_p50_median": med(s["latency_us"]["p50"] for s in rt),
                     "latency_us_p99_median": med(s["latency_us"]["p99"] for s in rt),
                     "latency_us_max_max": max(s["latency_us"]["max"] for s in rt),
                     "watchdog_tripped": [s["watchdog_tripped"] for s in rt]},
    }
    L, R = out["lockstep"], out["realtime"]
    print("HAL (sim) + stand controller over LCM, %d repeats" % args.repeat)
    print("  lockstep, %.0f s simulated: %.0f ticks/s median (min %.0f, max %.0f) -> real-time factor %.2f; timeouts %s"
          % (args.lockstep_seconds, L["ticks_per_s_median"], L["ticks_per_s_min"], L["ticks_per_s_max"],
             L["real_time_factor_median"], L["timeouts"]))
    print("  realtime, %.0f s at 1 kHz: overruns %s; state-to-command latency p50 %.1f us, p99 %.1f us (medians), max %.1f us"
          % (args.realtime_seconds, R["overruns"], R["latency_us_p50_median"], R["latency_us_p99_median"],
             R["latency_us_max_max"]))
    if stack:
        out["stack"] = {"seconds": args.stack_seconds, "overruns": stack["overruns"], "ticks": stack["ticks"],
                        "latency_us": stack["latency_us"], "watchdog_tripped": stack["watchdog_tripped"]}
        print("full stack (estimator, admittance, WBC ours), realtime %.0f s: %d ticks, overruns %d; "
              "state-to-command latency p50 %.1f us, p99 %.1f us, max %.1f us; watchdog %s"
              % (args.stack_seconds, stack["ticks"], stack["overruns"], stack["latency_us"]["p50"],
                 stack["latency_us"]["p99"], stack["latency_us"]["max"],
                 "TRIPPED" if stack["watchdog_tripped"] else "ok"))
        out["wbc"] = wbc_lines
        for line in wbc_lines:
            print("  " + line)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
