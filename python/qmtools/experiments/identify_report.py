#!/usr/bin/env python3
"""The plots of qm_fit's report folder (qm_fit --report DIR; `qm fit ... --report DIR` calls
this): per fitted joint, from DIR/samples_<joint>.csv and DIR/params_<joint>.csv,

  torque_<joint>.png      measured torque against the fitted and the nominal prediction, in time
  residuals_<joint>.png   histogram of the residuals with the Gaussian of their robust scale
  friction_<joint>.png    the friction the data imply (gain * tau + offset - model torque) against
                          velocity, with the fitted curve and its 2-sigma band

    python -m qmtools.experiments.identify_report DIR
"""

import csv
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) if k != "param" else 0 for r in rows]) for k in rows[0]} if rows else {}


def read_params(path):
    with open(path) as f:
        return {r["param"]: (float(r["value"]), float(r["sigma"])) for r in csv.DictReader(f)}


def plot_joint(d, name):
    s = read_csv(d / ("samples_%s.csv" % name))
    p = read_params(d / ("params_%s.csv" % name))
    t = s["t"]
    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.plot(t, s["tau_measured"], ".", ms=1, color="0.6", label="measured")
    ax.plot(t, s["tau_predicted"], ".", ms=1, color="C0", label="fitted model")
    ax.plot(t, s["tau_nominal"], ".", ms=1, color="C3", alpha=0.5, label="nominal model (M, n only)")
    ax.set_xlabel("robot time [s]")
    ax.set_ylabel("torque [N m]")
    ax.set_title("%s: reported torque, measured and predicted" % name)
    ax.legend(markerscale=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(d / ("torque_%s.png" % name), dpi=110)
    plt.close(fig)

    r = s["residual"]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.hist(r, bins=80, density=True, color="C0", alpha=0.7)
    mad = 1.4826 * np.median(np.abs(r - np.median(r)))
    x = np.linspace(r.min(), r.max(), 200)
    if mad > 0:
        ax.plot(x, np.exp(-0.5 * (x / mad) ** 2) / (mad * math.sqrt(2 * math.pi)), "k-", lw=1,
                label="Gaussian, robust sigma %.3g N m" % mad)
        ax.legend()
    ax.set_xlabel("residual [N m]")
    ax.set_title("%s: residuals (rms %.3g N m)" % (name, float(np.sqrt(np.mean(r * r)))))
    fig.tight_layout()
    fig.savefig(d / ("residuals_%s.png" % name), dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(s["qd"], s["friction_measured"], ".", ms=1, color="0.5", label="data: g tau + o - model")
    v = np.linspace(s["qd"].min(), s["qd"].max(), 400)
    fc, sfc = p["coulomb"]
    fv, sfv = p["viscous"]
    f = fc * np.sign(v) + fv * v
    # The band from the two friction parameters' sigmas (taken as independent: their correlation is
    # small on a sweep that covers both directions).
    band = 2 * np.sqrt(sfc ** 2 + (sfv * v) ** 2)
    ax.plot(v, f, "C0-", lw=1.5, label="fitted: %.3f sign(qd) + %.3f qd" % (fc, fv))
    ax.fill_between(v, f - band, f + band, color="C0", alpha=0.3, label="2-sigma band")
    ax.set_xlabel("joint velocity [rad/s]")
    ax.set_ylabel("friction torque [N m]")
    ax.set_title("%s: friction against velocity" % name)
    ax.legend(markerscale=8, fontsize=8)
    fig.tight_layout()
    fig.savefig(d / ("friction_%s.png" % name), dpi=110)
    plt.close(fig)


def plot(report_dir):
    d = Path(report_dir)
    names = sorted(p.stem[len("params_"):] for p in d.glob("params_*.csv"))
    for n in names:
        plot_joint(d, n)
    print("identify_report: plots of %d joints in %s" % (len(names), d), file=sys.stderr)
    return names


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) == 2 else 2)
    plot(sys.argv[1])
