"""Pictures of the robot at key moments of each run, replayed from the log's SIM_TRUTH qpos by
qm_render (headless OSMesa): before the push, at peak deviation, after settling. Writes
render_<mode>_<moment>.png and one side-by-side panel render_panel.png."""

import math
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from qmtools.paths import SOURCE_DIR

SOURCE = SOURCE_DIR
IN_VIEW_M = 2.0  # trunk within this distance of where it started: in the fixed camera's picture


def read_ppm(path):
    data = Path(path).read_bytes()
    parts = data.split(b"\n", 3)
    assert parts[0] == b"P6", path
    w, h = map(int, parts[1].split())
    return np.frombuffer(parts[3], dtype=np.uint8)[: w * h * 3].reshape(h, w, 3)


def moments(scn, S, M):
    """(name, time) of the three key moments of a run."""
    t_end = float(S["t"][-1])
    if not scn.get("disturbance"):
        # Walking without a push: mid-swing of RF and LH (cycle phase 0.8) a second into the
        # trot and in its middle, and the end.
        from qmtools.experiments import locomotion
        win = locomotion.trot_window(scn, t_end)
        if win is None:
            return [("start", 0.0), ("middle", t_end / 2), ("end", t_end)]
        t0, t1, period = win
        mid_cycle = t0 + period * math.floor((t1 - t0) / 2 / period)
        return [("swing", min(t_end, t0 + 2 * period + 0.8 * period)), ("middle", min(t_end, mid_cycle + 0.8 * period)),
                ("end", t_end)]
    d0 = scn["disturbance"][0]
    t_on, t_off = float(d0["start"]), float(d0["start"]) + float(d0["duration"])
    peak = M.get("peak_time_s") or (t_on + t_off) / 2
    st = M.get("settling_time_s")
    after = min(t_end, t_off + (st if st is not None else 3.0) + 0.5)
    if M.get("fell") and M.get("fell_time_s") is not None:
        after = min(t_end, float(M["fell_time_s"]) + 0.5)
    # A robot that fell may then be thrown out of the fixed camera's view (a diverging simulation
    # moves it by kilometres): show the last moment it is still near where it stood.
    moved = S["base_pos"] - S["base_pos"][0]
    in_view = np.nonzero((np.linalg.norm(moved, axis=1) < IN_VIEW_M))[0]  # NaN compares False: out of view
    if in_view.size:
        after = max(float(peak), min(after, float(S["t"][in_view[-1]])))
    return [("before", max(0.0, t_on - 0.5)), ("peak", peak), ("after", after)]


def render_runs(scn, series, metrics, out, build_dir):
    exe = Path(build_dir) / "bin" / "qm_render"
    if not exe.exists():
        print("[render] %s not built (needs libosmesa6-dev): no renders" % exe)
        return []
    body = scn["disturbance"][0]["body"] if scn.get("disturbance") else "base"
    out = Path(out)
    shots, panel = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        lines = []
        for mode, S in series.items():
            for name, t in moments(scn, S, metrics[mode]):
                i = int(np.argmin(np.abs(S["t"] - t)))
                f = S["dist_force"][i]
                tag = "%s_%s" % (mode, name)
                extra = (" %s %.6g %.6g %.6g" % (body, f[0], f[1], f[2])) if np.any(f != 0) else ""
                lines.append(tag + " " + " ".join("%.9g" % v for v in S["qpos"][i]) + extra)
                panel.setdefault(mode, []).append((name, float(S["t"][i]), tag))
        poses = Path(tmp) / "poses.txt"
        poses.write_text("\n".join(lines) + "\n")
        r = subprocess.run([str(exe), "--model", str(SOURCE / "robots" / "scene.xml"), "--poses", str(poses),
                            "--out-dir", tmp], capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            raise RuntimeError("qm_render failed (%d): %s" % (r.returncode, r.stderr[-1000:]))
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        images = {}
        for mode in panel:
            for name, t, tag in panel[mode]:
                img = read_ppm(Path(tmp) / (tag + ".ppm"))
                images[tag] = img
                p = out / ("render_%s.png" % tag)
                plt.imsave(p, img)
                shots.append(p)
    modes = list(panel)
    fig, axs = plt.subplots(len(modes), 3, figsize=(12, 3.3 * len(modes)), squeeze=False)
    for r_, mode in enumerate(modes):
        for c, (name, t, tag) in enumerate(panel[mode]):
            ax = axs[r_, c]
            ax.imshow(images[tag])
            ax.set_axis_off()
            ax.set_title("%s — %s (t = %.2f s)" % ("cI" if mode == "ci" else mode, name, t), fontsize=9)
    fig.suptitle("%s (arrow: the applied disturbance)" % scn["scenario"].get("description", ""), fontsize=9)
    fig.tight_layout()
    p = out / "render_panel.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    shots.append(p)
    return shots
