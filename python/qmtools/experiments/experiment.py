#!/usr/bin/env python3
"""qm experiment <name>: runs config/scenarios/<name>.toml in lockstep for each of its modes
(ours, ci) under the supervisor, keeps each run's LCM log, and writes results/<name>/:

  <mode>/run.lcmlog          the recorded log (and launch.toml, disturbances.toml, hal_stats.json)
  metrics.json               every metric of every mode, the acceptance of ours, timings, gains
  table.md                   the same as markdown tables (printed too), with every gain used
  response.png               Fig. 4 / 6a: response along x, ours (actual, proxy) and cI
  arm_joints.png             Fig. 5: joints 2 and 3, angle and torques against the limit
  trunk_force.png            Fig. 6b, c: stance force on the trunk against the friction bound
  render_<mode>_<moment>.png the robot before the push, at peak deviation and after settling

With --realtime, every mode also runs in realtime (<mode>_realtime/), and the table shows its
metrics beside the lockstep ones with the differences.

Exit code 0 when every run ran to its end (the acceptance is reported, not enforced here; the
ctest tests/experiments asserts it).
"""

import argparse
import json
import sys
import time
from pathlib import Path

from qmtools.experiments import runner

SOURCE = runner.SOURCE


def fmt(v, unit=""):
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return ("%.4g" % v) + unit
    return str(v) + unit


ROWS = [
    ("peak deviation while pushed", "peak_deviation_m", 1e3, " mm"),
    ("max deviation after release", "max_error_after_release_m", 1e3, " mm"),
    ("pre-push offset from target", "pre_push_offset_m", 1e3, " mm"),
    ("overshoot after release", "overshoot_pct", 1, " %"),
    ("±2 % band (of peak)", "band_m", 1e3, " mm"),
    ("rest jitter σ before the push (the band is ≥ 5σ)", "rest_jitter_m", 1e3, " mm"),
    ("band exits after release", "band_exits", None, ""),
    ("band crossings after release", "band_crossings", None, ""),
    ("2 % settling time after release", "settling_time_s", 1, " s"),
    ("final error", "final_error_m", 1e3, " mm"),
    ("final error in the world (SIM_TRUTH; the rows above: as the robot believes)", "world_final_error_m", 1e3, " mm"),
    ("max proxy-actual separation, arm", "max_proxy_separation_arm_rad", 1, " rad"),
    ("max proxy-actual separation, trunk x", "max_proxy_separation_trunk_x_m", 1e3, " mm"),
    ("max WBC stance force x", "max_stance_fx_N", 1, " N"),
    ("friction bound μ f_z at that tick", "friction_bound_at_peak_N", 1, " N"),
    ("time at the friction bound", "at_friction_bound_s", 1, " s"),
    ("max ground force x / f_z (truth)", "max_ground_fx_over_fz", 1, ""),
    ("max foot slip", "max_foot_slip_m", 1e3, " mm"),
    ("slipped", "slipped", None, ""),
    ("min trunk height", "min_trunk_height_m", 1e3, " mm"),
    ("max trunk tilt", "max_tilt_deg", 1, " °"),
    ("fell", "fell", None, ""),
    ("first fall condition at", "fell_time_s", 1, " s"),
    ("first arm torque over its limit at", "first_arm_over_limit_s", 1, " s"),
    ("simulation diverged (MuJoCo reset) at", "diverged_at_s", 1, " s"),
    ("QP failure ticks", "qp_failure_ticks", None, ""),
    ("estimator position error (vs SIM_TRUTH) at the end", "estimator_position_error_final_m", 1e3, " mm"),
    ("estimator position error, max", "estimator_position_error_max_m", 1e3, " mm"),
    ("estimator position error, max horizontal", "estimator_max_xy_error_m", 1e3, " mm"),
    ("estimator position error, max vertical", "estimator_max_z_error_m", 1e3, " mm"),
    ("estimator horizontal drift per 10 s", "estimator_xy_drift_per_10s_m", 1e3, " mm"),
    ("estimator velocity error, RMS", "estimator_velocity_rms_mps", 1e3, " mm/s"),
    ("estimator orientation error, max", "estimator_orientation_error_max_deg", 1, " °"),
    ("estimator heading error at the end", "estimator_yaw_error_final_deg", 1, " °"),
]
# Rows about a push (shown only for scenarios with a [[disturbance]]); the foot slip of a standing
# robot too: a walking one's is per stance phase (qmtools.experiments.locomotion).
PUSH_KEYS = {"peak_deviation_m", "max_error_after_release_m", "pre_push_offset_m", "overshoot_pct", "band_m",
             "band_exits", "band_crossings", "settling_time_s", "final_error_m", "max_proxy_separation_trunk_x_m",
             "max_stance_fx_N", "friction_bound_at_peak_N", "at_friction_bound_s", "max_ground_fx_over_fz",
             "max_foot_slip_m", "slipped", "world_final_error_m"}


def acceptance(scn, M):
    """Mode ours' acceptance: the push's (metrics.acceptance) where the scenario pushes, the
    locomotion bounds where it walks (locomotion.acceptance); both for a push while trotting."""
    from qmtools.experiments import locomotion
    from qmtools.experiments import metrics as metrics_mod
    out = {}
    if scn.get("command"):
        out.update(locomotion.acceptance(scn, M))
    if scn.get("disturbance"):
        out.update(metrics_mod.acceptance(scn, M))
    return out


def table(name, scn, metrics, acc):
    modes = list(metrics)
    out = ["### %s — %s (%s)" % (name, scn["scenario"]["description"], scn["scenario"].get("paper", "")), "",
           "| metric | " + " | ".join(m if m != "ci" else "cI" for m in modes) + " |",
           "|---|" + "---|" * len(modes)]
    from qmtools.experiments import locomotion
    pushed = bool(scn.get("disturbance"))
    for label, key, scale, unit in ROWS:
        if not pushed and key in PUSH_KEYS:
            continue
        if key == "rest_jitter_m" and not scn["scenario"].get("sensors"):
            continue  # ideal sensors: no jitter, the start pose is the rest pose (metrics.py)
        if (key.startswith("estimator_") or key == "world_final_error_m") and \
                all(metrics[m].get(key) is None for m in modes):
            continue  # on the simulator's state
        vals = []
        for m in modes:
            v = metrics[m].get(key)
            if scale is not None and isinstance(v, (int, float)) and not isinstance(v, bool):
                v = float(v) * scale
            vals.append(fmt(v, unit))
        out.append("| %s | %s |" % (label, " | ".join(vals)))
    for j in range(6):
        vals = []
        for m in modes:
            J = metrics[m]["arm_joints"][j]
            cmd = J.get("max_commanded_tau_d_Nm")
            flag = ""
            if J.get("proxy_saturated_ticks") is not None and m == "ours":
                # The proxy's saturated flag against the applied torque at the limit (metrics.py).
                flag = ", proxy saturated %d ticks (at the limit %d; flag without limit %d, limit without flag %d)" % (
                    J["proxy_saturated_ticks"], J["at_limit_ticks"], J["saturated_but_not_at_limit_ticks"],
                    J["at_limit_but_not_saturated_ticks"])
            vals.append("%.1f / %.0f N·m, %.2f s sat.%s%s" % (J["max_applied_Nm"], J["limit_Nm"], J["saturated_s"],
                                                            (", τ_d %.0f" % cmd) if cmd is not None else "", flag))
        out.append("| arm joint %d: max \\|τ\\| / limit, saturated | %s |" % (j + 1, " | ".join(vals)))
    out += locomotion.table_rows(metrics, fmt)
    if acc:
        out += ["", "Acceptance (mode ours):", "", "| criterion | value | bound | result |", "|---|---|---|---|"]
        for k, (ok, v, b) in acc.items():
            out.append("| %s | %s | %s | %s |" % (k, fmt(v), fmt(b), "PASS" if ok else "FAIL"))
    return "\n".join(out) + "\n"


def gains_used(run_dir):
    """Every gain of a run, read from the config files its launch file passed to the WBC (the
    shipped ones and the overlays with the scenario's mu, merged as the WBC merges them):
    {label: value}."""
    import tomllib
    from qmtools.config import files_of, load_layered
    launch = tomllib.loads((Path(run_dir) / "launch.toml").read_text())
    procs = {p["name"]: p.get("args", []) for p in launch["process"]}
    # The separate qm_wbc (--config, --admittance) or the composed qm_controller's flags for them.
    args, flags = (procs["wbc"], ("--config", "--admittance")) if "wbc" in procs else \
        (procs["controller"], ("--wbc-config", "--admittance-config"))

    def load(flag):
        return load_layered(files_of(args, flag, SOURCE))

    wbc, adm = load(flags[0]), load(flags[1])
    g = {"WBC mu (friction pyramids)": wbc["wbc"]["mu"],
         "WBC arm torque limit [N m]": wbc["limits"]["arm_torque_limit"],
         "WBC swing kp, kd": [wbc["swing"]["kp"], wbc["swing"]["kd"]],
         "WBC regularization weight": wbc["wbc"]["regularization_weight"],
         "impedance K_d (x, y, z, rx, ry, rz)": adm["impedance"]["stiffness"],
         "impedance D_d (x, y, z, rx, ry, rz)": adm["impedance"]["damping"],
         "admittance mu (trunk x, y bounds)": adm["admittance"]["mu"],
         "admittance arm bound [N m]": adm["bounds"]["arm_torque_limit"],
         "admittance trunk z bound [N]": adm["bounds"]["trunk_z"],
         "admittance trunk rotation bound [N m]": adm["bounds"]["trunk_rotation"],
         "admittance trunk tau_f": adm["admittance"]["trunk_force_estimate"],
         "admittance arm bound on": adm["bounds"].get("arm_limit_on", "applied_torque")}
    for body in ("trunk", "arm"):
        for k in ("Mo", "Do", "Ko", "Ms", "Ks", "Ds", "Ls"):
            g["%s %s%s" % (body, k, " (ours only)" if k in ("Mo", "Do", "Ko") else "")] = adm["gains"][body][k]
    return g


def gains_table(gains):
    def show(v):
        return ", ".join("%g" % x for x in v) if isinstance(v, list) else ("%g" % v if isinstance(v, float) else str(v))
    return "\n".join(["Gains (from the config files this run used; the same for both modes except where marked):", "",
                      "| gain | value |", "|---|---|"] + ["| %s | %s |" % (k, show(v)) for k, v in gains.items()]) + "\n"


def override_scenario(scn, duration=None, force=None, floor_friction=None, controller_mu=None,
                      push_duration=None, trunk_force_estimate=None, arm_limit_on=None, sensors=None,
                      state=None):
    """The scenario with some settings replaced (None: keep). force scales every disturbance's
    force vector to this magnitude; push_duration sets how long each disturbance acts."""
    s = scn["scenario"]
    for label, v in (("--duration", duration), ("--force", force), ("--floor-friction", floor_friction),
                     ("--controller-mu", controller_mu), ("--push-duration", push_duration)):
        if v is not None and not v > 0:
            raise SystemExit("%s must be positive, got %r" % (label, v))
    if duration is not None:
        s["duration"] = float(duration)
    if floor_friction is not None:
        s["floor_friction"] = float(floor_friction)
    if controller_mu is not None:
        s["controller_mu"] = float(controller_mu)
    pushes = scn.get("disturbance", [])
    if (force is not None or push_duration is not None) and not pushes:
        raise SystemExit("--force / --push-duration: the scenario has no [[disturbance]]")
    if force is not None:
        for d in pushes:
            n = sum(v * v for v in d["force"]) ** 0.5
            if not n > 0:
                raise SystemExit("--force: a disturbance has no force direction to scale (force = %s)" % d["force"])
            d["force"] = [float(force) * v / n for v in d["force"]]
    if push_duration is not None:
        for d in pushes:
            d["duration"] = float(push_duration)
    if trunk_force_estimate is not None:
        s["trunk_force_estimate"] = trunk_force_estimate
    if arm_limit_on is not None:
        s["arm_limit_on"] = arm_limit_on
    if sensors is not None:
        runner.sensor_profile_path(sensors)  # named now, not after the first run
        s["sensors"] = sensors
    if state is not None:
        s["state"] = state
    for d in pushes:
        if float(d["start"]) + float(d["duration"]) >= float(s["duration"]):
            raise SystemExit("the push (from %g s for %g s) must end before the run does (%g s): nothing would "
                             "measure the release" % (float(d["start"]), float(d["duration"]), float(s["duration"])))
    changed = ["%s %s" % (k, v) for k, v in (("duration", duration), ("force", force), ("floor friction", floor_friction),
                                             ("controller mu", controller_mu), ("push duration", push_duration),
                                             ("trunk force estimate", trunk_force_estimate),
                                             ("arm limit on", arm_limit_on), ("sensors", sensors),
                                             ("state", state))
               if v is not None]
    if changed:
        # Titles and tables name what the command line changed, so a figure never claims the file's numbers.
        s["description"] = s.get("description", "") + " [overridden: " + ", ".join(changed) + "]"
    return scn


def run_outcome(returncode, stderr):
    """How a run ended, as a result of the controller under test (never an error of the
    experiment): "ok"; "degraded: <why>" (exit 3: on schedule, but in a latched safe state or
    fallen); "diverged: <why>" (the physics blew up and the HAL stopped: the log up to there is
    the result). "failed" for anything else: then the experiment itself failed."""
    if returncode == 0:
        return "ok"
    lines = stderr.splitlines()
    if returncode == 3:
        why = [l.split("DEGRADED:", 1)[1].strip() for l in lines if "DEGRADED:" in l]
        return "degraded: " + (why[-1] if why else "?")
    diverged = [l for l in lines if "physics diverged" in l]
    if diverged:
        return "diverged: " + diverged[-1].split("physics diverged:", 1)[1].strip()
    return "failed"


def realtime_comparison(metrics, modes):
    """Each mode's realtime run against its lockstep run: overshoot difference [percentage
    points], peak deviation ratio, fall, and the loop's missed ticks."""
    out = {}
    for mode in modes:
        lock, rt = metrics.get(mode), metrics.get(mode + " realtime")
        if not lock or not rt:
            continue
        po, pr = lock.get("peak_deviation_m"), rt.get("peak_deviation_m")
        oo, orr = lock.get("overshoot_pct"), rt.get("overshoot_pct")
        out[mode] = {"overshoot_difference_pp": (orr - oo) if None not in (oo, orr) else None,
                     "peak_deviation_ratio": (pr / po) if po and pr is not None else None,
                     "fell": rt.get("fell"), "missed_ticks": rt["timing"].get("missed_ticks"),
                     "watchdog_tripped": rt["timing"].get("watchdog_tripped")}
    return out


def comparison_table(comp):
    out = ["", "Realtime against lockstep (the same scenario; realtime runs with the declared one-tick "
           "command delay, docs/performance.md):", "",
           "| mode | overshoot realtime - lockstep | peak deviation realtime / lockstep | fell | missed ticks | watchdog |",
           "|---|---|---|---|---|---|"]
    for mode, c in comp.items():
        out.append("| %s | %s pp | %s | %s | %s | %s |" % (
            "cI" if mode == "ci" else mode, fmt(c["overshoot_difference_pp"]), fmt(c["peak_deviation_ratio"]),
            fmt(c["fell"]), fmt(c["missed_ticks"]), "TRIPPED" if c["watchdog_tripped"] else "ok"))
    return "\n".join(out) + "\n"


def measure_run(scn, mode, run_dir, port, observer=True, realtime=False):
    """One run of a scenario in one mode: (the runner's result, the log's series, its metrics with
    a "timing" entry: the HAL's loop figures and how the run ended)."""
    from qmtools.experiments import locomotion
    from qmtools.experiments import metrics as metrics_mod
    r = runner.run(scn, mode, run_dir, port, observer=observer, realtime=realtime)
    st = r["hal_stats"]
    timing = {"wall_s": round(r["wall_s"], 2), "returncode": r["returncode"],
              "hal_wall_s": st.get("wall_time_s"), "ticks": st.get("ticks"),
              "real_time_factor": (st["ticks"] / st["wall_time_s"] / 1000.0) if st.get("wall_time_s") else None,
              "lockstep_timeouts": st.get("timeouts"), "missed_ticks": st.get("missed_ticks"),
              "command_delay_ticks": st.get("command_delay_ticks"),
              "watchdog_tripped": st.get("watchdog_tripped"),
              "outcome": run_outcome(r["returncode"], r["stderr_tail"])}
    S = metrics_mod.load_series(r["log"])
    M = locomotion.compute(scn, S, metrics_mod.compute(scn, S, mode))
    M["timing"] = timing
    return r, S, M


def run_experiment(name_or_path, out_dir=None, build_dir=None, port=7870, modes=None, render=True, observer=True,
                   quiet=False, scn_override=None, realtime=False):
    build_dir = Path(build_dir or SOURCE / "build")
    runner.setup_paths(build_dir)
    from qmtools.experiments import plots
    name, scn = runner.load_scenario(name_or_path)
    if scn_override:
        scn = scn_override(scn)
    out = Path(out_dir or SOURCE / "results" / name)
    out.mkdir(parents=True, exist_ok=True)
    modes = modes or scn["scenario"]["modes"]
    series, metrics, timings = {}, {}, {}
    runs = [(mode, False) for mode in modes] + ([(mode, True) for mode in modes] if realtime else [])
    for i, (mode, rt) in enumerate(runs):
        key = mode + " realtime" if rt else mode
        if not quiet:
            print("[experiment] %s: mode %s, %.1f s simulated, %s ..." % (
                name, mode, scn["scenario"]["duration"], "realtime" if rt else "lockstep"), flush=True)
        r, S, metrics[key] = measure_run(scn, mode, out / key.replace(" ", "_"), port + i, observer, rt)
        timings[key] = metrics[key]["timing"]
        if timings[key]["outcome"] == "failed" and not quiet:
            print("[experiment] %s: mode %s: the supervisor exited %d:\n%s" % (name, key, r["returncode"], r["stderr_tail"]), file=sys.stderr)
        if not rt:
            series[mode] = S  # the figures show the lockstep runs
    acc = acceptance(scn, metrics["ours"]) if "ours" in metrics else None
    gains = gains_used(out / modes[0])
    result = {"scenario": name, "settings": scn, "gains": gains, "metrics": metrics,
              "acceptance_ours": {k: {"pass": bool(ok), "value": v, "bound": b} for k, (ok, v, b) in acc.items()} if acc else None}
    (out / "metrics.json").write_text(json.dumps(result, indent=2, default=str) + "\n")
    comp = realtime_comparison(metrics, modes) if realtime else None
    if comp is not None:
        result["realtime_against_lockstep"] = comp
        (out / "metrics.json").write_text(json.dumps(result, indent=2, default=str) + "\n")
    md = table(name, scn, metrics, acc)
    if comp:
        md += comparison_table(comp)
    md += "\nHow each run ended: " + "; ".join("%s %s" % (m, t["outcome"]) for m, t in timings.items()) + "\n"
    md += "\nTimings: " + ", ".join("%s %.1f s wall for %s ticks (real-time factor %s, %s lockstep timeouts, %s missed ticks)" % (
        m, t["wall_s"], t["ticks"], fmt(t["real_time_factor"]), t["lockstep_timeouts"], fmt(t["missed_ticks"]))
        for m, t in timings.items()) + "\n"
    md += "\n" + gains_table(gains)
    (out / "table.md").write_text(md)
    if not quiet:
        print()
        print(md)
    if len(series):
        if scn.get("disturbance"):
            plots.response(scn, series, metrics, out / "response.png")
            plots.trunk_force(scn, series, metrics, out / "trunk_force.png")
        plots.arm_joints(scn, series, metrics, out / "arm_joints.png")
        if scn.get("command"):
            plots.velocity(scn, series, metrics, out / "velocity.png")
            plots.gait_diagram(scn, series, metrics, out / "gait.png")
        if render:
            from qmtools.experiments import render as render_mod
            try:
                shots = render_mod.render_runs(scn, series, metrics, out, build_dir)
                if not quiet and shots:
                    print("[experiment] renders: %s" % ", ".join(p.name for p in shots))
            except Exception as e:  # a render problem must not hide the numbers
                print("[experiment] rendering failed: %s" % e, file=sys.stderr)
    if not quiet:
        print("[experiment] results in %s" % out)
    ok = all(t["outcome"] != "failed" for t in timings.values())
    return result, ok


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario", nargs="?", help="name in config/scenarios/ or a path to a scenario TOML")
    ap.add_argument("--build-dir", default=str(SOURCE / "build"))
    ap.add_argument("--out", help="results folder (default results/<name>; with the options below, a folder "
                                  "named after them, e.g. results/ee_push_force80_push0.5)")
    ap.add_argument("--port", type=int, default=7870, help="LCM UDP port of the first mode's run (+1 per mode)")
    ap.add_argument("--modes", help="comma-separated subset of the scenario's modes")
    ap.add_argument("--duration", type=float, help="override the simulated duration [s]")
    ap.add_argument("--force", type=float, help="override the disturbance's force magnitude along its direction [N]")
    ap.add_argument("--push-duration", type=float, help="override how long the disturbance acts [s]")
    ap.add_argument("--floor-friction", type=float, help="override the floor's friction in the simulator")
    ap.add_argument("--controller-mu", type=float, help="override the controllers' friction coefficient")
    ap.add_argument("--trunk-force-estimate", choices=("gravity", "gravity_and_wrist", "stance", "zero"),
                    help="override admittance.trunk_force_estimate (config/admittance.toml): the trunk proxies' "
                         "measured force")
    ap.add_argument("--arm-limit-on", choices=("tracking_force", "applied_torque"),
                    help="override bounds.arm_limit_on (config/admittance.toml): what the arm's bound limits")
    runner.add_sensor_and_state_arguments(ap)
    ap.add_argument("--no-render", action="store_true", help="skip the robot renders")
    ap.add_argument("--realtime", action="store_true",
                    help="also run every mode in realtime (1 kHz wall clock, composed controller, one-tick command "
                         "delay) and report its metrics beside the lockstep ones")
    ap.add_argument("--no-observer", action="store_true",
                    help="mode ci: do not run qm_admittance as an observer (no commanded tau_d in the plots)")
    ap.add_argument("--list", action="store_true", help="list the scenarios")
    ap.add_argument("--sweep", action="store_true", help="run the sweep instead (see qmtools/experiments/sweep.py)")
    args, rest = ap.parse_known_args(argv)
    if args.sweep:
        from qmtools.experiments import sweep
        return sweep.main(["--build-dir", args.build_dir] + rest)
    if rest:
        ap.error("unrecognized arguments: %s" % " ".join(rest))
    if args.list or not args.scenario:
        for p in sorted(runner.SCENARIO_DIR.glob("*.toml")):
            import tomllib
            print("%-22s %s" % (p.stem, tomllib.loads(p.read_text())["scenario"].get("description", "")))
        return 0

    def override(scn):
        return override_scenario(scn, duration=args.duration, force=args.force, floor_friction=args.floor_friction,
                                 controller_mu=args.controller_mu, push_duration=args.push_duration,
                                 trunk_force_estimate=args.trunk_force_estimate, arm_limit_on=args.arm_limit_on,
                                 sensors=args.sensors, state=args.state)

    out = args.out
    if out is None:
        # Never overwrite a scenario's own results with a variation of it: the folder names it.
        parts = ["%s%g" % (k, v) for k, v in (("duration", args.duration), ("force", args.force),
                                              ("floor", args.floor_friction), ("mu", args.controller_mu),
                                              ("push", args.push_duration)) if v is not None]
        if args.trunk_force_estimate:
            parts.append("trunk_" + args.trunk_force_estimate)
        if args.arm_limit_on:
            parts.append("arm_" + args.arm_limit_on)
        if args.sensors:
            parts.append("sensors_" + args.sensors)
        if args.state:
            parts.append("state_" + args.state)
        if args.modes:
            parts.append(args.modes.replace(",", "+"))
        if parts:
            out = str(SOURCE / "results" / "_".join([runner.load_scenario(args.scenario)[0]] + parts))
    t0 = time.monotonic()
    _, ok = run_experiment(args.scenario, out, args.build_dir, args.port,
                           args.modes.split(",") if args.modes else None, render=not args.no_render,
                           observer=not args.no_observer, scn_override=override, realtime=args.realtime)
    print("[experiment] wall time %.1f s" % (time.monotonic() - t0))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
