"""The figures of an experiment: what the paper's Fig. 4, 5 and 6a-f show, ours against cI, and the
locomotion figures (commanded against actual velocity, the gait diagram)."""

import numpy as np

COLORS = {"ours": "tab:blue", "ci": "tab:red"}
LABELS = {"ours": "ours", "ci": "cI"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _push(ax, scn):
    for d in scn.get("disturbance", []):
        ax.axvspan(d["start"], d["start"] + d["duration"], color="0.85", alpha=0.5, lw=0)


def response(scn, runs, metrics, path):
    """Fig. 4 / 6a: the response along x of both modes (and the proxy of ours) with the target,
    the +-2 % band and the push window."""
    plt = _plt()
    s = scn["scenario"]
    axis = int(s.get("axis", 0))
    fig, ax = plt.subplots(figsize=(8, 4.2))
    _push(ax, scn)
    target = None
    for mode, S in runs.items():
        M = metrics[mode]
        target = M["target_m"]
        x = S["ee_pos"][:, axis] if s["response"] == "ee" else S["base_pos"][:, axis]
        t = S["t"]
        label = "%s (actual)" % LABELS[mode]
        # A robot that fell is drawn until 0.5 s after its first fall condition and marked:
        # what it does on its back (up to the physics blowing up) would set the scale for all.
        t_fell = M.get("fell_time_s")
        if t_fell is not None:
            keep = t <= t_fell + 0.5
            t, x = t[keep], x[keep]
            label = "%s (actual; fell at %.2f s)" % (LABELS[mode], t_fell)
        ax.plot(t, x, color=COLORS[mode], label=label)
        if t_fell is not None and len(t):
            ax.plot(t[-1:], x[-1:], "x", color=COLORS[mode], ms=9, mew=2)
        if mode == "ours" and s["response"] == "trunk" and S["has_proxy"]:
            ax.plot(S["t"], S["proxy_p"][:, axis], color="tab:green", ls=":", lw=1.8, label="ours (proxy)")
    if target is not None:
        ax.axhline(target, color="k", lw=0.8, ls="--", label="target")
        band = metrics.get("ours", next(iter(metrics.values()))).get("band_m")
        if band:
            ax.axhspan(target - band, target + band, color="tab:green", alpha=0.15, label="±2 % band (ours)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("%s %s [m]" % ("end-effector" if s["response"] == "ee" else "trunk", "xyz"[axis]))
    ax.set_title("%s: %s" % (s.get("paper", ""), s.get("description", "")), fontsize=9)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def push_response(scn, runs, metrics, path):
    """One push of any direction, as it is judged (qmtools.experiments.metrics.judged_response):
    top, the error along the push's direction of every mode, with each mode's band, the push
    window and where a run fell; bottom, the trunk's height and tilt, which say how it fell."""
    from qmtools.experiments.metrics import judged_response, _tilt_deg
    plt = _plt()
    s = scn["scenario"]
    fig, (ax, low) = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
    tilt_ax = low.twinx()
    for a in (ax, low):
        _push(a, scn)
    ax.axhline(0.0, color="k", lw=0.8, ls="--")
    for mode, S in runs.items():
        M = metrics[mode]
        r = judged_response(scn, S)
        t, e = r["t"], r["e"]
        keep = np.ones(len(t), dtype=bool)
        label = LABELS[mode]
        t_fell = M.get("fell_time_s")
        if t_fell is not None:  # drawn until 0.5 s after the fall: what follows would set the scale
            keep = t <= t_fell + 0.5
            label = "%s (fell at %.2f s)" % (LABELS[mode], t_fell)
        else:
            ov, ex = M.get("overshoot_pct"), M.get("band_exits")
            label = "%s (overshoot %s, %s band exits)" % (LABELS[mode], "%.1f %%" % ov if ov is not None else "-", ex)
        ax.plot(t[keep], 1e3 * e[keep], color=COLORS[mode], lw=1.2, label=label)
        if t_fell is not None and np.any(keep):
            ax.plot(t[keep][-1:], 1e3 * e[keep][-1:], "x", color=COLORS[mode], ms=9, mew=2)
        band = M.get("band_m")
        if band:
            for v in (band, -band):
                ax.axhline(1e3 * v, color=COLORS[mode], lw=0.7, ls=":")
        low.plot(t[keep], S["base_pos"][keep, 2], color=COLORS[mode], lw=1.0)
        tilt_ax.plot(t[keep], _tilt_deg(S["base_quat"])[keep], color=COLORS[mode], lw=0.8, ls="--")
    ax.set_ylabel("error along the push [mm]")
    ax.set_title(s.get("description", ""), fontsize=9)
    ax.legend(fontsize=8, loc="best")
    low.set_ylabel("trunk z [m] (solid)")
    tilt_ax.set_ylabel("tilt [deg] (dashed)")
    low.set_xlabel("time [s]")
    for a in (ax, low):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def arm_joints(scn, runs, metrics, path, joints=(2, 3)):
    """Fig. 5: joints 2 and 3. Row 1: angle of both modes and the proxy of ours. Rows 2, 3: the
    torques of ours and of cI: commanded tau_d (eq. 4), the WBC's output, the applied torque, the
    limit lines."""
    plt = _plt()
    fig, axs = plt.subplots(3, len(joints), figsize=(11, 8.5), sharex=True)
    for c, j in enumerate(joints):
        k = 12 + j - 1
        ax = axs[0, c]
        _push(ax, scn)
        for mode, S in runs.items():
            ax.plot(S["t"], S["qpos"][:, 7 + 12 + j - 1], color=COLORS[mode], label="%s (actual)" % LABELS[mode])
            if mode == "ours" and S["has_proxy"]:
                ax.plot(S["t"], S["proxy_p"][:, 6 + j - 1], color="tab:green", ls=":", lw=1.8, label="ours (proxy)")
        ax.set_ylabel("joint %d [rad]" % j)
        ax.legend(fontsize=7)
        for r, mode in ((1, "ours"), (2, "ci")):
            ax = axs[r, c]
            _push(ax, scn)
            if mode not in runs:
                continue
            S = runs[mode]
            lim = metrics[mode]["arm_joints"][j - 1]["limit_Nm"]
            if S["has_proxy"]:
                ax.plot(S["t"], S["proxy_tau_d"][:, 6 + j - 1], color="tab:blue", lw=1, label="commanded τ_d (eq. 4)")
            ax.plot(S["t"], S["tau_cmd"][:, k], color="tab:orange", lw=1, label="WBC output (JOINT_CMD)")
            ax.plot(S["t"], S["tau_applied"][:, k], color="tab:red", lw=1, ls="--", label="applied (SIM_TRUTH)")
            for v in (lim, -lim):
                ax.axhline(v, color="tab:green", ls=":", lw=1.5)
            lo = min(-1.6 * lim, np.nanmin(S["tau_cmd"][:, k]) - 2)
            hi = max(1.6 * lim, np.nanmax(S["tau_cmd"][:, k]) + 2)
            ax.set_ylim(max(lo, -6 * lim), min(hi, 6 * lim))
            ax.set_ylabel("%s: τ%d [N·m]" % (LABELS[mode], j))
            ax.legend(fontsize=7, loc="lower left")
    for ax in axs[-1]:
        ax.set_xlabel("time [s]")
    for ax in axs.flat:
        ax.grid(alpha=0.3)
    fig.suptitle("%s — arm joints 2 and 3 (cf. paper Fig. 5); green dotted: ±limit" % scn["scenario"].get("description", ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trunk_force(scn, runs, metrics, path):
    """Fig. 6b, c: the x-component of J_st,b^T F_st (the WBC's stance force on the trunk) against
    the commanded force (tau_d of the trunk x coordinate) and the friction bound +-mu f_z; plus the
    ground's actual horizontal force and the applied disturbance."""
    plt = _plt()
    mu = float(scn["scenario"]["controller_mu"])
    modes = [m for m in ("ours", "ci") if m in runs]
    fig, axs = plt.subplots(len(modes), 1, figsize=(8, 3.2 * len(modes)), sharex=True, squeeze=False)
    for r, mode in enumerate(modes):
        S = runs[mode]
        ax = axs[r, 0]
        _push(ax, scn)
        if S["has_proxy"]:
            ax.plot(S["t"], S["proxy_tau_d"][:, 0], color="tab:blue", lw=1, label="commanded τ_d,x")
        if S["has_dbg"]:
            ax.plot(S["t"], S["stance_wrench"][:, 0], color="tab:orange", lw=1, label="WBC stance force x (J_st,b^T F_st)")
            b = mu * S["stance_fz"]
            ax.plot(S["t"], b, color="tab:green", ls=":", lw=1.5, label="±μ f_z (μ = %.2g)" % mu)
            ax.plot(S["t"], -b, color="tab:green", ls=":", lw=1.5)
        ax.plot(S["t"], S["foot_force"][:, :, 0].sum(axis=1), color="tab:red", lw=0.8, ls="--", label="ground force x (SIM_TRUTH)")
        ax.plot(S["t"], S["dist_force"][:, 0], color="0.4", lw=0.8, label="disturbance x")
        ax.set_ylabel("%s: force x [N]" % LABELS[mode])
        ax.set_ylim(-80, 80)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    axs[-1, 0].set_xlabel("time [s]")
    fig.suptitle("%s — trunk force along x (cf. paper Fig. 6b, c)" % scn["scenario"].get("description", ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def velocity(scn, runs, metrics, path):
    """Commanded (the WBC's trunk reference rate) against actual trunk velocity: forward and
    lateral in the world frame averaged over one gait cycle, and the yaw rate; the push window."""
    from qmtools.experiments import locomotion
    from qmtools.experiments.metrics import yaw as heading
    plt = _plt()
    fig, axs = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    win = None
    for mode, S in runs.items():
        if not S.get("has_dbg"):
            continue
        win = locomotion.trot_window(scn, float(S["t"][-1])) or win
        period = win[2] if win else 0.5
        v = locomotion._cycle_mean(S["base_vel"][:, :2], period * 1000)
        yaw = heading(S["base_quat"], unwrap=True)
        rate = np.gradient(yaw, S["t"])
        rate = locomotion._cycle_mean(rate, period * 1000)
        for r, (y, ref, name) in enumerate(((v[:, 0], S["trunk_ref_rate"][:, 0], "v_x [m/s]"),
                                            (v[:, 1], S["trunk_ref_rate"][:, 1], "v_y [m/s]"),
                                            (rate, S["trunk_ref_rate"][:, 5], "yaw rate [rad/s]"))):
            axs[r].plot(S["t"], y, color=COLORS[mode], lw=1.2, label="%s (actual, cycle mean)" % LABELS[mode])
            if mode == list(runs)[0]:
                axs[r].plot(S["t"], ref, color="k", ls="--", lw=0.9, label="commanded")
            axs[r].set_ylabel(name)
    for ax in axs:
        _push(ax, scn)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axs[-1].set_xlabel("time [s]")
    fig.suptitle("%s — commanded against actual velocity" % scn["scenario"].get("description", ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def gait_diagram(scn, runs, metrics, path, span=3.0):
    """Stance (bars) of each foot from WBC_DEBUG, and each foot's normal force against the gait's
    cap, over `span` seconds from the trot's start (from the push's, if there is one)."""
    from qmtools.experiments import locomotion
    plt = _plt()
    modes = [m for m in runs if runs[m].get("has_dbg")]
    fig, axs = plt.subplots(2, len(modes), figsize=(6 * len(modes), 5.5), squeeze=False)
    feet = ["RF", "LF", "RH", "LH"]
    for c, mode in enumerate(modes):
        S = runs[mode]
        win = locomotion.trot_window(scn, float(S["t"][-1]))
        pushes = scn.get("disturbance", [])
        t0 = float(pushes[0]["start"]) - 0.5 if pushes else (win[0] if win else 0.0)
        sel = (S["t"] >= t0) & (S["t"] < t0 + span)
        t = S["t"][sel]
        ax = axs[0, c]
        for f in range(4):
            st = np.nan_to_num(S["contact"][sel, f]) > 0.5
            ax.fill_between(t, f + 0.1, f + 0.9, where=st, color=COLORS[mode], step="post", lw=0)
        _push(ax, scn)
        ax.set_xlim(t0, t0 + span)
        ax.set_yticks([0.5, 1.5, 2.5, 3.5])
        ax.set_yticklabels(feet)
        ax.set_title("%s: stance (filled)" % LABELS[mode], fontsize=9)
        ax = axs[1, c]
        for f in range(4):
            ln = ax.plot(t, S["wbc_foot_force"][sel, f, 2], lw=1, label="%s f_z" % feet[f])
            ax.plot(t, np.minimum(S["force_cap"][sel, f], 400), lw=0.7, ls=":", color=ln[0].get_color())
        _push(ax, scn)
        ax.set_xlim(t0, t0 + span)
        ax.set_ylim(-10, 400)
        ax.set_ylabel("WBC normal force [N] (dotted: cap)")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=4)
    fig.suptitle("%s — gait diagram" % scn["scenario"].get("description", ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
