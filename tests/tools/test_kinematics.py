"""qmtools.kinematics: forward kinematics of robots/aliengo_kinova.urdf. Checked here against
figures that follow from the URDF by hand; ctest experiments_evaluate checks it against SIM_TRUTH."""

import math
import tomllib

import numpy as np
import pytest

from qmtools import kinematics
from qmtools.paths import SOURCE_DIR


@pytest.fixture(scope="module")
def model():
    return kinematics.Kinematics()


def nominal():
    return tomllib.loads((SOURCE_DIR / "config" / "robot.toml").read_text())["nominal"]


def test_the_mass_is_the_sum_of_the_links(model):
    # robot_model's mass matrix has 27.37 kg on x (docs/algorithm.md); the URDF's links sum to it.
    assert model.total_mass == pytest.approx(27.3716, abs=1e-3)
    assert model.root == "base"


def test_a_straight_leg_puts_the_foot_under_its_hip(model):
    # HFE 0.8, KFE -1.6: thigh and calf (0.25 m each) make an isosceles triangle, so the foot is
    # straight below the hip, 2 * 0.25 * cos(0.8) lower (config/robot.toml's comment).
    n = nominal()
    p = model.pose(n["joint_positions"], n["base_position"])
    for foot, hip in zip(kinematics.FEET, ("RF_HAA", "LF_HAA", "RH_HAA", "LH_HAA")):
        f = p.point(foot)
        h = p.joint_frame[hip][0]
        assert f[0] == pytest.approx(h[0], abs=1e-12)
        assert h[2] - f[2] == pytest.approx(0.5 * math.cos(0.8), abs=1e-12)
        assert f[2] == pytest.approx(0.0265, abs=1e-9)  # the foot sphere's centre: its radius above ground


def test_turning_a_joint_moves_only_what_it_carries(model):
    n = nominal()
    q = list(n["joint_positions"])
    a = model.pose(q)
    q[12] += 0.5  # arm joint 1 turns about the vertical: the end-effector keeps its height and radius
    b = model.pose(q)
    base = a.point("j2n6s300_link_base")
    ra, rb = a.point(kinematics.END_EFFECTOR) - base, b.point(kinematics.END_EFFECTOR) - base
    assert ra[2] == pytest.approx(rb[2], abs=1e-12)
    assert math.hypot(*ra[:2]) == pytest.approx(math.hypot(*rb[:2]), abs=1e-12)
    assert math.atan2(rb[1], rb[0]) - math.atan2(ra[1], ra[0]) == pytest.approx(-0.5, abs=1e-9)  # axis points down
    for foot in kinematics.FEET:
        assert np.allclose(a.point(foot), b.point(foot))


def test_a_joint_about_the_vertical_holds_no_weight_and_the_torque_is_the_moment_of_its_subtree(model):
    n = nominal()
    p = model.pose(n["joint_positions"], n["base_position"])
    assert p.gravity_torque("j2n6s300_joint_1") == pytest.approx(0.0, abs=1e-9)
    # Joint 2, against the potential energy: the torque that holds the arm is dV/dq, V = m g z of
    # the centre of mass, by central differences (no use of the moment arithmetic under test).
    j = "j2n6s300_joint_2"
    k = kinematics.HAL_JOINTS.index(j)
    h = 1e-6
    q = list(n["joint_positions"])
    q[k] += h
    up = model.pose(q, n["base_position"]).com[2]
    q[k] -= 2 * h
    down = model.pose(q, n["base_position"]).com[2]
    dV_dq = model.total_mass * 9.81 * (up - down) / (2 * h)
    assert p.gravity_torque(j) == pytest.approx(dV_dq, rel=1e-5, abs=1e-6)
    assert abs(p.gravity_torque(j)) > 1.0  # the arm is not vertical: joint 2 carries weight


def test_a_wrong_number_of_angles_is_an_error_that_says_so(model):
    with pytest.raises(ValueError, match="18 joint angles"):
        model.pose([0.0] * 17)
    assert model.out_of_limits([0.0] * 18) == ["RF_KFE", "LF_KFE", "RH_KFE", "LH_KFE", "j2n6s300_joint_2",
                                              "j2n6s300_joint_3"]
