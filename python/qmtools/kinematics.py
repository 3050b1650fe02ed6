"""Forward kinematics of robots/aliengo_kinova.urdf in numpy, for the tools.

The controllers have their own model (robot_model/); this is the small part of it the Python
tools need to reason about a pose before they run it: where the centre of mass, the feet and the
end-effector are, and what gravity asks of each joint. It reads the URDF itself, so it follows
the robot file, and ctest `experiments_evaluate` checks it against SIM_TRUTH of a run.

    model = Kinematics()                       # robots/aliengo_kinova.urdf
    pose = model.pose(joint_positions)         # 18 angles, HAL order (config/robot.toml)
    pose.com, pose.point("j2n6s300_end_effector"), pose.gravity_torque("j2n6s300_joint_2")
"""

import math
import xml.etree.ElementTree as ET

import numpy as np

from qmtools.paths import SOURCE_DIR

URDF = SOURCE_DIR / "robots" / "aliengo_kinova.urdf"
GRAVITY = 9.81
# The HAL's joint order (config/robot.toml, robots/README.md): legs RF, LF, RH, LH (HAA, HFE,
# KFE), then the arm's joints 1..6.
HAL_JOINTS = tuple("%s_%s" % (leg, j) for leg in ("RF", "LF", "RH", "LH") for j in ("HAA", "HFE", "KFE")) + tuple(
    "j2n6s300_joint_%d" % i for i in range(1, 7))
FEET = ("RF_FOOT", "LF_FOOT", "RH_FOOT", "LH_FOOT")
END_EFFECTOR = "j2n6s300_end_effector"


def _vector(text, default="0 0 0"):
    return np.array([float(v) for v in (text or default).split()])


def rotation_rpy(rpy):
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotation_axis_angle(axis, angle):
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _origin(element):
    o = element.find("origin") if element is not None else None
    if o is None:
        return np.zeros(3), np.eye(3)
    return _vector(o.get("xyz")), rotation_rpy(_vector(o.get("rpy")))


class Kinematics:
    """The URDF's tree: per link its mass and centre of mass, per joint its origin, axis, limits."""

    def __init__(self, path=URDF):
        root = ET.parse(path).getroot()
        self.links = {}
        for link in root.findall("link"):
            inertial = link.find("inertial")
            if inertial is None:
                self.links[link.get("name")] = (0.0, np.zeros(3))
            else:
                self.links[link.get("name")] = (float(inertial.find("mass").get("value")), _origin(inertial)[0])
        self.joints = {}
        self.children = {}
        for joint in root.findall("joint"):
            parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
            limit = joint.find("limit")
            self.joints[joint.get("name")] = {
                "type": joint.get("type"), "parent": parent, "child": child, "origin": _origin(joint),
                "axis": _vector(joint.find("axis").get("xyz") if joint.find("axis") is not None else None, "1 0 0"),
                "limit": (float(limit.get("lower")), float(limit.get("upper"))) if limit is not None else None,
                "effort": float(limit.get("effort")) if limit is not None else None}
            self.children.setdefault(parent, []).append(joint.get("name"))
        child_links = {j["child"] for j in self.joints.values()}
        roots = [name for name in self.links if name not in child_links]
        if len(roots) != 1:
            raise ValueError("%s: expected one root link, found %s" % (path, roots))
        self.root = roots[0]
        self.total_mass = sum(m for m, _ in self.links.values())

    def pose(self, joint_positions, base_position=(0.0, 0.0, 0.0), base_rotation=None):
        """The robot at `joint_positions` (18 angles, HAL order), its base at `base_position`."""
        if len(joint_positions) != len(HAL_JOINTS):
            raise ValueError("pose needs %d joint angles, got %d" % (len(HAL_JOINTS), len(joint_positions)))
        return Pose(self, dict(zip(HAL_JOINTS, map(float, joint_positions))), np.asarray(base_position, float),
                    np.eye(3) if base_rotation is None else np.asarray(base_rotation, float))

    def out_of_limits(self, joint_positions):
        """The joints of `joint_positions` outside the URDF's limits, as names."""
        return [name for name, q in zip(HAL_JOINTS, joint_positions)
                if self.joints[name]["limit"] and not self.joints[name]["limit"][0] <= q <= self.joints[name]["limit"][1]]


class Pose:
    """Frames of every link and joint at one configuration, in the world."""

    def __init__(self, model, q, base_position, base_rotation):
        self.model = model
        self.link_frame = {model.root: (base_position, base_rotation)}
        self.joint_frame = {}  # name: (position, world axis)
        stack = [model.root]
        while stack:
            link = stack.pop()
            p, R = self.link_frame[link]
            for name in model.children.get(link, []):
                j = model.joints[name]
                xyz, rot = j["origin"]
                pj, Rj = p + R @ xyz, R @ rot
                if j["type"] in ("revolute", "continuous"):
                    self.joint_frame[name] = (pj, Rj @ j["axis"])
                    Rj = Rj @ rotation_axis_angle(j["axis"], q.get(name, 0.0))
                self.link_frame[j["child"]] = (pj, Rj)
                stack.append(j["child"])
        self.link_com = {name: self.link_frame[name][0] + self.link_frame[name][1] @ c
                         for name, (_, c) in model.links.items()}
        total = sum(m for m, _ in model.links.values())
        self.com = sum(model.links[n][0] * c for n, c in self.link_com.items()) / total

    def point(self, link):
        """The origin of `link` in the world."""
        return self.link_frame[link][0]

    def subtree(self, joint):
        """The links that `joint` moves."""
        out, stack = [], [self.model.joints[joint]["child"]]
        while stack:
            link = stack.pop()
            out.append(link)
            stack.extend(self.model.joints[j]["child"] for j in self.model.children.get(link, []))
        return out

    def gravity_torque(self, joint):
        """The torque [N m] joint `joint` must apply to hold its subtree against gravity (world -z)."""
        p, axis = self.joint_frame[joint]
        weight = np.array([0.0, 0.0, -GRAVITY])
        moment = sum(np.cross(self.link_com[n] - p, self.model.links[n][0] * weight) for n in self.subtree(joint))
        return -float(np.dot(moment, axis))
