"""Runs one scenario (config/scenarios/<name>.toml) for one controller mode under the real
supervisor, in lockstep (or realtime), and keeps its LCM log (through qmtools.stack).

The scenario's settings reach the processes as config overlays, never as edited copies of the
shipped configs: small TOML files in the run folder that the launch file passes after the shipped
ones (`--config wbc.toml --config <run>/wbc_mu.toml`), later files overriding earlier keys (tables
merge key by key, arrays and values are replaced whole; qmtools.config.load_layered reads them
the same way)."""

import json
import time
import tomllib
from pathlib import Path

from qmtools import toml_write
from qmtools.paths import SOURCE_DIR, use_build_dir

SOURCE = SOURCE_DIR
SCENARIO_DIR = SOURCE / "config" / "scenarios"


def setup_paths(build_dir):
    """Makes `build_dir` the build the runs use (its binaries and generated LCM types)."""
    use_build_dir(build_dir)


def load_scenario(name_or_path):
    """A scenario by name (config/scenarios/<name>.toml) or path; returns (name, dict)."""
    p = Path(name_or_path)
    if not p.suffix:
        p = SCENARIO_DIR / (str(name_or_path) + ".toml")
    if not p.exists():
        known = ", ".join(sorted(x.stem for x in SCENARIO_DIR.glob("*.toml")))
        raise SystemExit("no scenario '%s' (known: %s)" % (name_or_path, known))
    scn = tomllib.loads(p.read_text())
    for key in ("duration", "modes", "floor_friction", "controller_mu", "response"):
        if key not in scn.get("scenario", {}):
            raise SystemExit("%s: [scenario] needs '%s'" % (p, key))
    if not scn.get("disturbance") and not scn.get("command"):
        raise SystemExit("%s: neither a [[disturbance]] nor a [[command]]: nothing happens" % p)
    return p.stem, scn


def write_disturbances(scn, path):
    return toml_write.write({"disturbance": [dict(d) for d in scn["disturbance"]]}, path)


def write_commands(scn, path):
    """The scenario's [[command]] entries as qm_operator's schedule (tools/operator/README.md)."""
    return toml_write.write({"command": [dict(c) for c in scn["command"]]}, path)


def operator_process(schedule):
    """qm_operator with the schedule: it sends each OPERATOR_CMD ahead of its robot time."""
    return {"name": "operator", "exec": "qm_operator",
            "args": ["--robot", SHIPPED_ROBOT, "--model", "${QM_SOURCE_DIR}/robots/scene.xml",
                     "--schedule", str(schedule)]}


def arm_joints(arm):
    """The scenario's [target] arm_joint_positions as 6 floats [rad], or SystemExit."""
    try:
        arm = [float(a) for a in arm]
    except (TypeError, ValueError):
        raise SystemExit("[target] arm_joint_positions must be 6 numbers [rad], got %r" % (arm,))
    if len(arm) != 6:
        raise SystemExit("[target] arm_joint_positions needs 6 angles, got %d" % len(arm))
    return arm


SENSOR_DIR = SOURCE / "config" / "sensors"


# The groups of a profile's figures, for finding which sensor a result depends on:
# sensors = "datasheet:imu" keeps only the IMU's figures of datasheet.toml (the others ideal).
SENSOR_GROUPS = {
    "imu": ("gyro_noise_density", "gyro_bias_sigma", "accel_noise_density", "accel_bias_sigma"),
    "orientation": ("attitude_time_constant", "yaw_drift_sigma"),
    "joints": ("encoder_resolution", "velocity_noise_sigma", "torque_noise_sigma", "torque_offset_sigma"),
    "wrist": ("ft_force_noise_sigma", "ft_force_offset_sigma", "ft_torque_noise_sigma", "ft_torque_offset_sigma"),
    "delay": ("delay_ticks",),
}


def sensor_overlay(spec, run_dir):
    """The HAL overlay of sensors = "<profile>" (the shipped file) or "<profile>:<group>" (that
    group's figures of it, written into run_dir). SystemExit naming what exists otherwise."""
    name, _, group = str(spec).partition(":")
    path = sensor_profile_path(name)
    if not group:
        return path
    if group not in SENSOR_GROUPS:
        raise SystemExit("sensors = %r: no group '%s' (groups: %s)" % (spec, group, ", ".join(SENSOR_GROUPS)))
    figures = tomllib.loads(path.read_text())["sensors"]
    kept = {k: figures[k] for k in SENSOR_GROUPS[group] if k in figures}
    kept["description"] = "%s, the %s figures only" % (name, group)
    if "seed" in figures:
        kept["seed"] = figures["seed"]
    return toml_write.write({"sensors": kept}, Path(run_dir) / ("sensors_%s_%s.toml" % (name, group)))


def add_sensor_and_state_arguments(ap):
    """--sensors PROFILE[:group] and --state truth|estimator, as experiment and evaluate take them."""
    ap.add_argument("--sensors", metavar="PROFILE",
                    help="simulated sensors as a robot has them: a profile of config/sensors/ (e.g. datasheet), "
                         "or one group of its figures (datasheet:imu; groups: %s); default: the scenario's, else "
                         "ideal" % ", ".join(SENSOR_GROUPS))
    ap.add_argument("--state", choices=("truth", "estimator"),
                    help="the controllers on the simulator's base state or on qm_estimator's (default: the "
                         "scenario's)")


def sensor_profile_path(name):
    """config/sensors/<name>.toml; SystemExit naming the profiles there if there is none."""
    name = str(name).partition(":")[0]
    path = SENSOR_DIR / (name + ".toml")
    if not path.is_file():
        have = ", ".join(sorted(p.stem for p in SENSOR_DIR.glob("*.toml"))) or "none"
        raise SystemExit("sensors = %r: no config/sensors/%s.toml (profiles: %s)" % (name, name, have))
    return path


EXPERIMENT_LOCKSTEP_TIMEOUT_MS = 2000


def overlays(scn, run_dir):
    """The config overlays a scenario needs, written into run_dir: {(process, flag): [path]},
    e.g. {("wbc", "--config"): [<run>/wbc_mu.toml]}. Nothing for a setting equal to the
    shipped one, so a run without overrides uses exactly the shipped files."""
    run_dir = Path(run_dir).resolve()
    out = {}

    def add(path, doc, *uses):
        p = toml_write.write(doc, run_dir / path)
        for use in uses:
            out.setdefault(use, []).append(str(p))

    # A lockstep experiment waits for every command: a tick that went on without its answer (the
    # HAL's lockstep timeout) is no longer the reproducible experiment, and on a loaded 2-core
    # machine the shipped 100 ms timed out in 13 of 20 runs (three evaluations side by side,
    # measured 2026-12-18). The wait is twice the supervisor's heartbeat timeout (1000 ms in every
    # launch file), so a process that is alive but starved is waited for, and one that died is
    # named by the supervisor first. Runs that still time out are reported (experiment, evaluate).
    hal_toml = tomllib.loads((SOURCE / "config" / "hal_sim.toml").read_text())
    if hal_toml["lockstep"]["timeout_ms"] < EXPERIMENT_LOCKSTEP_TIMEOUT_MS:
        add("hal_lockstep.toml", {"lockstep": {"timeout_ms": EXPERIMENT_LOCKSTEP_TIMEOUT_MS}}, ("hal", "--config"))
    mu = float(scn["scenario"]["controller_mu"])
    admittance_toml = tomllib.loads((SOURCE / "config" / "admittance.toml").read_text())
    if abs(tomllib.loads((SOURCE / "config" / "wbc.toml").read_text())["wbc"]["mu"] - mu) > 1e-12:
        add("wbc_mu.toml", {"wbc": {"mu": mu}}, ("wbc", "--config"))
    if abs(admittance_toml["admittance"]["mu"] - mu) > 1e-12:
        # The WBC reads the admittance config too (its bounds and proxy gains).
        add("admittance_mu.toml", {"admittance": {"mu": mu}}, ("admittance", "--config"), ("wbc", "--admittance"))
    estimate = scn["scenario"].get("trunk_force_estimate")
    shipped_estimate = admittance_toml["admittance"].get("trunk_force_estimate", "gravity")  # the struct's default
    if estimate is not None and estimate != shipped_estimate:
        # How the trunk proxies' measured force is estimated (docs/algorithm.md, "The bank of 12
        # coordinates"); qm_admittance checks the name.
        add("admittance_trunk_force.toml", {"admittance": {"trunk_force_estimate": estimate}},
            ("admittance", "--config"), ("wbc", "--admittance"))
    limit_on = scn["scenario"].get("arm_limit_on")
    shipped_on = admittance_toml["bounds"].get("arm_limit_on", "applied_torque")  # the struct's default
    if limit_on is not None and limit_on != shipped_on:
        # What the arm's bound limits: the tracking force or the applied torque (ArmLimitOn).
        add("admittance_arm_limit_on.toml", {"bounds": {"arm_limit_on": limit_on}}, ("admittance", "--config"),
            ("wbc", "--admittance"))
    limit = scn["scenario"].get("arm_torque_limit")
    if limit is not None:
        # A weaker arm: the same limit for the admittance's set F and the WBC's torque constraints.
        if len(limit) != 6 or not all(float(v) > 0 for v in limit):
            raise SystemExit("scenario.arm_torque_limit: 6 positive torques [N m], got %r" % (limit,))
        limit = [float(v) for v in limit]
        add("admittance_arm_limit.toml", {"bounds": {"arm_torque_limit": limit}}, ("admittance", "--config"),
            ("wbc", "--admittance"))
        add("wbc_arm_limit.toml", {"limits": {"arm_torque_limit": limit}}, ("wbc", "--config"))
    sensors = scn["scenario"].get("sensors")
    if sensors is not None:
        # Sensors as the robot has them (qm/sim/sensor_model.hpp): a shipped profile of
        # config/sensors/ (or one group of its figures), an overlay of the HAL's config. Absent:
        # ideal sensors.
        out.setdefault(("hal", "--config"), []).append(str(sensor_overlay(sensors, run_dir)))
    arm = scn.get("target", {}).get("arm_joint_positions")
    if arm is not None:
        # The scenario's start pose (the HAL) and the controllers' nominal target: arrays are
        # replaced whole, so the overlay has the shipped legs and the scenario's arm. qm_operator
        # too: each OPERATOR_CMD carries the hand's target, its nominal point in the trunk frame.
        # Without the overlay a gait command moved that target from the scenario's pose to the
        # shipped one (0.2 m in the "high" pose: a 1000 N impedance force at the trot's start).
        legs = tomllib.loads((SOURCE / "config" / "robot.toml").read_text())["nominal"]["joint_positions"][:12]
        add("robot_arm.toml", {"nominal": {"joint_positions": legs + arm_joints(arm)}},
            ("hal", "--robot"), ("admittance", "--robot"), ("wbc", "--robot"), ("operator", "--robot"))
    return out


SHIPPED_ROBOT = "${QM_SOURCE_DIR}/config/robot.toml"


# In the composed layout (qm_controller, controller/README.md) the three controllers' flags carry
# their process's name: the overlay of (process, flag) goes to the controller's flag here.
COMPOSED_FLAGS = {("estimator", "--config"): "--estimator-config",
                  ("admittance", "--config"): "--admittance-config",
                  ("wbc", "--admittance"): "--admittance-config",
                  ("wbc", "--config"): "--wbc-config",
                  ("admittance", "--robot"): "--robot",
                  ("wbc", "--robot"): "--robot"}
LAYOUTS = ("composed", "separate")


def composed_overlays(extra):
    """overlays() keyed for the composed layout: {("controller", flag): [path]}, each path once."""
    out = {}
    for (proc, flag), paths in extra.items():
        key = (proc, flag) if proc in ("hal", "operator") else ("controller", COMPOSED_FLAGS[(proc, flag)])
        for path in paths:
            if path not in out.setdefault(key, []):
                out[key].append(path)
    return out


def derive_run_launch(scn, mode, run_dir, observer=True, layout="separate", realtime=False):
    """The shipped launch of the layout and loop (sim_wbc_<mode>_<loop>.toml for "separate",
    sim_controller_<mode>_<loop>.toml for "composed") with the scenario's settings: the HAL gets
    --duration, --friction, --disturbances and --stats; the controllers get config overlays with
    the scenario's controller_mu, and all of them the arm start pose (see overlays()).
    observer: in mode ci, also run the admittance, whose PROXY the ci WBC ignores, to record the
    commanded force tau_d of eq. (4) (the same function of the same state the ci WBC uses); the
    composed controller always runs it."""
    from qmtools.stack import LAUNCH_DIR, write_launch
    if layout not in LAYOUTS:
        raise SystemExit("layout must be one of %s, not %r" % (", ".join(LAYOUTS), layout))
    s = scn["scenario"]
    state = s.get("state", "estimator")
    if state not in ("estimator", "truth"):
        raise SystemExit("[scenario] state must be \"estimator\" or \"truth\", not %r" % state)
    # Absolute, because the launch file is read from another directory.
    run_dir = Path(run_dir).resolve()
    loop = "realtime" if realtime else "lockstep"
    stem = "sim_wbc" if layout == "separate" else "sim_controller"
    launch = tomllib.loads((LAUNCH_DIR / ("%s_%s_%s.toml" % (stem, mode, loop))).read_text())
    if layout == "separate" and mode == "ci" and observer:
        ours = tomllib.loads((LAUNCH_DIR / ("sim_wbc_ours_%s.toml" % loop)).read_text())
        adm = [p for p in ours["process"] if p["name"] == "admittance"][0]
        idx = [p["name"] for p in launch["process"]].index("wbc")
        launch["process"].insert(idx, adm)
    names = [p["name"] for p in launch["process"]]
    estimator = "estimator" if layout == "separate" else "controller"
    if state == "truth" and estimator not in names:
        raise SystemExit("state = \"truth\": the launch file has no process named '%s' (%s)" % (estimator, names))
    extra = overlays(scn, run_dir)
    if layout == "composed":
        extra = composed_overlays(extra)
    dist = write_disturbances(scn, run_dir / "disturbances.toml") if scn.get("disturbance") else None
    if scn.get("command"):
        # Before the HAL, so that with ordered_start it runs before the first tick.
        idx = [p["name"] for p in launch["process"]].index("hal")
        launch["process"].insert(idx, operator_process(write_commands(scn, run_dir / "commands.toml")))
    for p in launch["process"]:
        args = list(p.get("args", []))
        for (proc, flag), paths in extra.items():
            if proc != p["name"]:
                continue
            if flag not in args:
                if proc == "hal" and flag == "--robot":
                    # qm_hal's --robot replaces the [sim] robot_config of its config: start from
                    # the shipped robot.toml, then the overlay.
                    args += ["--robot", SHIPPED_ROBOT]
                else:
                    raise SystemExit("launch %s: process %s has no %s to overlay" % (mode, proc, flag))
            # Right after the last file given with the flag, so each overlay reads next to its base.
            at = len(args) - args[::-1].index(flag) + 1
            args[at:at] = [x for path in paths for x in (flag, path)]
        if p["name"] == estimator and state == "truth":
            args.append("--truth")
        if p["name"] == "hal":
            args += ["--duration", repr(float(s["duration"])), "--friction", repr(float(s["floor_friction"])),
                     "--stats", str(run_dir / "hal_stats.json")]
            if dist is not None:
                args += ["--disturbances", str(dist)]
        p["args"] = args
    return write_launch(launch, run_dir / "launch.toml")


def run(scn, mode, run_dir, port, observer=True, layout="composed", realtime=False):
    """Runs one mode; returns a dict with the log path, wall time and the HAL's loop figures.
    layout "composed" (the default: one controller process, the same answers bit for bit as the
    separate processes, fewer hops per tick) or "separate"; realtime: the realtime launch."""
    from qmtools.stack import Run
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    launch = derive_run_launch(scn, mode, run_dir, observer, layout, realtime)
    log_path = run_dir / "run.lcmlog"
    if log_path.exists():
        log_path.unlink()
    t0 = time.monotonic()
    r = Run(launch, log_path, port, supervisor_args=("--quiet",)).wait()
    wall = time.monotonic() - t0
    (run_dir / "supervisor.stderr.txt").write_text(r.stderr)
    stats = {}
    if (run_dir / "hal_stats.json").exists():
        stats = json.loads((run_dir / "hal_stats.json").read_text())
    return {"mode": mode, "returncode": r.returncode, "log": log_path, "wall_s": wall, "hal_stats": stats,
            "stderr_tail": r.stderr[-2000:]}
