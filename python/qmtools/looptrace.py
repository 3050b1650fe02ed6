#!/usr/bin/env python3
"""Where a tick's time goes: reads the per-process trace files a run wrote (QM_TRACE_DIR, see
common/include/qm/common/loop_trace.hpp), lines the events up by seq, and prints every stage and
hop of the 1 kHz loop as percentiles.

  python -m qmtools.looptrace DIR [--skip-seconds 1] [--json FILE]

A tick k, as the HAL sees it: it publishes ROBOT_STATE k after the physics step; the
controllers compute and hand on; the HAL accepts the JOINT_CMD answering k; at the next tick
start (realtime: the next deadline; lockstep: at once) it applies it and steps the physics.
Stages the run did not have (no estimator in the stand loop, say) are left out.
"""

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

# (label, from event, to event, seq offset of the "to" event): a stage of tick k runs from the
# "from" event of seq k to the "to" event of seq k + offset.
STAGES = [
    ("physics step (HAL)", "hal_tick_start", "hal_physics_done", 0),
    ("hop HAL -> estimator", "hal_state_published", "estimator_in", 0),
    ("estimator compute", "estimator_in", "estimator_out", 0),
    ("hop estimator -> admittance", "estimator_out", "admittance_in", 0),
    ("admittance compute", "admittance_in", "admittance_out", 0),
    ("hop admittance -> WBC", "admittance_out", "wbc_in", 0),
    ("wait HAL -> WBC (all inputs)", "hal_state_published", "wbc_in", 0),
    ("WBC compute", "wbc_in", "wbc_out", 0),
    ("hop WBC -> HAL", "wbc_out", "hal_command_in", 0),
    ("hop HAL -> stand", "hal_state_published", "stand_in", 0),
    ("stand compute", "stand_in", "stand_out", 0),
    ("hop stand -> HAL", "stand_out", "hal_command_in", 0),
    ("state -> command (HAL)", "hal_state_published", "hal_command_in", 0),
    ("command -> next tick start (idle)", "hal_command_in", "hal_tick_start", 0),
    ("tick start interval", "hal_tick_start", "hal_tick_start", 1),
]


def read_traces(directory):
    """{event: {seq: t_ns}} over every *.trace.csv in directory (first record of a seq wins)."""
    files = sorted(Path(directory).glob("*.trace.csv"))
    if not files:
        raise SystemExit("looptrace: no *.trace.csv files in %s (run with QM_TRACE_DIR=%s)" % (directory, directory))
    events = {}
    for f in files:
        with open(f, newline="") as fh:
            rows = csv.reader(fh)
            header = next(rows, None)
            if header != ["event", "seq", "t_ns"]:
                raise SystemExit("looptrace: %s is not a trace file (header %r)" % (f, header))
            for n, row in enumerate(rows, start=2):
                if len(row) != 3:
                    raise SystemExit("looptrace: %s line %d: expected 3 fields, got %d" % (f, n, len(row)))
                per = events.setdefault(row[0], {})
                per.setdefault(int(row[1]), int(row[2]))
    return events


def stage_durations(events, frm, to, offset, first_seq):
    a, b = events.get(frm), events.get(to)
    if not a or not b:
        return None
    d = [(b[k + offset] - t) * 1e-3 for k, t in a.items() if k >= first_seq and (k + offset) in b]
    return np.array(d) if d else None


def summarize(events, skip_seconds=1.0, period_s=0.001):
    first_seq = int(round(skip_seconds / period_s))
    rows = []
    for label, frm, to, offset in STAGES:
        d = stage_durations(events, frm, to, offset, first_seq)
        if d is None:
            continue
        rows.append({"stage": label, "n": int(d.size), "p50_us": float(np.percentile(d, 50)),
                     "p90_us": float(np.percentile(d, 90)), "p99_us": float(np.percentile(d, 99)),
                     "max_us": float(d.max()), "mean_us": float(d.mean())})
    out = {"stages": rows}
    # Answered within its own tick: the JOINT_CMD of k accepted before the tick that applies it.
    pub, cmd, start = events.get("hal_state_published"), events.get("hal_command_in"), events.get("hal_tick_start")
    if pub and start:
        ks = [k for k in pub if k >= first_seq and k in start]
        on_time = sum(1 for k in ks if cmd and k in cmd and cmd[k] <= start[k])
        out["ticks"] = len(ks)
        out["answered_in_own_tick"] = on_time
        out["answered_in_own_tick_fraction"] = on_time / len(ks) if ks else float("nan")
    return out


def print_table(summary, out=sys.stdout):
    print("%-36s %8s %9s %9s %9s %9s" % ("stage", "n", "p50 us", "p90 us", "p99 us", "max us"), file=out)
    for r in summary["stages"]:
        print("%-36s %8d %9.1f %9.1f %9.1f %9.1f" % (r["stage"], r["n"], r["p50_us"], r["p90_us"], r["p99_us"],
                                                    r["max_us"]), file=out)
    if "ticks" in summary:
        print("answered within their own tick: %d of %d (%.3f %%)"
              % (summary["answered_in_own_tick"], summary["ticks"], 100 * summary["answered_in_own_tick_fraction"]),
              file=out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory", help="the QM_TRACE_DIR of a run")
    ap.add_argument("--skip-seconds", type=float, default=1.0, help="leave out the start-up [s] (default 1)")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args(argv)
    if not Path(args.directory).is_dir():
        raise SystemExit("looptrace: %s is not a directory" % args.directory)
    summary = summarize(read_traces(args.directory), args.skip_seconds)
    print_table(summary)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
