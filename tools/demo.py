#!/usr/bin/env python3
"""./qm demo: the default experiment in simulation, its figures printed and its plots written.

Until the paper's experiments exist this is the stand demo: qm_hal (sim, lockstep) + qm_stand
under the supervisor for --seconds of simulated time; figures come from the recorded log
(SIM_TRUTH for truth).
"""

import argparse
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(SOURCE / "tools" / "log"))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(SOURCE / "build"))
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds (default 5)")
    ap.add_argument("--out", default=str(SOURCE / "results" / "demo"), help="results folder")
    ap.add_argument("--port", type=int, default=7667, help="LCM UDP port of the run")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(args.build_dir) / "python"))
    from lcmlog import Decoder, LogReader  # noqa: E402  (needs the generated package on the path)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    launch = tomllib.loads((SOURCE / "config" / "launch" / "sim_stand_lockstep.toml").read_text())
    stats_path = out / "hal_stats.json"
    lines = ["[run]"] + ["%s = %s" % (k, json.dumps(v)) for k, v in launch["run"].items()]
    for p in launch["process"]:
        if p["name"] == "hal":
            p["args"] = p["args"] + ["--duration", str(args.seconds), "--stats", str(stats_path)]
        lines += ["[[process]]"] + ["%s = %s" % (k, json.dumps(v)) for k, v in p.items()]
    launch_path = out / "launch.toml"
    launch_path.write_text("\n".join(lines) + "\n")
    log_path = out / "stand.lcmlog"
    print("[demo] running the stand demo: %.1f s simulated, lockstep" % args.seconds, flush=True)
    r = subprocess.run([str(Path(args.build_dir) / "bin" / "qm_supervisor"), str(launch_path), "--quiet",
                        "--log", str(log_path), "--lcm-url", "udpm://239.255.76.67:%d?ttl=0" % args.port])
    if r.returncode != 0:
        sys.exit("[demo] the run failed (exit %d)" % r.returncode)

    nominal = tomllib.loads((SOURCE / "config" / "robot.toml").read_text())["nominal"]
    dec = Decoder()
    t, z, arm_err = [], [], []
    states = {}
    for ev in LogReader(log_path):
        if ev.channel == "SIM_TRUTH":
            m = dec.decode(ev.data)
            t.append(m.utime * 1e-6)
            z.append(m.base_position[2])
        elif ev.channel == "ROBOT_STATE":
            m = dec.decode(ev.data)
            if m.seq not in states:
                states[m.seq] = m
                arm_err.append(max(abs(m.q[12 + i] - nominal["joint_positions"][12 + i]) for i in range(6)))
    stats = json.loads(stats_path.read_text())
    z0 = nominal["base_position"][2]
    figures = {
        "simulated_s": args.seconds,
        "ticks": stats["ticks"],
        "real_time_factor": stats["ticks"] / stats["wall_time_s"] / 1000.0,
        "lockstep_timeouts": stats["timeouts"],
        "trunk_height_nominal_m": z0,
        "trunk_height_final_m": z[-1],
        "trunk_height_max_deviation_m": max(abs(v - z0) for v in z),
        "arm_joint_max_error_final_rad": arm_err[-1],
        "clamped_ticks": stats["clamped_ticks"],
        "watchdog_tripped": stats["watchdog_tripped"],
    }
    (out / "metrics.json").write_text(json.dumps(figures, indent=2) + "\n")
    print("\n| figure | value |\n|---|---|")
    for k, v in figures.items():
        print("| %s | %s |" % (k, ("%.4g" % v) if isinstance(v, float) else v))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(t, z, label="trunk height (truth)")
    ax[0].axhline(z0, color="k", ls="--", lw=0.8, label="nominal")
    ax[0].axhspan(z0 - 0.02, z0 + 0.02, color="g", alpha=0.1, label="±2 cm")
    ax[0].set_ylabel("z [m]")
    ax[0].legend(loc="lower right")
    ax[1].plot([i * 1e-3 for i in range(len(arm_err))], arm_err)
    ax[1].set_ylabel("max arm joint error [rad]")
    ax[1].set_xlabel("simulated time [s]")
    fig.suptitle("qm stand demo: sim HAL + PD stand controller (lockstep)")
    fig.tight_layout()
    fig.savefig(out / "stand.png", dpi=110)
    print("\n[demo] metrics: %s\n[demo] plot:    %s\n[demo] log:     %s" % (out / "metrics.json", out / "stand.png", log_path))


if __name__ == "__main__":
    main()
