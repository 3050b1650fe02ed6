"""Runs one scenario (config/scenarios/<name>.toml) for one controller mode under the real
supervisor, in lockstep, and keeps its LCM log (through qmtools.stack)."""

import json
import re
import time
import tomllib
from pathlib import Path

from qmtools.paths import SOURCE_DIR, use_build_dir
from qmtools.toml_write import value as _toml_value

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
    if not scn.get("disturbance"):
        raise SystemExit("%s: no [[disturbance]]" % p)
    return p.stem, scn


def write_disturbances(scn, path):
    lines = []
    for d in scn["disturbance"]:
        lines.append("[[disturbance]]")
        lines += ["%s = %s" % (k, _toml_value(v)) for k, v in d.items()]
        lines.append("")
    Path(path).write_text("\n".join(lines))
    return Path(path)


def _section_span(text, section, where):
    """(start, end) of the body of [section] in a TOML text: after its header line, up to the
    next header or the end."""
    m = re.search(r"(?m)^[ \t]*\[%s\][ \t]*(#.*)?$" % re.escape(section), text)
    if not m:
        raise SystemExit("%s: no [%s]" % (where, section))
    nxt = re.compile(r"(?m)^[ \t]*\[").search(text, m.end())
    return m.end(), (nxt.start() if nxt else len(text))


def _replace_key(text, key, value, where, section=None):
    """text with the value of the one line `key = ...` (in [section], or anywhere) replaced by
    `value`, its comment and everything else kept byte for byte; refuses anything else."""
    lo, hi = _section_span(text, section, where) if section else (0, len(text))
    pattern = re.compile(r"(?m)^[ \t]*%s[ \t]*=[ \t]*([^#\n]*?)[ \t]*(#.*)?$" % re.escape(key))
    found = list(pattern.finditer(text, lo, hi))
    if len(found) != 1:
        raise SystemExit("%s: expected one '%s = ...' line%s, found %d" % (
            where, key, " in [%s]" % section if section else "", len(found)))
    m = found[0]
    return text[:m.start(1)] + value + text[m.end(1):]


def _config_with_mu(src, dst, section, mu):
    """A copy of a config file with `mu` of [section] replaced (the rest byte for byte)."""
    text = _replace_key(Path(src).read_text(), "mu", repr(float(mu)), src, section)
    if tomllib.loads(text)[section]["mu"] != float(mu):
        raise SystemExit("%s: rewriting [%s] mu did not give %r" % (src, section, mu))
    Path(dst).write_text(text)
    return Path(dst)


def _array_span(text, section, key, where):
    """(start, end) of `key = [ ... ]` in [section] of a TOML text, the array possibly over several
    lines with comments; end is the end of the line of the closing bracket."""
    lo, hi = _section_span(text, section, where)
    k = re.compile(r"(?m)^[ \t]*%s\s*=\s*\[" % re.escape(key)).search(text, lo, hi)
    if not k:
        raise SystemExit("%s: no '%s = [' in [%s]" % (where, key, section))
    depth, i = 0, k.end() - 1
    while i < len(text):
        c = text[i]
        if c == "#":
            i = text.find("\n", i)
            if i < 0:
                break
        elif c == "[":
            depth += 1
        elif c == "]":
            depth -= 1
            if depth == 0:
                eol = text.find("\n", i)
                return k.start(), (len(text) if eol < 0 else eol)
        i += 1
    raise SystemExit("%s: '%s = [' in [%s] is not closed" % (where, key, section))


def _robot_config_with_arm(arm, run_dir):
    """Copies of config/robot.toml and config/hal_sim.toml whose nominal arm joints are `arm`
    (the scenario's start pose and the controllers' target), with absolute paths. The copy of
    robot.toml is parsed back and must equal the shipped one but for the six arm angles."""
    try:
        arm = [float(a) for a in arm]
    except (TypeError, ValueError):
        raise SystemExit("[target] arm_joint_positions must be 6 numbers [rad], got %r" % (arm,))
    if len(arm) != 6:
        raise SystemExit("[target] arm_joint_positions needs 6 angles, got %d" % len(arm))
    run_dir = Path(run_dir).resolve()
    src = SOURCE / "config" / "robot.toml"
    text = src.read_text()
    shipped = tomllib.loads(text)
    legs = shipped["nominal"]["joint_positions"][:12]
    start, end = _array_span(text, "nominal", "joint_positions", src)
    joints = ", ".join(repr(v) for v in legs + arm)
    text = text[:start] + "joint_positions = [%s]  # arm: the scenario's [target]" % joints + text[end:]
    written = tomllib.loads(text)
    expected = dict(shipped["nominal"], joint_positions=legs + arm)
    if written["nominal"] != expected or {k: v for k, v in written.items() if k != "nominal"} != \
            {k: v for k, v in shipped.items() if k != "nominal"}:
        raise SystemExit("%s: rewriting [nominal] joint_positions changed more than the arm" % src)
    robot = run_dir / "robot.toml"
    robot.write_text(text)
    hal_src = SOURCE / "config" / "hal_sim.toml"
    hal = hal_src.read_text()
    hal = _replace_key(hal, "scene", _toml_value(str(SOURCE / "robots" / "scene.xml")), hal_src, "sim")
    hal = _replace_key(hal, "robot_config", _toml_value(str(robot)), hal_src, "sim")
    written = tomllib.loads(hal)["sim"]
    if written["robot_config"] != str(robot) or written["scene"] != str(SOURCE / "robots" / "scene.xml"):
        raise SystemExit("%s: rewriting [sim] scene and robot_config gave %s" % (hal_src, written))
    hal_path = run_dir / "hal_sim.toml"
    hal_path.write_text(hal)
    return {"${QM_SOURCE_DIR}/config/robot.toml": str(robot),
            "${QM_SOURCE_DIR}/config/hal_sim.toml": str(hal_path)}


def derive_run_launch(scn, mode, run_dir, observer=True):
    """The shipped sim_wbc_<mode>_lockstep launch with the scenario's settings: the HAL gets
    --duration, --friction, --disturbances and --stats; the controllers get configs whose mu is
    the scenario's controller_mu (copies in run_dir, only when it differs from config/).
    observer: in mode ci, also run qm_admittance, whose PROXY the ci WBC ignores, to record the
    commanded force tau_d of eq. (4) (the same function of the same state the ci WBC uses)."""
    from qmtools.stack import LAUNCH_DIR, write_launch
    s = scn["scenario"]
    state = s.get("state", "estimator")
    if state not in ("estimator", "truth"):
        raise SystemExit("[scenario] state must be \"estimator\" or \"truth\", not %r" % state)
    # Absolute, because the config copies name each other and are read from other directories.
    run_dir = Path(run_dir).resolve()
    launch = tomllib.loads((LAUNCH_DIR / ("sim_wbc_%s_lockstep.toml" % mode)).read_text())
    if mode == "ci" and observer:
        ours = tomllib.loads((LAUNCH_DIR / "sim_wbc_ours_lockstep.toml").read_text())
        adm = [p for p in ours["process"] if p["name"] == "admittance"][0]
        idx = [p["name"] for p in launch["process"]].index("wbc")
        launch["process"].insert(idx, adm)
    mu = float(s["controller_mu"])
    subst = {}
    for cfg, section in (("wbc.toml", "wbc"), ("admittance.toml", "admittance")):
        shipped = tomllib.loads((SOURCE / "config" / cfg).read_text())[section]["mu"]
        if abs(shipped - mu) > 1e-12:
            subst["${QM_SOURCE_DIR}/config/" + cfg] = str(_config_with_mu(SOURCE / "config" / cfg, run_dir / cfg, section, mu))
    arm = scn.get("target", {}).get("arm_joint_positions")
    if arm is not None:
        subst.update(_robot_config_with_arm(arm, run_dir))
    dist = write_disturbances(scn, run_dir / "disturbances.toml")
    names = [p["name"] for p in launch["process"]]
    if state == "truth" and "estimator" not in names:
        raise SystemExit("state = \"truth\": the launch file has no process named 'estimator' (%s)" % names)
    for p in launch["process"]:
        p["args"] = [subst.get(a, a) for a in p.get("args", [])]
        if p["name"] == "estimator" and state == "truth":
            p["args"].append("--truth")
        if p["name"] == "hal":
            p["args"] += ["--duration", repr(float(s["duration"])), "--friction", repr(float(s["floor_friction"])),
                          "--disturbances", str(dist), "--stats", str(run_dir / "hal_stats.json")]
    return write_launch(launch, run_dir / "launch.toml")


def run(scn, mode, run_dir, port, observer=True):
    """Runs one mode; returns a dict with the log path, wall time and the HAL's loop figures."""
    from qmtools.stack import Run
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    launch = derive_run_launch(scn, mode, run_dir, observer)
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
