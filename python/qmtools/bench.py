#!/usr/bin/env python3
"""Loop benchmarks of the running stack (real processes under the supervisor, real LCM), printed
as one table with the targets of docs/performance.md:

  stand      HAL + stand controller: lockstep real-time factor, realtime overruns and latency
  lockstep   the full stack (composed controller, mode ours) in lockstep: real-time factor, with
             the answer applied in its own tick (delay 0: the experiments' setting) and with the
             one-tick delay (delay 1: physics and controller overlap)
  realtime   the full stack as deployed (config/launch/sim_controller_ours_realtime.toml: composed
             controller on CPU 0, HAL on CPU 1, SCHED_FIFO, one-tick delay, telemetry off the
             control bus) for --stack-seconds, --repeat times: watchdog trips, states answered in
             time, state->command latency, overruns, trunk height against its start, and the
             time the hypervisor took from each CPU meanwhile (steal, /proc/stat: a stall of the
             whole guest, which no process inside it can see)
  separate   the same with estimator, admittance and WBC as three processes (one run), for comparison
  breakdown  where a realtime tick's time goes (qmtools.looptrace on a traced run)
  wbc        the WBC alone on the states of a recorded run, both modes (qm_bench_wbc)
  ee_push    the scenario in realtime (--repeat runs) against its lockstep run: overshoot within
             1 percentage point, peak deviation within 5 %, no fall
  spy        what `qm spy` costs on the lockstep full stack: its CPU (process time / wall time)
             and that per HAL tick (six channels decoded per tick); target 25 % of one core
  floor      before and after the runs: how late a 1 kHz SCHED_FIFO sleep wakes on this machine
             now (qm_bench_tick); a loop cannot be more punctual than its machine

Usage: ./qm bench [--stack-seconds 60] [--repeat 3] [--quick] [--json FILE] [--trot | --identification | --spy | --ee-push]
Figures are medians over the repeats unless the row says otherwise. The machine is what it is:
rerun the floor (build/bin/qm_bench_tick, docs/performance.md) beside a benchmark when it seems slow.
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from qmtools.paths import SOURCE_DIR as SOURCE

def run(build, launch_name, hal_args, port, tmp, trace_dir=None, name="bench"):
    """One supervised run of a shipped launch file with extra HAL arguments; returns the HAL's
    stats JSON and the log path."""
    import os
    from qmtools.stack import lcm_url, write_launch
    launch = tomllib.loads((SOURCE / "config" / "launch" / (launch_name + ".toml")).read_text())
    stats = Path(tmp) / (name + ".json")
    for p in launch["process"]:
        if p["name"] == "hal":
            p["args"] = list(p["args"]) + hal_args + ["--stats", str(stats)]
    path = write_launch(launch, Path(tmp) / (name + ".toml"))
    log = Path(tmp) / (name + ".lcmlog")
    cmd = [str(Path(build) / "bin" / "qm_supervisor"), str(path), "--quiet", "--log", str(log), "--lcm-url", lcm_url(port)]
    env = dict(os.environ)
    env.pop("QM_TRACE_DIR", None)
    if trace_dir:
        env["QM_TRACE_DIR"] = str(trace_dir)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, env=env)
    if r.returncode not in (0, 3):
        sys.exit("benchmark run %s failed (%d):\n%s" % (launch_name, r.returncode, r.stderr[-3000:]))
    return json.loads(stats.read_text()), log, r.returncode


def trunk_height_deviation(log, skip_s=1.0):
    """Largest |z - z_start| of the trunk origin (SIM_TRUTH) after skip_s, and the start height."""
    from qmtools.lcmlog import Decoder, LogReader
    dec = Decoder()
    z0, worst = None, 0.0
    for ev in LogReader(str(log)):
        if ev.channel != "SIM_TRUTH":
            continue
        m = dec.decode(ev.data)
        z = m.base_position[2]
        if z0 is None:
            z0 = z
        if m.utime >= skip_s * 1e6:
            worst = max(worst, abs(z - z0))
    return worst, z0


def host_steal_ms(stat_text=None):
    """Per-CPU time the hypervisor ran something else while this guest wanted the CPU ("steal",
    the 8th field of each cpuN line of /proc/stat), in ms; None where the kernel does not say.
    A 20 ms stall of a guest's core is invisible to every process inside it: this is the one
    counter that names it."""
    if stat_text is None:
        try:
            stat_text = Path("/proc/stat").read_text()
        except OSError:
            return None
    tick_ms = 1000.0 / os.sysconf("SC_CLK_TCK")
    out = {}
    for line in stat_text.splitlines():
        f = line.split()
        if len(f) > 8 and f[0].startswith("cpu") and f[0] != "cpu":
            out[int(f[0][3:])] = int(f[8]) * tick_ms
    return out or None


def steal_between(before, after):
    """Steal per CPU [ms] between two host_steal_ms() readings, as a list by CPU number."""
    if not before or not after:
        return None
    return [after[c] - before.get(c, after[c]) for c in sorted(after)]


def with_host_steal(run_fn):
    """run_fn()'s result, and the host's steal per CPU [ms] while it ran (None where not counted)."""
    before = host_steal_ms()
    result = run_fn()
    return result, steal_between(before, host_steal_ms())


def steal_text(steal):
    """'CPU 0 / CPU 1' steal of one run for the table."""
    return "%.0f / %.0f ms" % tuple(steal[:2]) if steal and len(steal) >= 2 else "n/a"


def realtime_figures(stats):
    ticks = stats["ticks"]
    return {"ticks": ticks, "missed_ticks": stats.get("missed_ticks"),
            "answered_in_time_pct": 100.0 * (ticks - stats.get("missed_ticks", 0)) / ticks if ticks else float("nan"),
            "overruns": stats["overruns"], "overrun_pct": 100.0 * stats["overruns"] / ticks if ticks else float("nan"),
            "latency_p50_us": stats["latency_us"]["p50"], "latency_p99_us": stats["latency_us"]["p99"],
            "latency_max_us": stats["latency_us"]["max"], "watchdog_tripped": stats["watchdog_tripped"]}


def trot_figures(build_dir, tmp, realtime_s):
    """The WBC's solve time per tick trotting against standing (WBC_DEBUG of a lockstep
    trot_in_place), and the full stack trotting in realtime: overruns, latency, whether it stayed up."""
    from qmtools.experiments import locomotion, metrics, runner
    _, scn = runner.load_scenario("trot_in_place")
    scn["scenario"]["duration"] = 8.0
    scn["command"] = [c for c in scn["command"] if c["t"] < 8.0]
    r = runner.run(scn, "ours", Path(tmp) / "trot_lock", 7909)
    from qmtools.lcmlog import Decoder, LogReader
    dec = Decoder()
    solve = {0: [], 1: []}
    for ev in LogReader(r["log"]):
        if ev.channel == "WBC_DEBUG":
            m = dec.decode(ev.data)
            if m.utime >= 200000:  # after the first ticks' start-up
                solve[m.gait].append(m.solve_time_us)
    out = {}
    for g, name in ((0, "stand"), (1, "trot")):
        x = sorted(solve[g])
        out["wbc_solve_us_" + name] = {"p50": x[len(x) // 2], "p99": x[int(len(x) * 0.99)], "max": x[-1], "ticks": len(x)}
    scn["scenario"]["duration"] = realtime_s + 1.0
    scn["command"] = [{"t": 1.0, "gait": "trot", "period": 0.5, "duty": 0.6}]
    r, steal = with_host_steal(lambda: runner.run(scn, "ours", Path(tmp) / "trot_rt", 7911, realtime=True))
    S = metrics.load_series(r["log"])
    M = locomotion.compute(scn, S, metrics.compute(scn, S, "ours"))
    st = r["hal_stats"]
    out["realtime"] = dict(realtime_figures(st), host_steal_ms=steal, fell=M["fell"],
                           max_xy_error_m=M.get("max_xy_error_m"), max_height_error_m=M.get("max_height_error_m"),
                           supervisor_exit=r["returncode"])
    Path(r["log"]).unlink()
    return out


def spy_figures(build_dir, tmp, port=7909, listen_s=8.0):
    """qm spy --once --json for listen_s on the lockstep full stack (sim_wbc_ours_lockstep, the HAL
    ticking as fast as the controller answers); returns spy's CPU fraction, the HAL's tick rate over
    the same window, and the CPU per HAL tick. The stack runs beside spy on the same 2 cores, so the
    figure includes what spy loses to it; a quiet machine gives the lower number."""
    from qmtools.stack import Run, derive_launch, latest_heartbeat, lcm_url, wait_for
    launch = derive_launch("sim_wbc_ours_lockstep", Path(tmp), {"hal": ["--duration", "600"]})
    run_ = Run(launch, Path(tmp) / "spy_stack.lcmlog", port, supervisor_args=("--quiet",))
    try:
        def ticking():
            if run_.proc.poll() is not None:
                sys.exit("the stack for the spy benchmark ended:\n" + run_.proc.communicate()[1][-2000:])
            h = latest_heartbeat(run_.log_path, "hal")
            return h is not None and h.ticks > 100
        wait_for(ticking, 180, "the HAL to tick", poll=0.5)
        r = subprocess.run([sys.executable, "-m", "qmtools.spy", "--build-dir", str(build_dir), "--url", lcm_url(port),
                            "--once", "--json", "--duration", str(listen_s)], capture_output=True, text=True, timeout=120)
    finally:
        run_.proc.send_signal(signal.SIGINT)
        run_.wait()
    if r.returncode != 0:
        sys.exit("qm spy failed:\n" + r.stderr[-3000:])
    o = json.loads(r.stdout)
    hal = next(h for h in o["heartbeats"] if h["process"] == "hal")
    cpu, rate = o["cpu_fraction"], hal["tick_rate_hz"]
    return {"cpu_fraction": cpu, "hal_tick_rate_hz": rate, "cpu_ms_per_hal_tick": 1e3 * cpu / rate,
            "duration_s": o["duration_s"]}


def spy_row(f):
    return ("qm spy on the lockstep full stack: CPU of one core (ms per HAL tick at %.0f Hz)" % f["hal_tick_rate_hz"],
            "%.1f %% (%.3f ms)" % (100 * f["cpu_fraction"], f["cpu_ms_per_hal_tick"]), "< 25 %")


def ee_push_figures(build_dir, tmp, repeat, port=7913):
    """ee_push (mode ours) once in lockstep and `repeat` times in realtime (the deployed layout,
    one-tick delay): each realtime run against the lockstep one, as `qm experiment ee_push
    --realtime` reports it, with the host's steal meanwhile."""
    from qmtools.experiments import experiment, runner
    _, scn = runner.load_scenario("ee_push")

    def measured(name, realtime):
        (r, _, m), steal = with_host_steal(
            lambda: experiment.measure_run(scn, "ours", Path(tmp) / name, port, realtime=realtime))
        Path(r["log"]).unlink()
        return m, steal

    lock, _ = measured("ee_push_lock", False)
    runs = []
    for i in range(repeat):
        rt, steal = measured("ee_push_rt%d" % i, True)
        c = experiment.realtime_comparison({"ours": lock, "ours realtime": rt}, ["ours"])["ours"]
        c["host_steal_ms"] = steal
        runs.append(c)
    return {"lockstep": {"overshoot_pct": lock.get("overshoot_pct"), "peak_deviation_m": lock.get("peak_deviation_m")},
            "realtime": runs}


def ee_push_rows(f):
    """The issue's ee_push targets: overshoot within 1 percentage point and peak deviation within
    5 % of the lockstep run, no fall (median of the runs, and the worst)."""
    runs = f["realtime"]
    n = len(runs)
    bad = float("inf")  # a run that fell or has no figure: its overshoot is of its own (fallen) peak

    def off(r, key, ref):
        return bad if r["fell"] or r[key] is None else abs(r[key] - ref)

    dpp = [off(r, "overshoot_difference_pp", 0.0) for r in runs]
    ratio = [off(r, "peak_deviation_ratio", 1.0) for r in runs]
    missed = [r["missed_ticks"] for r in runs if r["missed_ticks"] is not None]
    return [
        ("ee_push realtime x%d: |overshoot - lockstep's| median / worst" % n,
         "%.2f / %.2f pp" % (statistics.median(dpp), max(dpp)), "<= 1 pp"),
        ("ee_push realtime: |peak deviation / lockstep's - 1| median / worst",
         "%.1f / %.1f %%" % (100 * statistics.median(ratio), 100 * max(ratio)), "<= 5 %"),
        ("ee_push realtime: runs fallen / watchdog tripped / missed ticks (median)",
         "%d / %d / %s" % (sum(1 for r in runs if r["fell"]), sum(1 for r in runs if r["watchdog_tripped"]),
                             "%.0f" % statistics.median(missed) if missed else "n/a"), "0 falls"),
        ("ee_push realtime: host steal per run, CPU 0 / CPU 1 (* fell)", ", ".join(
            steal_text(r["host_steal_ms"]) + ("*" if r["fell"] else "") for r in runs), ""),
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(SOURCE / "build"))
    ap.add_argument("--stack-seconds", type=float, default=60.0, help="realtime full-stack run length [s]")
    ap.add_argument("--repeat", type=int, default=3, help="realtime full-stack runs (medians)")
    ap.add_argument("--quick", action="store_true", help="10 s realtime runs, 1 repeat, no separate-process run")
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--identification", action="store_true",
                    help="only the identification benchmark: qm_fit's time per joint and for the whole robot")
    ap.add_argument("--trot", action="store_true",
                    help="only the trot figures: the WBC's solve time trotting against standing, the trot in realtime")
    ap.add_argument("--spy", action="store_true", help="only the cost of qm spy on the lockstep full stack")
    ap.add_argument("--ee-push", action="store_true",
                    help="only ee_push in realtime against lockstep (--repeat realtime runs)")
    args = ap.parse_args(argv)
    if args.ee_push:
        from qmtools.paths import use_build_dir
        use_build_dir(args.build_dir)
        with tempfile.TemporaryDirectory() as tmp:
            f = ee_push_figures(args.build_dir, tmp, args.repeat)
        for what, fig, target in ee_push_rows(f):
            print("%s  %s  target %s" % (what, fig, target))
        if args.json:
            Path(args.json).write_text(json.dumps(f, indent=2) + "\n")
        return
    if args.spy:
        from qmtools.paths import use_build_dir
        use_build_dir(args.build_dir)
        with tempfile.TemporaryDirectory() as tmp:
            f = spy_figures(args.build_dir, tmp)
        what, fig, target = spy_row(f)
        print("%s  %s  target %s" % (what, fig, target))
        if args.json:
            Path(args.json).write_text(json.dumps(f, indent=2) + "\n")
        return
    if args.trot:
        from qmtools.paths import use_build_dir
        use_build_dir(args.build_dir)
        with tempfile.TemporaryDirectory() as tmp:
            res = trot_figures(args.build_dir, tmp, 10.0 if args.quick else 30.0)
        print(json.dumps(res, indent=2))
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
        return
    if args.identification:
        from qmtools.paths import use_build_dir
        from qmtools.experiments import identify_bench
        use_build_dir(args.build_dir)
        res = identify_bench.run(args.build_dir)
        identify_bench.print_table(res)
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
        return
    if args.quick:
        args.stack_seconds, args.repeat = 10.0, 1
    from qmtools.paths import use_build_dir
    use_build_dir(args.build_dir)
    from qmtools import looptrace
    med = statistics.median
    out = {}
    rows = []  # (what, figure, target)

    def say(msg):
        print("[bench] " + msg, file=sys.stderr, flush=True)

    def floor(label):
        """The machine's floor now: lateness of a 1 kHz SCHED_FIFO sleep on the HAL's CPU."""
        r = subprocess.run([str(Path(args.build_dir) / "bin" / "qm_bench_tick"), "--ticks", "5000", "--cpu", "1"],
                           capture_output=True, text=True, timeout=60)
        if r.returncode != 0:
            sys.exit("qm_bench_tick failed:\n" + r.stderr)
        f = json.loads(r.stdout)
        out["floor_" + label] = f
        rows.append(("machine floor (%s): 1 kHz sleep lateness p50 / p99, ticks > 1 ms late" % label,
                     "%.0f / %.0f us, %.2f %%" % (f["late_us"]["p50"], f["late_us"]["p99"], 100.0 * f["over_1ms"] / f["ticks"]),
                     "quiet: ~80 / ~120 us, 0.1 %"))

    with tempfile.TemporaryDirectory() as tmp:
        floor("before")
        # The stand loop.
        say("stand loop, lockstep 20 s and realtime 10 s ...")
        lock, _, _ = run(args.build_dir, "sim_stand_lockstep", ["--duration", "20"], 7901, tmp, name="stand_lock")
        rt, _, _ = run(args.build_dir, "sim_stand_realtime", ["--duration", "10"], 7902, tmp, name="stand_rt")
        out["stand"] = {"lockstep_rtf": lock["ticks"] / lock["wall_time_s"] / 1000.0, "realtime": realtime_figures(rt)}
        rows.append(("stand loop: lockstep real-time factor", "%.2f" % out["stand"]["lockstep_rtf"], ""))
        rows.append(("stand loop: realtime overruns / latency p99", "%d / %.0f us" % (
            rt["overruns"], rt["latency_us"]["p99"]), ""))

        # The full stack in lockstep.
        for delay in (0, 1):
            say("full stack lockstep 10 s, command delay %d ..." % delay)
            s, _, _ = run(args.build_dir, "sim_controller_ours_lockstep",
                          ["--duration", "10", "--command-delay-ticks", str(delay)], 7903, tmp, name="lock%d" % delay)
            out["lockstep_rtf_delay%d" % delay] = s["ticks"] / s["wall_time_s"] / 1000.0
            rows.append(("full stack lockstep real-time factor, delay %d" % delay,
                         "%.2f" % out["lockstep_rtf_delay%d" % delay], ">= 3" if delay == 0 else ""))

        # The full stack in realtime, as deployed.
        reps = []
        trace_dir = Path(tmp) / "trace"
        trace_dir.mkdir()
        for i in range(args.repeat):
            say("full stack realtime %.0f s, run %d of %d ..." % (args.stack_seconds, i + 1, args.repeat))
            (s, log, rc), steal = with_host_steal(lambda: run(
                args.build_dir, "sim_controller_ours_realtime", ["--duration", str(args.stack_seconds)], 7905, tmp,
                trace_dir=trace_dir if i == 0 else None, name="rt%d" % i))
            f = realtime_figures(s)
            f["host_steal_ms"] = steal
            f["trunk_height_deviation_m"], f["trunk_start_height_m"] = trunk_height_deviation(log)
            f["supervisor_exit"] = rc
            reps.append(f)
            log.unlink()
        out["realtime"] = reps
        key = lambda k: med(r[k] for r in reps)
        rows += [
            ("realtime %.0f s x%d: watchdog trips (runs tripped)" % (args.stack_seconds, args.repeat),
             "%d of %d" % (sum(1 for r in reps if r["watchdog_tripped"]), len(reps)), "0"),
            ("realtime: states answered within the declared delay", "%.3f %%" % key("answered_in_time_pct"), ">= 99.9 %"),
            ("realtime: state->command latency p50", "%.0f us" % key("latency_p50_us"), ""),
            ("realtime: state->command latency p99", "%.0f us" % key("latency_p99_us"), "< 1000 us"),
            ("realtime: state->command latency max (worst run)", "%.0f us" % max(r["latency_max_us"] for r in reps), ""),
            ("realtime: overruns", "%.3f %%" % key("overrun_pct"), "< 0.1 %"),
            ("realtime: trunk height, max |z - z_start| after 1 s (worst run)",
             "%.1f mm" % (1e3 * max(r["trunk_height_deviation_m"] for r in reps)), "< 10 mm"),
            ("realtime: host steal per run, CPU 0 / CPU 1 (* watchdog tripped)", ", ".join(
                steal_text(r["host_steal_ms"]) + ("*" if r["watchdog_tripped"] else "") for r in reps), ""),
        ]
        out["breakdown"] = looptrace.summarize(looptrace.read_traces(trace_dir))

        if not args.quick:
            say("separate processes realtime 20 s ...")
            s, log, _ = run(args.build_dir, "sim_wbc_ours_realtime", ["--duration", "20"], 7907, tmp, name="sep")
            f = realtime_figures(s)
            out["separate_realtime"] = f
            rows.append(("separate processes, realtime 20 s: answered in time / latency p99 / watchdog",
                         "%.2f %% / %.0f us / %s" % (f["answered_in_time_pct"], f["latency_p99_us"],
                                                     "TRIPPED" if f["watchdog_tripped"] else "ok"), ""))
            log.unlink()

        # Trotting: the WBC's solve time, and the loop in realtime.
        say("trot in place: lockstep 8 s, then realtime %.0f s ..." % (10.0 if args.quick else 30.0))
        tr = trot_figures(args.build_dir, tmp, 10.0 if args.quick else 30.0)
        out["trot"] = tr
        for g in ("stand", "trot"):
            w_ = tr["wbc_solve_us_" + g]
            rows.append(("WBC solve time per tick, %s (lockstep): p50 / p99 / max" % g,
                         "%.0f / %.0f / %.0f us" % (w_["p50"], w_["p99"], w_["max"]), ""))
        rt_ = tr["realtime"]
        rows.append(("trot in place, realtime: fell / overruns / latency p50, p99",
                     "%s / %.2f %% / %.0f, %.0f us" % ("FELL" if rt_["fell"] else "no", rt_["overrun_pct"],
                                                       rt_["latency_p50_us"], rt_["latency_p99_us"]), "no fall"))

        say("ee_push: lockstep, then realtime x%d ..." % args.repeat)
        out["ee_push"] = ee_push_figures(args.build_dir, tmp, args.repeat)
        rows += ee_push_rows(out["ee_push"])

        floor("after")
        # The WBC alone, on the states of a lockstep run.
        say("the WBC alone on a recorded run ...")
        _, log, _ = run(args.build_dir, "sim_controller_ours_lockstep", ["--duration", "10"], 7908, tmp, name="wbclog")
        r = subprocess.run([str(Path(args.build_dir) / "bin" / "qm_bench_wbc"), "--log", str(log),
                            "--config", str(SOURCE / "config" / "wbc.toml"),
                            "--admittance", str(SOURCE / "config" / "admittance.toml"),
                            "--model", str(SOURCE / "robots" / "scene.xml")], capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            sys.exit("qm_bench_wbc failed:\n" + r.stderr)
        out["wbc"] = r.stdout.strip().splitlines()

        say("qm spy on the lockstep full stack, 8 s ...")
        out["spy"] = spy_figures(args.build_dir, tmp)
        rows.append(spy_row(out["spy"]))

    w = max(len(r[0]) for r in rows)
    print("%-*s  %-26s %s" % (w, "figure", "measured", "target"))
    for what, fig, target in rows:
        print("%-*s  %-26s %s" % (w, what, fig, target))
    print()
    print("where a realtime tick's time goes (first realtime run, after its first second):")
    looptrace.print_table(out["breakdown"])
    print()
    for line in out["wbc"]:
        print(line)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=str) + "\n")


if __name__ == "__main__":
    main()
