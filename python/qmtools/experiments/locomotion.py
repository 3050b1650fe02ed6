"""Locomotion metrics of one run (scenarios with [[command]] entries), from its LCM log alone.

Definitions (docs/experiments.md, "Trot"):
  trot window       from the first trot command to the next stand command (or the end)
  reference         the commanded trunk reference of each tick (WBC_DEBUG trunk_reference, the
                    planner's LocomotionOutput::commanded: the pose the velocity commands have
                    carried it to; not the stepping reference a trot's stance follows)
  xy error          |trunk xy (SIM_TRUTH) - reference xy|, max over the trot window
  lateral drift     the part of the xy error across the reference's heading, max
  height error      |trunk z - reference z|, max over the trot window
  roll / pitch      max |roll|, |pitch| of the trunk over the trot window
  velocity error    trunk velocity averaged over one gait cycle (a trot rocks the trunk within
                    the cycle) minus the reference velocity: RMS over the trot window, and at its end
  mean speed        of each velocity command: the cycle-averaged speed along the heading over the
                    last 5 s of the command
  stop time         after a command to stop: until the cycle-averaged speed stays below 0.05 m/s
  yaw rate          of each turning command: the trunk's yaw change over the command minus its
                    first second, per second
  slip per stance   horizontal travel of a stance foot from 20 ms after its touch-down to its
                    lift-off (the first 20 ms are the landing)
  estimator error   BASE_STATE against SIM_TRUTH over the trot window (metrics.estimator_error:
                    position, xy drift per 10 s, velocity RMS, orientation)
"""

import math
import xml.etree.ElementTree as ET

import numpy as np

from qmtools.experiments import metrics
from qmtools.experiments.metrics import _f
from qmtools.paths import SOURCE_DIR

LANDING_S = 0.02
STOPPED_MPS = 0.05


def commands(scn):
    """The [[command]] entries with the values they carry over (tools/operator/README.md)."""
    cur = {"gait": "stand", "period": 0.5, "duty": 0.6, "forward": 0.0, "lateral": 0.0, "yaw_rate": 0.0}
    out = []
    for c in scn.get("command", []):
        cur = dict(cur, **c)
        out.append(dict(cur))
    return out


def trot_window(scn, t_end):
    cmds = commands(scn)
    t0 = next((c["t"] for c in cmds if c["gait"] == "trot"), None)
    if t0 is None:
        return None
    t1 = next((c["t"] for c in cmds if c["t"] > t0 and c["gait"] == "stand"), t_end)
    return float(t0), float(min(t1, t_end)), next(c for c in cmds if c["gait"] == "trot")["period"]


def leg_effort_limits():
    """The legs' actuator limits [N m] from the robot's MJCF (ctrlrange), HAL joint order."""
    root = ET.parse(SOURCE_DIR / "robots" / "aliengo_kinova.xml").getroot()
    out = []
    for m in root.iter("motor"):
        lo, hi = (float(x) for x in m.get("ctrlrange").split())
        out.append(hi)
    return out[:12]


def _roll_pitch_deg(quat):
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    return np.degrees(roll), np.degrees(pitch)


def _cycle_mean(x, ticks):
    """Centred moving average over `ticks` samples (NaN-free input), edges shortened."""
    k = max(1, int(ticks))
    c = np.cumsum(np.insert(x, 0, 0.0, axis=0), axis=0)
    n = len(x)
    i = np.arange(n)
    lo = np.clip(i - k // 2, 0, n)
    hi = np.clip(i + (k - k // 2), 0, n)
    return (c[hi] - c[lo]) / (hi - lo)[:, None] if x.ndim > 1 else (c[hi] - c[lo]) / (hi - lo)


def stance_slip(S, t0, t1):
    """Per stance phase inside [t0, t1): horizontal travel of the foot [m], all feet."""
    if "contact" not in S:
        return np.array([])
    t = S["t"]
    out = []
    for f in range(4):
        c = np.nan_to_num(S["contact"][:, f]) > 0.5
        edges = np.diff(c.astype(int))
        starts = list(np.nonzero(edges == 1)[0] + 1)
        ends = list(np.nonzero(edges == -1)[0] + 1)
        for s in starts:
            e = next((x for x in ends if x > s), None)
            if e is None or t[s] < t0 or t[e - 1] >= t1:
                continue
            a = s + int(LANDING_S * 1000)
            if a >= e:
                continue
            out.append(float(np.linalg.norm(S["foot_pos"][e - 1, f, :2] - S["foot_pos"][a, f, :2])))
    return np.array(out)


def compute(scn, S, M):
    """Adds the locomotion metrics to M (a metrics.compute() result)."""
    t = S["t"]
    win = trot_window(scn, float(t[-1]) if len(t) else 0.0)
    if win is None or not S.get("has_dbg"):
        return M
    t0, t1, period = win
    w = (t >= t0) & (t < t1)
    M["trot_window_s"] = [_f(t0, 3), _f(t1, 3)]
    if not np.any(w):
        return M
    ref = S["trunk_ref"]
    ok = w & np.all(np.isfinite(ref), axis=1)
    pos = S["base_pos"]
    err = pos[:, :2] - ref[:, :2]
    heading = ref[:, 5]
    across = -np.sin(heading) * err[:, 0] + np.cos(heading) * err[:, 1]
    M["max_xy_error_m"] = _f(np.max(np.linalg.norm(err[ok], axis=1)))
    M["final_xy_error_m"] = _f(np.linalg.norm(err[ok][-1]))
    M["max_lateral_drift_m"] = _f(np.max(np.abs(across[ok])))
    M["max_height_error_m"] = _f(np.max(np.abs(pos[ok, 2] - ref[ok, 2])))
    roll, pitch = _roll_pitch_deg(S["base_quat"])
    M["max_roll_deg"] = _f(np.max(np.abs(roll[w])), 3)
    M["max_pitch_deg"] = _f(np.max(np.abs(pitch[w])), 3)
    ticks = period * 1000
    v = _cycle_mean(S["base_vel"][:, :2], ticks)
    verr = v[ok] - S["trunk_ref_rate"][ok, :2]
    M["velocity_error_rms_mps"] = _f(np.sqrt(np.mean(np.sum(verr ** 2, axis=1))))
    M["final_velocity_error_mps"] = _f(np.linalg.norm(verr[-1]))
    yaw = metrics.yaw(S["base_quat"], unwrap=True)
    cmds = commands(scn)
    per_cmd = []
    for i, c in enumerate(cmds):
        start = float(c["t"])
        end = float(cmds[i + 1]["t"]) if i + 1 < len(cmds) else float(t[-1])
        entry = {"t": start, "gait": c["gait"], "forward": c["forward"], "lateral": c["lateral"],
                 "yaw_rate": c["yaw_rate"]}
        if c["gait"] == "trot" and abs(c["forward"]) > 0:
            last = (t >= max(start, end - 5.0)) & (t < end)
            speed = v[last, 0] * np.cos(heading[last]) + v[last, 1] * np.sin(heading[last])
            entry["mean_speed_last_5s_mps"] = _f(np.mean(speed))
            entry["speed_error_pct"] = _f(100 * (np.mean(speed) - c["forward"]) / c["forward"], 2)
        if c["gait"] == "trot" and abs(c["yaw_rate"]) > 0:
            a, b = np.searchsorted(t, start + 1.0), np.searchsorted(t, end) - 1
            if b > a:
                rate = (yaw[b] - yaw[a]) / (t[b] - t[a])
                entry["mean_yaw_rate_radps"] = _f(rate)
                entry["yaw_rate_error_pct"] = _f(100 * (rate - c["yaw_rate"]) / c["yaw_rate"], 2)
        if i > 0 and c["forward"] == 0 and c["lateral"] == 0 and (cmds[i - 1]["forward"] or cmds[i - 1]["lateral"]):
            after = t >= start
            speed = np.linalg.norm(v[after], axis=1)
            moving = np.nonzero(speed >= STOPPED_MPS)[0]
            entry["stop_time_s"] = _f((t[after][moving[-1]] - start) if moving.size else 0.0, 3) \
                if not moving.size or moving[-1] + 1 < speed.size else None
        per_cmd.append(entry)
    M["commands"] = per_cmd
    slip = stance_slip(S, t0, t1)
    M["stance_phases"] = int(slip.size)
    M["max_slip_per_stance_m"] = _f(np.max(slip)) if slip.size else None
    M["median_slip_per_stance_m"] = _f(np.median(slip)) if slip.size else None
    # A walking robot's feet move by design: its slip is per stance phase, not from the start.
    M["max_foot_slip_m"] = M["max_slip_per_stance_m"]
    M["final_foot_slip_m"] = None
    M["slipped"] = bool(slip.size and np.max(slip) > float(scn.get("metrics", {}).get("slip_distance", 0.02)))
    legs = leg_effort_limits()
    tau = np.abs(S["tau_applied"][:, :12])
    M["max_leg_torque_over_limit"] = _f(np.max(tau / np.array(legs)), 4)
    M["leg_torques_within_limits"] = bool(np.all(tau <= np.array(legs) + 1e-6))
    # The estimator's error over the trot window; its rows are printed with the others
    # (experiment.ROWS).
    M.update(metrics.estimator_error(S, w))
    return M


def acceptance(scn, M):
    """The scenario's [acceptance] bounds on the locomotion metrics: criterion -> (passed, value, bound)."""
    a = scn.get("acceptance", {})
    out = {"no_fall": (not M["fell"], M["fell"], False),
           "qp_failures": (M.get("qp_failure_ticks") == 0, M.get("qp_failure_ticks"), 0),
           "torques_within_limits": (M["arm_within_limits"] and M.get("leg_torques_within_limits", True),
                                     M.get("max_leg_torque_over_limit"), 1.0)}

    def bound(key, metric, value=None):
        if key in a:
            v = M.get(metric) if value is None else value
            out[metric] = (v is not None and v <= a[key], v, a[key])

    bound("max_xy_error_m", "max_xy_error_m")
    bound("max_lateral_drift_m", "max_lateral_drift_m")
    bound("max_height_error_m", "max_height_error_m")
    if "max_roll_pitch_deg" in a:
        rp = max(M.get("max_roll_deg") or math.inf, M.get("max_pitch_deg") or math.inf)
        out["max_roll_pitch_deg"] = (rp <= a["max_roll_pitch_deg"], rp, a["max_roll_pitch_deg"])
    for c in M.get("commands", []):
        if "speed_error_pct" in c and "max_speed_error_pct" in a:
            v = abs(c["speed_error_pct"]) if c["speed_error_pct"] is not None else None
            out["speed_error_pct@%gs" % c["t"]] = (v is not None and v <= a["max_speed_error_pct"], v,
                                                   a["max_speed_error_pct"])
        if "yaw_rate_error_pct" in c and "max_yaw_rate_error_pct" in a:
            v = abs(c["yaw_rate_error_pct"]) if c["yaw_rate_error_pct"] is not None else None
            out["yaw_rate_error_pct@%gs" % c["t"]] = (v is not None and v <= a["max_yaw_rate_error_pct"], v,
                                                      a["max_yaw_rate_error_pct"])
        if "stop_time_s" in c and "max_stop_time_s" in a:
            v = c["stop_time_s"]
            out["stop_time_s@%gs" % c["t"]] = (v is not None and v <= a["max_stop_time_s"], v, a["max_stop_time_s"])
    return out


ROWS = [
    ("trot window", "trot_window_s", ""),
    ("max xy error to the reference", "max_xy_error_m", " m"),
    ("max lateral drift", "max_lateral_drift_m", " m"),
    ("max height error", "max_height_error_m", " m"),
    ("max roll / pitch", ("max_roll_deg", "max_pitch_deg"), " °"),
    ("velocity error RMS / final", ("velocity_error_rms_mps", "final_velocity_error_mps"), " m/s"),
    ("stance phases, max / median slip", ("stance_phases", "max_slip_per_stance_m", "median_slip_per_stance_m"), ""),
    ("max leg torque / limit", "max_leg_torque_over_limit", ""),
]


def table_rows(metrics, fmt):
    """Markdown rows of the locomotion metrics for the modes in `metrics` (experiment.table's format)."""
    modes = list(metrics)
    if not any("trot_window_s" in metrics[m] for m in modes):
        return []
    out = []
    for label, key, unit in ROWS:
        vals = []
        for m in modes:
            keys = key if isinstance(key, tuple) else (key,)
            vals.append(" / ".join(fmt(metrics[m].get(k)) for k in keys) + unit)
        out.append("| %s | %s |" % (label, " | ".join(vals)))
    for i, c in enumerate(metrics[modes[0]].get("commands", [])):
        for k, label in (("mean_speed_last_5s_mps", "mean speed, last 5 s"), ("mean_yaw_rate_radps", "mean yaw rate"),
                         ("stop_time_s", "stop time")):
            if k in c:
                vals = [fmt(metrics[m]["commands"][i].get(k)) if len(metrics[m].get("commands", [])) > i else "–"
                        for m in modes]
                out.append("| command at %g s (%s, %g m/s, %g rad/s): %s | %s |" % (
                    c["t"], c["gait"], c["forward"], c["yaw_rate"], label, " | ".join(vals)))
    return out
