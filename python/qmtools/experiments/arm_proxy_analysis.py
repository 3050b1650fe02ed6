#!/usr/bin/env python3
"""The analysis behind the arm's proxy gains in config/admittance.toml ([gains.arm]).

With tight tracking and tau_f the measured joint torque, the six arm proxies behave like the
linear system (docs/algorithm.md, "Tuning the arm proxy")

    (Mo + I) p'' + (Do + D_imp) p' + (Ko + K_imp) p = J^T F_ext

with K_imp = J^T K_d J and D_imp = J^T D_d J the joint-space stiffness and damping of the
end-effector impedance, J the end-effector Jacobian at the nominal pose. This script builds J
from the URDF (robots/aliengo_kinova.urdf) and the nominal pose (config/robot.toml), prints
K_imp's diagonal, the per-joint critical damping, the coupled system's slowest poles and the
response of the end-effector's x to the scenario's push (50 N along x for 2 s), for the gains in
config/admittance.toml and for the paper's.

    .deps/venv/bin/python -m qmtools.experiments.arm_proxy_analysis

The arm inertia I is the diagonal of the mass matrix at the nominal pose (the [gains.arm] Ms,
which are that diagonal); off-diagonal inertia is neglected, so the figures are a guide for the
choice, not a prediction of the simulation (`./qm experiment ee_push` measures that).
"""

import argparse
import tomllib
import xml.etree.ElementTree as ET

import numpy as np

from qmtools.paths import SOURCE_DIR

SOURCE = SOURCE_DIR
ARM_JOINTS = ["j2n6s300_joint_%d" % i for i in range(1, 7)]
END_EFFECTOR = "j2n6s300_end_effector"


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _axis_angle(axis, angle):
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _floats(text, default="0 0 0"):
    return np.array([float(v) for v in (text or default).split()])


def end_effector_jacobian(urdf, base_position, arm_angles):
    """6x6 world-frame Jacobian (linear; angular) of the end-effector link's origin with
    respect to the arm joints, the trunk level at base_position."""
    root = ET.parse(urdf).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    chain, link = [], END_EFFECTOR
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link].find("parent").get("link")
    rot, pos, axes = np.eye(3), np.asarray(base_position, float), {}
    for j in reversed(chain):
        o = j.find("origin")
        pos = pos + rot @ _floats(o.get("xyz") if o is not None else None)
        rot = rot @ _rpy(*_floats(o.get("rpy") if o is not None else None))
        if j.get("name") in ARM_JOINTS:
            axis = _floats(j.find("axis").get("xyz"))
            axes[j.get("name")] = (pos.copy(), rot @ axis)
            rot = rot @ _axis_angle(axis, arm_angles[ARM_JOINTS.index(j.get("name"))])
    jac = np.zeros((6, 6))
    for i, name in enumerate(ARM_JOINTS):
        origin, axis = axes[name]
        jac[:3, i] = np.cross(axis, pos - origin)
        jac[3:, i] = axis
    return jac


def linear_model(gains, inertia, k_imp, d_imp):
    m = np.diag(np.asarray(gains["Mo"]) + inertia)
    d = np.diag(gains["Do"]) + d_imp
    k = np.diag(gains["Ko"]) + k_imp
    n = len(inertia)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, d)]])
    return a, m


def push_response(a, m, jac, force, t_on=3.0, t_off=5.0, t_end=8.0, dt=1e-3):
    """EE x response to the push, integrated by implicit Euler at the control period."""
    n = jac.shape[1]
    step = np.linalg.inv(np.eye(2 * n) - dt * a)
    b = np.concatenate([np.zeros(n), np.linalg.solve(m, jac.T @ force)])
    x, t, ys = np.zeros(2 * n), np.arange(0.0, t_end, dt), []
    for tk in t:
        x = step @ (x + dt * b * (t_on <= tk < t_off))
        ys.append((jac @ x[:n])[0])
    y = np.array(ys)
    pushed, after = y[(t >= t_on) & (t < t_off)], y[t >= t_off]
    i_peak = np.argmax(np.abs(pushed))
    peak, sign = abs(pushed[i_peak]), np.sign(pushed[i_peak])
    # As qmtools/experiments/metrics.py: the largest excursion past the target against the peak's sign.
    overshoot = max(0.0, float(np.max(-sign * after))) / peak
    outside = np.nonzero(np.abs(after) > 0.02 * peak)[0]
    settle = (outside[-1] + 1) * dt if len(outside) else 0.0
    return peak, 100 * overshoot, settle, len(outside) == len(after) or settle >= t_end - t_off - dt


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--force", type=float, default=50.0, help="push along world x [N]")
    args = ap.parse_args()
    robot = tomllib.loads((SOURCE / "config" / "robot.toml").read_text())["nominal"]
    adm = tomllib.loads((SOURCE / "config" / "admittance.toml").read_text())
    arm = np.array(robot["joint_positions"][12:18])
    jac = end_effector_jacobian(SOURCE / "robots" / "aliengo_kinova.urdf", robot["base_position"], arm)
    k_d = np.diag(adm["impedance"]["stiffness"])
    d_d = np.diag(adm["impedance"]["damping"])
    k_imp, d_imp = jac.T @ k_d @ jac, jac.T @ d_d @ jac
    gains = {k: np.asarray(v, float) for k, v in adm["gains"]["arm"].items()}
    inertia = gains["Ms"]
    np.set_printoptions(precision=3, suppress=True, linewidth=120)
    print("K_imp diagonal [N m/rad]:", np.diag(k_imp))
    print("D_imp diagonal [N m s/rad]:", np.diag(d_imp))
    crit = 2 * np.sqrt((gains["Ko"] + np.diag(k_imp)) * (gains["Mo"] + inertia)) - np.diag(d_imp)
    print("per-joint critical Do for the configured Mo, Ko:", crit)
    force = np.array([args.force, 0, 0, 0, 0, 0])
    paper = dict(gains, Mo=np.full(6, 10.0), Do=np.full(6, 30.0), Ko=np.full(6, 300.0))
    for label, g in (("config/admittance.toml", gains), ("paper (Mo 10, Do 30, Ko 300)", paper)):
        a, m = linear_model(g, inertia, k_imp, d_imp)
        ev = np.linalg.eigvals(a)
        ev = ev[np.argsort(-ev.real)]
        zeta = np.min(-ev.real / np.abs(ev))
        peak, overshoot, settle, unsettled = push_response(a, m, jac, force)
        print("%s: slowest poles %s, min damping ratio %.2f" % (label, np.round(ev[:3], 2), zeta))
        print("   %.0f N push for 2 s: EE x peak %.1f mm, overshoot %.1f %%, 2 %% settling %s"
              % (args.force, 1e3 * peak, overshoot, "> 3 s" if unsettled else "%.2f s" % settle))


if __name__ == "__main__":
    main()
