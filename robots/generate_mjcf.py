#!/usr/bin/env python3
"""Generate the MuJoCo robot model robots/aliengo_kinova.xml from the URDF.

The URDF (robots/aliengo_kinova.urdf) is the single source of truth for the robot's physics;
the nominal standing configuration (the MJCF keyframe "stand") comes from config/robot.toml.
The output is meant to be <include>d by a scene (robots/scene.xml).

    python3 robots/generate_mjcf.py            # rewrite robots/aliengo_kinova.xml
    python3 robots/generate_mjcf.py --check    # exit 1 if the checked-in file is stale
    python3 robots/generate_mjcf.py --output F # write somewhere else

Standard library only (Python >= 3.11 for tomllib).
"""

import argparse
import math
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
URDF = HERE / "aliengo_kinova.urdf"
MJCF = HERE / "aliengo_kinova.xml"
CONFIG = REPO / "config" / "robot.toml"

# URDF limits at or beyond this magnitude mean "unlimited" (the HFE joints use +-1e22).
UNLIMITED = 1e21

# Contact bits. The floor (and any environment object) uses contype=1 conaffinity=1 (bit 0).
# Robot geoms: contype=2 (bit 1), conaffinity=1 (bit 0). Two geoms touch when
# (contype_a & conaffinity_b) | (contype_b & conaffinity_a) != 0, so
#   robot-floor: (2&1)|(1&1) = 1 -> contact;   robot-robot: (2&1)|(2&1) = 0 -> no self-collision.
ROBOT_CONTYPE = 2
ROBOT_CONAFFINITY = 1

# Sites: (site name, URDF link carrying it). Placed at the link origin, identity orientation.
SITES = [
    ("imu", "unitree_imu"),
    ("wrist_ft", "wrist_ft_link"),
    ("end_effector", "j2n6s300_end_effector"),
    ("RF_foot", "RF_FOOT"),
    ("LF_foot", "LF_FOOT"),
    ("RH_foot", "RH_FOOT"),
    ("LH_foot", "LH_FOOT"),
]

SENSORS = [
    '<framequat name="imu_quat" objtype="site" objname="imu"/>',
    '<gyro name="imu_gyro" site="imu"/>',
    '<accelerometer name="imu_acc" site="imu"/>',
    '<force name="wrist_force" site="wrist_ft"/>',
    '<torque name="wrist_torque" site="wrist_ft"/>',
]


def num(x):
    """Full-precision, round-trippable text for a float."""
    x = float(x)
    if x == 0.0:
        return "0"  # also folds -0.0
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def nums(xs):
    return " ".join(num(x) for x in xs)


def vec(text, default="0 0 0"):
    return [float(v) for v in (text if text is not None else default).split()]


def rpy_to_quat(rpy):
    """URDF rpy (fixed axes: R = Rz(yaw) Ry(pitch) Rx(roll)) -> quaternion w x y z."""
    r, p, y = rpy
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def rpy_to_mat(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def matmul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def transpose(A):
    return [[A[j][i] for j in range(3)] for i in range(3)]


def jacobi_eig(M):
    """Eigen-decomposition of a symmetric 3x3 matrix: (eigenvalues, V) with M = V diag V^T,
    V a proper rotation. Cyclic Jacobi sweeps until the off-diagonal part is exactly negligible."""
    A = [row[:] for row in M]
    V = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    for _ in range(100):
        off = abs(A[0][1]) + abs(A[0][2]) + abs(A[1][2])
        if off == 0.0:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if A[p][q] == 0.0:
                continue
            theta = (A[q][q] - A[p][p]) / (2.0 * A[p][q])
            t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            J = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
            J[p][p] = c
            J[q][q] = c
            J[p][q] = s
            J[q][p] = -s
            A = matmul(matmul(transpose(J), A), J)
            A[p][q] = A[q][p] = 0.0
            V = matmul(V, J)
    if (V[0][0] * (V[1][1] * V[2][2] - V[1][2] * V[2][1]) - V[0][1] * (V[1][0] * V[2][2] - V[1][2] * V[2][0])
            + V[0][2] * (V[1][0] * V[2][1] - V[1][1] * V[2][0])) < 0.0:
        for i in range(3):
            V[i][2] = -V[i][2]
    return [A[0][0], A[1][1], A[2][2]], V


def mat_to_quat(R):
    """Rotation matrix -> unit quaternion w x y z (w >= 0)."""
    tr = R[0][0] + R[1][1] + R[2][2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2][1] - R[1][2]) / s, (R[0][2] - R[2][0]) / s, (R[1][0] - R[0][1]) / s]
    elif R[0][0] > R[1][1] and R[0][0] > R[2][2]:
        s = 2.0 * math.sqrt(1.0 + R[0][0] - R[1][1] - R[2][2])
        q = [(R[2][1] - R[1][2]) / s, 0.25 * s, (R[0][1] + R[1][0]) / s, (R[0][2] + R[2][0]) / s]
    elif R[1][1] > R[2][2]:
        s = 2.0 * math.sqrt(1.0 + R[1][1] - R[0][0] - R[2][2])
        q = [(R[0][2] - R[2][0]) / s, (R[0][1] + R[1][0]) / s, 0.25 * s, (R[1][2] + R[2][1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2][2] - R[0][0] - R[1][1])
        q = [(R[1][0] - R[0][1]) / s, (R[0][2] + R[2][0]) / s, (R[1][2] + R[2][1]) / s, 0.25 * s]
    if q[0] < 0.0:
        q = [-v for v in q]
    n = math.sqrt(sum(v * v for v in q))
    return [v / n for v in q]


def inertial_line(pos, mass, M):
    """<inertial> for a rigid body: COM pos, mass, inertia tensor M (link frame, about the COM).

    A diagonal tensor is written as diaginertia. Otherwise the principal axes are computed here
    and written as quat + diaginertia: MuJoCo 2.2 would diagonalize a fullinertia itself, but only
    to ~4e-8 kg m^2 for the trunk tensor, while this keeps the tensor exact to ~1e-17."""
    if M[0][1] == 0.0 and M[0][2] == 0.0 and M[1][2] == 0.0:
        return f'<inertial pos="{nums(pos)}" mass="{num(mass)}" diaginertia="{nums([M[0][0], M[1][1], M[2][2]])}"/>'
    vals, V = jacobi_eig(M)
    return (f'<inertial pos="{nums(pos)}" mass="{num(mass)}" quat="{nums(mat_to_quat(V))}"'
            f' diaginertia="{nums(vals)}"/>')


def origin(el):
    o = el.find("origin") if el is not None else None
    if o is None:
        return [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    return vec(o.get("xyz")), vec(o.get("rpy"))


def pose_attrs(xyz, rpy):
    """pos/quat attributes, omitting identity parts."""
    s = ""
    if any(v != 0.0 for v in xyz):
        s += f' pos="{nums(xyz)}"'
    if any(v != 0.0 for v in rpy):
        s += f' quat="{nums(rpy_to_quat(rpy))}"'
    return s


def load_nominal(path):
    with open(path, "rb") as f:
        cfg = tomllib.load(f)
    nom = cfg["nominal"]
    pos = [float(v) for v in nom["base_position"]]
    quat = [float(v) for v in nom["base_orientation_wxyz"]]
    q = [float(v) for v in nom["joint_positions"]]
    if len(pos) != 3 or len(quat) != 4:
        raise SystemExit(f"{path}: base_position needs 3 numbers, base_orientation_wxyz 4")
    return pos, quat, q


class Robot:
    def __init__(self, path):
        root = ET.parse(path).getroot()
        self.name = root.get("name")
        self.materials = {}
        for m in root.findall("material"):
            c = m.find("color")
            if c is not None:
                self.materials[m.get("name")] = vec(c.get("rgba"))
        self.links = {l.get("name"): l for l in root.findall("link")}
        self.joints = root.findall("joint")  # document order
        self.children = {name: [] for name in self.links}
        children = set()
        for j in self.joints:
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
            if parent not in self.links or child not in self.links:
                raise SystemExit(f"joint {j.get('name')}: unknown link {parent} or {child}")
            self.children[parent].append(j)
            children.add(child)
        roots = [n for n in self.links if n not in children]
        if len(roots) != 1:
            raise SystemExit(f"URDF must have exactly one root link, found {roots}")
        self.root = roots[0]

    def actuated(self):
        """Actuated joints in MJCF (depth-first) order; must equal URDF document order."""
        out = []

        def walk(link):
            for j in self.children[link]:
                if j.get("type") in ("revolute", "continuous"):
                    out.append(j)
                elif j.get("type") != "fixed":
                    raise SystemExit(f"joint {j.get('name')}: type {j.get('type')} not supported")
                walk(j.find("child").get("link"))

        walk(self.root)
        doc = [j for j in self.joints if j.get("type") != "fixed"]
        if [j.get("name") for j in out] != [j.get("name") for j in doc]:
            raise SystemExit("URDF document order of the actuated joints differs from the tree order")
        return out


def geom_line(kind, name_idx, link_name, el, rgba):
    xyz, rpy = origin(el)
    g = el.find("geometry")
    shape = list(g)[0]
    if shape.tag == "box":
        size = [v / 2 for v in vec(shape.get("size"))]
        typ = "box"
    elif shape.tag == "cylinder":
        size = [float(shape.get("radius")), float(shape.get("length")) / 2]
        typ = "cylinder"
    elif shape.tag == "sphere":
        size = [float(shape.get("radius"))]
        typ = "sphere"
    else:
        raise SystemExit(f"link {link_name}: geometry {shape.tag} not supported (primitives only)")
    if kind == "collision":
        bits = f' contype="{ROBOT_CONTYPE}" conaffinity="{ROBOT_CONAFFINITY}" group="0"'
    else:
        bits = ' contype="0" conaffinity="0" group="2"'
    col = f' rgba="{nums(rgba)}"' if rgba else ""
    return (f'<geom name="{link_name}_{kind}{name_idx}" type="{typ}" size="{nums(size)}"'
            f'{pose_attrs(xyz, rpy)}{bits}{col}/>')


def generate(urdf_path=URDF, config_path=CONFIG):
    robot = Robot(urdf_path)
    actuated = robot.actuated()
    base_pos, base_quat, q_nom = load_nominal(config_path)
    if len(q_nom) != len(actuated):
        raise SystemExit(f"{config_path}: joint_positions has {len(q_nom)} entries, "
                         f"the URDF {len(actuated)} actuated joints")
    site_of = {}
    for s, l in SITES:
        site_of.setdefault(l, []).append(s)

    out = []
    w = out.append
    w("<!-- GENERATED by robots/generate_mjcf.py from robots/aliengo_kinova.urdf and")
    w("     config/robot.toml [nominal]. Do not edit: edit the sources and rerun the script. -->")
    w(f'<mujoco model="{robot.name}">')
    w('  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>')
    w("")
    w("  <worldbody>")

    def body(link_name, joint, depth):
        ind = "  " * depth
        link = robot.links[link_name]
        if joint is None:
            w(f'{ind}<body name="{link_name}">')
            w(f'{ind}  <freejoint name="root"/>')
        else:
            xyz, rpy = origin(joint)
            w(f'{ind}<body name="{link_name}"{pose_attrs(xyz, rpy)}>')
            if joint.get("type") != "fixed":
                w(f"{ind}  " + joint_line(joint))
        inertial = link.find("inertial")
        mass = float(inertial.find("mass").get("value")) if inertial is not None else 0.0
        if mass > 0.0:
            xyz, rpy = origin(inertial)
            I = inertial.find("inertia")
            t = {k: float(I.get(k, "0")) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
            M = [[t["ixx"], t["ixy"], t["ixz"]], [t["ixy"], t["iyy"], t["iyz"]], [t["ixz"], t["iyz"], t["izz"]]]
            if any(v != 0.0 for v in rpy):  # express the tensor in the link frame
                R = rpy_to_mat(rpy)
                M = matmul(matmul(R, M), transpose(R))
            w(f"{ind}  " + inertial_line(xyz, mass, M))
        else:
            # Explicit zero inertial: without it MuJoCo 2.2 gives a massless body a bogus inertial
            # frame (ipos/iquat = the body's own pos/quat), and xfrc_applied acts at xipos.
            w(f'{ind}  <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>')
        rgba = None
        for v in link.findall("visual"):
            m = v.find("material")
            if m is not None:
                c = m.find("color")
                rgba = vec(c.get("rgba")) if c is not None else robot.materials.get(m.get("name"))
                break
        cols = link.findall("collision")
        for i, c in enumerate(cols):
            w(f"{ind}  " + geom_line("collision", i, link_name, c, rgba))
        if not cols:  # visual-only links get a non-colliding geom
            for i, v in enumerate(link.findall("visual")):
                w(f"{ind}  " + geom_line("visual", i, link_name, v, rgba))
        for s in site_of.get(link_name, []):
            w(f'{ind}  <site name="{s}" size="0.01"/>')
        for j in robot.children[link_name]:
            body(j.find("child").get("link"), j, depth + 1)
        w(f"{ind}</body>")

    def joint_line(j):
        axis = vec(j.find("axis").get("xyz") if j.find("axis") is not None else "1 0 0")
        lim = j.find("limit")
        dyn = j.find("dynamics")
        s = f'<joint name="{j.get("name")}" type="hinge" axis="{nums(axis)}"'
        lo = float(lim.get("lower", "0")) if lim is not None else 0.0
        hi = float(lim.get("upper", "0")) if lim is not None else 0.0
        if j.get("type") == "revolute" and abs(lo) < UNLIMITED and abs(hi) < UNLIMITED:
            s += f' limited="true" range="{nums([lo, hi])}"'
        else:
            s += ' limited="false"'
        damping = float(dyn.get("damping", "0")) if dyn is not None else 0.0
        friction = float(dyn.get("friction", "0")) if dyn is not None else 0.0
        s += f' damping="{num(damping)}" frictionloss="{num(friction)}"/>'
        return s

    body(robot.root, None, 2)
    w("  </worldbody>")
    w("")
    w("  <actuator>")
    for j in actuated:
        effort = float(j.find("limit").get("effort"))
        n = j.get("name")
        w(f'    <motor name="{n}" joint="{n}" gear="1" ctrllimited="true" ctrlrange="{nums([-effort, effort])}"/>')
    w("  </actuator>")
    w("")
    w("  <sensor>")
    for s in SENSORS:
        w("    " + s)
    w("  </sensor>")
    w("")
    w("  <keyframe>")
    w(f'    <key name="stand" qpos="{nums(base_pos + base_quat + q_nom)}"/>')
    w("  </keyframe>")
    w("</mujoco>")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="fail if the checked-in MJCF differs")
    ap.add_argument("--output", type=Path, default=MJCF)
    ap.add_argument("--urdf", type=Path, default=URDF)
    ap.add_argument("--config", type=Path, default=CONFIG)
    args = ap.parse_args()
    text = generate(args.urdf, args.config)
    if args.check:
        current = args.output.read_text() if args.output.exists() else ""
        if current != text:
            print(f"{args.output} is stale: run python3 robots/generate_mjcf.py", file=sys.stderr)
            return 1
        print(f"{args.output} is up to date")
        return 0
    args.output.write_text(text)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
