"""Metrics of one run, computed from its LCM log alone (SIM_TRUTH for truth).

Time series are indexed by tick (seq); t = seq * 1 ms. Definitions (docs/experiments.md):
  e(t)            response minus target along the scenario's axis (end-effector or trunk x)
  peak            max |e| while the force acts, [t_on, t_off)
  overshoot       max of -sign(peak) * e after t_off, in % of |peak| (0 if it never crosses)
  band            +-band * |peak| around the target
  with sensors    a scenario with a sensor profile (scenario.sensors: biases, noise) does not rest
                  where it started: the target is then where it rests in the second before the
                  push (its mean there), and the band is at least 5 standard deviations of its
                  jitter and wander at rest, from t = 1 s to the push ("rest_jitter_m",
                  rest_window), since no controller settles into a band tighter than its robot's
                  motion at rest; a sample counts as outside only once it
                  is beyond the band by that floor as well (hysteresis), so jitter at the band's
                  edge is not an exit, and the overshoot counts only what passes the target by
                  more than the floor. Ideal sensors: the start pose and no hysteresis, as before.
  on the estimator  a run whose controllers use qm_estimator's state (BASE_STATE from the filter)
                  is judged where the robot believes its hand (or trunk) is: the end-effector of
                  SIM_TRUTH relative to the true trunk, placed on the estimated trunk pose. That
                  is the frame the controllers act in and the only one a robot without external
                  sensing has; what the estimator gets wrong of its own pose is reported beside it
                  ("estimator_*": its error against SIM_TRUTH) together with the response as
                  SIM_TRUTH sees it ("world_final_error_m").
  band exits      inside -> outside transitions of |e| after t_off
  band crossings  transitions either way after t_off
  settling time   from t_off to the last sample outside the band (None: outside at the end)
"""

import math
import sys
import tomllib

import numpy as np

from qmtools.paths import SOURCE_DIR

SOURCE = SOURCE_DIR
ARM = 12  # first arm joint in the HAL's joint order
ARM_COORD = 6  # first arm coordinate of the admittance


def load_series(log_path):
    """Numpy arrays of the channels the metrics and plots use, one row per tick."""
    from qmtools.lcmlog import Decoder, LogReader
    dec = Decoder()
    truth, cmd, proxy, dbg, hb, base = {}, {}, {}, {}, {}, {}
    # seq-keyed channels: (table, the first message of a seq is kept)
    by_seq = {"BASE_STATE": (base, True), "SIM_TRUTH": (truth, False), "JOINT_CMD": (cmd, True),
              "PROXY": (proxy, True), "WBC_DEBUG": (dbg, True)}
    undecodable = {}
    for ev in LogReader(log_path):
        ch = ev.channel
        if ch not in by_seq and ch != "HEARTBEAT":
            continue
        m = dec.decode(ev.data)
        if m is None:  # another build's message type (its fingerprint differs), or a corrupt payload
            undecodable[ch] = undecodable.get(ch, 0) + 1
            continue
        if ch == "HEARTBEAT":
            hb[m.process] = m
        elif by_seq[ch][1]:
            by_seq[ch][0].setdefault(m.seq, m)
        else:
            by_seq[ch][0][m.seq] = m
    for ch, n in sorted(undecodable.items()):
        table = hb if ch == "HEARTBEAT" else by_seq[ch][0]
        if not table:
            raise ValueError("%s: none of its %d %s messages decodes with this build's message types (a log "
                             "written by another version of qm's messages?)" % (log_path, n, ch))
        print("warning: %s: %d %s messages do not decode and are left out" % (log_path, n, ch), file=sys.stderr)
    seqs = sorted(truth)
    # MuJoCo resets the simulation when it becomes unstable (huge accelerations): simulated time
    # starts again from 0 while seq goes on. Everything after such a reset is not the experiment.
    reset_at = None
    for a, b in zip(seqs, seqs[1:]):
        if truth[b].utime <= truth[a].utime:
            reset_at = truth[a].utime * 1e-6
            seqs = [k for k in seqs if k <= a]
            break
    n = len(seqs)
    S = {"n": n, "t": np.array([truth[k].utime * 1e-6 for k in seqs]), "sim_reset_at_s": reset_at,
         "seq": np.array(seqs, dtype=np.int64)}
    S["base_pos"] = np.array([truth[k].base_position for k in seqs]).reshape(n, 3)
    S["base_quat"] = np.array([truth[k].base_orientation_wxyz for k in seqs]).reshape(n, 4)
    S["ee_pos"] = np.array([truth[k].ee_position for k in seqs]).reshape(n, 3)
    S["foot_pos"] = np.array([truth[k].foot_position for k in seqs]).reshape(n, 4, 3)
    S["foot_force"] = np.array([truth[k].foot_force for k in seqs]).reshape(n, 4, 3)
    S["dist_force"] = np.array([truth[k].disturbance_force for k in seqs]).reshape(n, 3)
    S["tau_applied"] = np.array([truth[k].joint_torque for k in seqs]).reshape(n, 18)
    S["qpos"] = np.array([truth[k].qpos for k in seqs]).reshape(n, 25)

    def aligned(src, field, width):
        a = np.full((n, width), np.nan)
        for i, k in enumerate(seqs):
            m = src.get(k)
            if m is not None:
                a[i] = np.asarray(getattr(m, field), dtype=float).reshape(width)
        return a

    S["tau_cmd"] = aligned(cmd, "tau_ff", 18)
    S["cmd_mode"] = np.array([cmd[k].mode if k in cmd else -1 for k in seqs])
    S["has_proxy"] = bool(proxy)
    if proxy:
        for f in ("p", "q", "tau", "tau_d", "lo", "hi"):
            S["proxy_" + f] = aligned(proxy, f, 12)
        S["proxy_sat"] = aligned(proxy, "saturated", 12)
    S["has_dbg"] = bool(dbg)
    if dbg:
        S["stance_wrench"] = aligned(dbg, "stance_wrench", 6)
        S["stance_fz"] = aligned(dbg, "stance_fz", 1)[:, 0]
        S["qp_fail"] = aligned(dbg, "consecutive_failures", 1)[:, 0]
        S["contact"] = aligned(dbg, "contact", 4)
        S["gait"] = aligned(dbg, "gait", 1)[:, 0]
        S["force_cap"] = aligned(dbg, "normal_force_cap", 4)
        S["wbc_foot_force"] = aligned(dbg, "foot_force", 12).reshape(n, 4, 3)
        S["trunk_ref"] = aligned(dbg, "trunk_reference", 6)
        S["trunk_ref_rate"] = aligned(dbg, "trunk_reference_rate", 6)
    S["base_vel"] = np.array([truth[k].base_linear_velocity for k in seqs]).reshape(n, 3)
    S["has_estimate"] = any(m.source == 0 for m in base.values())
    if S["has_estimate"]:
        S["est_pos"] = aligned(base, "position", 3)
        S["est_vel"] = aligned(base, "linear_velocity", 3)
        S["est_quat"] = aligned(base, "orientation_wxyz", 4)
    S["heartbeats"] = hb
    return S


def _tilt_deg(quat):
    """Angle between the trunk's z axis and the world's [deg]."""
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    zz = 1 - 2 * (x * x + y * y)  # R[2,2]
    return np.degrees(np.arccos(np.clip(zz, -1, 1)))


def _f(x, nd=6):
    """JSON-friendly float (None for NaN / None)."""
    if x is None:
        return None
    x = float(x)
    return None if not math.isfinite(x) else round(x, nd)


def rotation_matrices(quat):
    """n x 3 x 3 rotation matrices of n unit quaternions (w, x, y, z)."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)], axis=1)


def believed(S):
    """The end-effector and trunk positions where the robot believes them (module docstring, "on
    the estimator"): (ee, base), n x 3; the truth where a tick has no estimate."""
    base = np.where(np.isfinite(S["est_pos"]), S["est_pos"], S["base_pos"])
    q_est = np.where(np.isfinite(S["est_quat"]), S["est_quat"], S["base_quat"])
    R_true, R_est = rotation_matrices(S["base_quat"]), rotation_matrices(q_est)
    rel = np.einsum("nji,nj->ni", R_true, S["ee_pos"] - S["base_pos"])  # R_true^T (ee - p)
    return base + np.einsum("nij,nj->ni", R_est, rel), base


def yaw(quat, unwrap=False):
    """Heading [rad] of n unit quaternions (w, x, y, z); unwrapped along the series if asked."""
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    h = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.unwrap(h) if unwrap else h


def estimator_error(S, window=None):
    """The estimator's error against SIM_TRUTH over the ticks of `window` (a boolean mask; by
    default from t = 1 s on), empty when the run is not on the estimator. Position (at the end,
    max, and its horizontal and vertical parts), the horizontal drift per 10 s, velocity RMS,
    orientation (the angle of R_true^T R_est, max) and the heading at the end."""
    if not S.get("has_estimate") or S["n"] == 0:
        return {}
    if window is None:
        # From the first second on: the robot lands on its feet at the start, and the estimator
        # measures the legs' velocity for its first second (config/estimator.toml [initial]).
        window = S["t"] >= 1.0
    ok = window & np.all(np.isfinite(S["est_pos"]), axis=1) & np.all(np.isfinite(S["est_quat"]), axis=1)
    if not np.any(ok):
        return {}
    dp = (S["est_pos"] - S["base_pos"])[ok]
    dv = (S["est_vel"] - S["base_vel"])[ok]
    e_xy = np.linalg.norm(dp[:, :2], axis=1)
    t = S["t"][ok]
    dur = float(t[-1] - t[0])
    qt, qe = S["base_quat"][ok], S["est_quat"][ok]
    angle = 2.0 * np.degrees(np.arccos(np.abs(np.sum(qt * qe, axis=1)).clip(0.0, 1.0)))
    dyaw = np.degrees(np.angle(np.exp(1j * (yaw(qe) - yaw(qt)))))
    return {"estimator_position_error_final_m": _f(float(np.linalg.norm(dp[-1]))),
            "estimator_position_error_max_m": _f(float(np.max(np.linalg.norm(dp, axis=1)))),
            "estimator_max_xy_error_m": _f(float(np.max(e_xy))),
            "estimator_max_z_error_m": _f(float(np.max(np.abs(dp[:, 2])))),
            "estimator_xy_drift_per_10s_m": _f((e_xy[-1] - e_xy[0]) / dur * 10) if dur > 0 else None,
            "estimator_velocity_rms_mps": _f(float(np.sqrt(np.mean(np.sum(dv ** 2, axis=1))))),
            "estimator_orientation_error_max_deg": _f(float(np.max(angle)), 4),
            "estimator_yaw_error_final_deg": _f(float(dyaw[-1]), 4)}


def response_metrics(t, e, t_on, t_off, band_frac, noise_floor=0.0):
    """The push response's metrics (module docstring). noise_floor: with sensors, 5 standard
    deviations of the rest jitter; it is the least band, the hysteresis on leaving the band, and
    what a crossing must pass the target by to count as overshoot (0: ideal sensors)."""
    pushed = (t >= t_on) & (t < t_off)
    after = t >= t_off
    i_pk = np.argmax(np.abs(np.where(pushed, e, 0.0)))
    peak = e[i_pk]
    out = {"peak_deviation_m": _f(abs(peak)), "peak_time_s": _f(t[i_pk], 4),
           "pre_push_offset_m": _f(np.max(np.abs(e[(t >= t_on - 0.5) & (t < t_on)])) if np.any((t >= t_on - 0.5) & (t < t_on)) else None)}
    for k in ("overshoot_m", "overshoot_pct", "band_m", "band_exits", "band_crossings", "final_error_m",
              "max_error_after_release_m", "settling_time_s"):
        out[k] = None  # stays None when the run ended (or diverged) before the release
    if abs(peak) <= 0 or not np.any(after):
        return out
    s = math.copysign(1.0, peak)
    ea = e[after]
    ta = t[after]
    # Noisy sensors: a crossing within the rest jitter's floor is the robot's motion at rest, not
    # an overshoot; only what passes the target by more counts.
    out["overshoot_m"] = _f(max(0.0, float(np.max(-s * ea)) - noise_floor))
    out["overshoot_pct"] = _f(100.0 * out["overshoot_m"] / abs(peak), 3)
    band = max(band_frac * abs(peak), noise_floor)
    out["band_m"] = _f(band)
    inside = np.abs(ea) <= band
    if noise_floor > 0:
        # Noisy sensors: the response is outside only once beyond the band by the rest jitter's
        # floor too (hysteresis), so jitter at the band's edge is not an exit.
        far = np.abs(ea) > band + noise_floor
        state = bool(inside[0])
        for i in range(inside.size):
            state = True if inside[i] else (False if far[i] else state)
            inside[i] = state
    trans = np.diff(inside.astype(int))
    out["band_exits"] = int(np.sum(trans == -1))
    out["band_crossings"] = int(np.sum(trans != 0))
    out["final_error_m"] = _f(ea[-1])
    out["max_error_after_release_m"] = _f(np.max(np.abs(ea)))
    if inside[-1]:
        outside = np.nonzero(~inside)[0]
        out["settling_time_s"] = _f((ta[outside[-1] + 1] - t_off) if outside.size else 0.0, 4)
    else:
        out["settling_time_s"] = None
    return out


def rest_window(t, t_on):
    """The ticks of the rest before a push at t_on that judge its noise: from t = 1 s (the landing
    and the estimator's first second are over, config/estimator.toml [initial]) to the push, at
    least the last second. The estimate of a robot's position wanders (a random walk, the
    accelerometer's and the feet's), so its spread grows with the time it is watched: the judged
    time after a release is 5 s, and one second of rest showed a third of the wander that the
    estimate had over the 2 s before a push (13 against 34 um, randomized case 42 of seed 2024)."""
    return (t >= min(1.0, t_on - 1.0)) & (t < t_on)


def judged_response(scn, S):
    """The response a run is judged by (module docstring): a dict with t, the error e along the
    push's direction (or the scenario's axis) in metres, its target, the push window t_on/t_off,
    the rest jitter and noise floor (sensors), and world, the response as SIM_TRUTH sees it."""
    s = scn["scenario"]
    axis = int(s.get("axis", 0))
    pushes = scn.get("disturbance") or []
    d0 = pushes[0] if pushes else None
    t_on, t_off = (float(d0["start"]), float(d0["start"]) + float(d0["duration"])) if d0 else (math.inf, math.inf)
    t = S["t"]
    nominal = tomllib.loads((SOURCE / "config" / "robot.toml").read_text())["nominal"]
    # The response along one world axis, or along a unit direction (scenario.direction: a push
    # from any direction is judged along itself, qmtools.experiments.evaluate).
    direction = np.zeros(3)
    if "direction" in s:
        direction = np.asarray(s["direction"], dtype=float)
        direction = direction / np.linalg.norm(direction)
    else:
        direction[axis] = 1.0
    ee, base = (S["ee_pos"], S["base_pos"]) if not S.get("has_estimate") else believed(S)
    if s["response"] == "ee":
        # The nominal pose is the start pose: the first sample's end-effector is the target.
        target = float(ee[0] @ direction)
        x = ee @ direction
        world = (S["ee_pos"] - S["ee_pos"][0]) @ direction
    else:
        target = float(np.asarray(nominal["base_position"], dtype=float) @ direction)
        x = base @ direction
        world = S["base_pos"] @ direction - target
    e = x - target
    noise_floor, jitter = 0.0, None
    rest = (t >= t_on - 1.0) & (t < t_on)
    if s.get("sensors") and d0 and np.count_nonzero(rest) > 1:
        # Sensors as a robot has them: judged from where the robot rests (the second before the
        # push), against the jitter and wander of its rest (module docstring, "with sensors").
        target += float(np.mean(e[rest]))
        e = x - target
        jitter = float(np.std(e[rest_window(t, t_on)]))
        noise_floor = 5.0 * jitter
    return {"t": t, "e": e, "target": target, "t_on": t_on, "t_off": t_off, "pushed": d0 is not None,
            "jitter": jitter, "noise_floor": noise_floor, "world": world}


def compute(scn, S, mode, arm_limit=None):
    """All metrics of one run as a flat-ish dict."""
    s = scn["scenario"]
    mcfg = scn.get("metrics", {})
    t = S["t"]
    if arm_limit is None:
        arm_limit = s_limit if (s_limit := scn["scenario"].get("arm_torque_limit")) is not None else \
            tomllib.loads((SOURCE / "config" / "wbc.toml").read_text())["limits"]["arm_torque_limit"]
    r = judged_response(scn, S)
    e, target, t_on, t_off = r["e"], r["target"], r["t_on"], r["t_off"]
    noise_floor, jitter, world = r["noise_floor"], r["jitter"], r["world"]
    M = {"mode": mode, "ticks": int(S["n"]), "simulated_s": _f(t[-1] if S["n"] else 0, 4),
         "response": s["response"], "target_m": _f(target), "rest_jitter_m": _f(jitter) if jitter is not None else None}
    M.update(estimator_error(S))
    if S.get("has_estimate") and S["n"]:
        M["world_final_error_m"] = _f(float(world[-1]))
    if r["pushed"]:
        M.update(response_metrics(t, e, t_on, t_off, float(mcfg.get("band", 0.02)), noise_floor))

    # Fell: trunk height or tilt out of range, or the run stopped early / the HAL went to damping.
    hmin, hmax = mcfg.get("fall_height", [0.2, 0.6])
    tilt = _tilt_deg(S["base_quat"])
    z = S["base_pos"][:, 2]
    bad = (z < hmin) | (z > hmax) | (tilt > float(mcfg.get("fall_tilt_deg", 30)))
    expected = int(round(float(s["duration"]) * 1000)) + 1
    M["min_trunk_height_m"] = _f(np.min(z))
    M["max_tilt_deg"] = _f(np.max(tilt), 3)
    M["ran_to_end"] = bool(S["n"] >= expected)
    M["damping_ticks"] = int(np.sum(S["cmd_mode"] == 1))
    M["diverged"] = S.get("sim_reset_at_s") is not None  # the physics blew up and MuJoCo reset it
    M["diverged_at_s"] = _f(S.get("sim_reset_at_s"), 4)
    M["fell"] = bool(np.any(bad) or not M["ran_to_end"])
    M["fell_time_s"] = _f(t[np.argmax(bad)], 4) if np.any(bad) else None

    # Arm torques: applied (SIM_TRUTH) and commanded by the WBC (JOINT_CMD), against the limit.
    joints = []
    over = np.zeros(len(t), dtype=bool)  # any arm joint over its limit, per tick
    for i in range(6):
        lim = float(arm_limit[i])
        ap = np.abs(S["tau_applied"][:, ARM + i])
        cm = np.abs(S["tau_cmd"][:, ARM + i])
        over_i = ap > lim + 1e-6
        over |= over_i
        j = {"joint": i + 1, "limit_Nm": lim, "max_applied_Nm": _f(np.max(ap), 4),
             "max_wbc_cmd_Nm": _f(np.nanmax(cm), 4),
             "saturated_s": _f(np.sum(ap >= 0.999 * lim) * 1e-3, 4),
             "over_limit_ticks": int(np.sum(over_i))}
        if S["has_proxy"]:
            j["max_commanded_tau_d_Nm"] = _f(np.nanmax(np.abs(S["proxy_tau_d"][:, ARM_COORD + i])), 4)
            # PROXY k is tracked by the command of tick k, which acts during the step after state
            # k: SIM_TRUTH k + 1 reports the torque it applied. The flag should be set exactly on
            # the ticks whose applied torque is at the limit (within 1 %).
            # Lockstep with no command delay (the experiments); a gap in the seqs is no next tick.
            sat = np.nan_to_num(S["proxy_sat"][:, ARM_COORD + i]) != 0
            at_limit = np.zeros(len(t), dtype=bool)
            at_limit[:-1] = (ap[1:] >= 0.99 * lim) & (np.diff(S["seq"]) == 1)
            j["proxy_saturated_ticks"] = int(np.sum(sat))
            j["at_limit_ticks"] = int(np.sum(at_limit))
            j["saturated_but_not_at_limit_ticks"] = int(np.sum(sat & ~at_limit))
            j["at_limit_but_not_saturated_ticks"] = int(np.sum(at_limit & ~sat))
        joints.append(j)
    M["arm_joints"] = joints
    M["first_arm_over_limit_s"] = _f(t[np.argmax(over)], 4) if np.any(over) else None
    M["arm_within_limits"] = all(j["over_limit_ticks"] == 0 for j in joints)

    # Proxy-to-actual separation (mode ours: the proxy is what the WBC tracks).
    if mode == "ours" and S["has_proxy"]:
        sep = np.abs(S["proxy_p"] - S["proxy_q"])
        M["max_proxy_separation_trunk_x_m"] = _f(np.nanmax(sep[:, 0]))
        M["max_proxy_separation_arm_rad"] = _f(np.nanmax(sep[:, ARM_COORD:]))
        M["max_proxy_separation_arm_joint"] = int(np.nanargmax(np.nanmax(sep[:, ARM_COORD:], axis=0)) + 1)
    else:
        M["max_proxy_separation_trunk_x_m"] = M["max_proxy_separation_arm_rad"] = None

    # Trunk force: the WBC's stance force on the trunk along x against the friction bound mu f_z,
    # and what the ground really gave (SIM_TRUTH foot forces). From 0.5 s before the push on: the
    # first ticks of a run, while the robot settles onto its feet and the WBC takes over, carry a
    # start-up transient (|f_x| / f_z = 0.29 in every run) that has nothing to do with the push.
    mu = float(s["controller_mu"])
    win = S["t"] >= (t_on - 0.5 if r["pushed"] else 1.0)
    for k in ("max_stance_fx_N", "friction_bound_at_peak_N", "max_fx_over_bound", "at_friction_bound_s",
              "max_ground_fx_N", "max_ground_fx_over_fz"):
        M[k] = None  # stays None when the run ended before the push
    if S["has_dbg"] and np.any(np.isfinite(np.where(win, S["stance_wrench"][:, 0], np.nan))):
        fx = np.where(win, S["stance_wrench"][:, 0], np.nan)
        fz = S["stance_fz"]
        bound = mu * fz
        ratio = np.abs(fx) / np.maximum(bound, 1e-9)
        M["max_stance_fx_N"] = _f(np.nanmax(np.abs(fx)), 3)
        M["friction_bound_at_peak_N"] = _f(bound[np.nanargmax(np.abs(fx))], 3)
        M["max_fx_over_bound"] = _f(np.nanmax(ratio), 4)
        M["at_friction_bound_s"] = _f(np.sum(ratio >= 0.99) * 1e-3, 4)
    if np.any(win):
        gx = S["foot_force"][win, :, 0].sum(axis=1)
        gz = S["foot_force"][win, :, 2].sum(axis=1)
        M["max_ground_fx_N"] = _f(np.max(np.abs(gx)), 3)
        M["max_ground_fx_over_fz"] = _f(np.max(np.abs(gx) / np.maximum(gz, 1e-9)), 4)

    # Foot slip: horizontal distance of each foot from where it started (standing scenarios; a
    # walking robot's slip is per stance phase, qmtools.experiments.locomotion).
    fp = S["foot_pos"][:, :, :2]
    slip = np.linalg.norm(fp - fp[0], axis=2)
    M["max_foot_slip_m"] = _f(np.max(slip))
    M["final_foot_slip_m"] = _f(np.max(slip[-1]))
    M["slipped"] = bool(np.max(slip) > float(mcfg.get("slip_distance", 0.02)))

    if S["has_dbg"]:
        M["qp_failure_ticks"] = int(np.nansum(S["qp_fail"] > 0))
    return M


def acceptance(scn, M):
    """The push's acceptance for mode ours (the scenario's [acceptance]): criterion -> (passed, value, bound)."""
    a = scn.get("acceptance", {})
    st = M.get("settling_time_s")
    out = {
        "no_fall": (not M["fell"], M["fell"], False),
        "arm_torques_within_limits": (M["arm_within_limits"], max(j["max_applied_Nm"] for j in M["arm_joints"]),
                                      min(j["limit_Nm"] for j in M["arm_joints"])),
        "overshoot_pct": (M.get("overshoot_pct") is not None and M["overshoot_pct"] <= a.get("max_overshoot_pct", 5.0),
                          M.get("overshoot_pct"), a.get("max_overshoot_pct", 5.0)),
        "band_exits": (M.get("band_exits") is not None and M["band_exits"] <= a.get("max_band_exits", 1),
                       M.get("band_exits"), a.get("max_band_exits", 1)),
    }
    if "max_settling_s" in a:  # a bound only where the scenario states one
        out["settling_time_s"] = (st is not None and st <= a["max_settling_s"], st, a["max_settling_s"])
    if "max_final_error_m" in a:  # returned: the run ends back where it rested, within the bound
        fe = M.get("final_error_m")
        out["final_error_m"] = (fe is not None and abs(fe) <= a["max_final_error_m"], fe, a["max_final_error_m"])
    return out
