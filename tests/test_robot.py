"""Loading robots: the catalogue, rails under an arm, a user's own URDF."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from railflex.catalog import CATALOG, robot_names
from railflex.exceptions import ConfigurationError, JointNotFound
from railflex.kinematics import tool_jacobian, tool_pose
from railflex.robot import RailMount, Robot, load_robot

RAIL_UNIT_AXES = {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0], "z": [0.0, 0.0, 1.0]}

TINY_URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-2" iyz="0" izz="1e-2"/>
    </inertial>
    <visual><origin xyz="0.1 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry></visual>
  </link>
  <link name="lower">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <link name="flange"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="lower"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="lower"/><child link="flange"/><origin xyz="0.15 0 0"/>
  </joint>
</robot>
"""


@cache
def robot(name: str | Path, rail: str | None = None) -> Robot:
    """Heavy models loaded once per module."""
    return load_robot(name, rail=rail)


@pytest.fixture
def tiny_urdf(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.urdf"
    path.write_text(TINY_URDF)
    return path


# ---------------------------------------------------------------------------------------------
# The catalogue


def test_catalogue_names() -> None:
    names = robot_names()
    assert names == sorted(CATALOG)
    assert {"rail_arm", "rail_arm_paper", "ur5", "panda", "kinova"} <= set(names)


@pytest.mark.parametrize("name", robot_names())
def test_catalogue_robot_loads(name: str) -> None:
    r = robot(name)
    assert r.name == name
    assert r.urdf_path.is_file()
    assert r.model.existFrame(r.tool_frame)
    assert r.model.frames[r.tool_frame_id].name == r.tool_frame
    if CATALOG[name].tool is not None:
        assert r.tool_frame == CATALOG[name].tool
    assert r.rail is None
    assert len(r.joint_names) == r.model.njoints - 1
    # a serial chain: every joint's parent is the previous one
    assert list(r.model.parents)[1:] == list(range(r.model.njoints - 1))
    pose = tool_pose(r, r.q_from_positions(r.home_positions()))
    assert np.all(np.isfinite(pose.homogeneous))


@pytest.mark.parametrize("name", robot_names())
def test_catalogue_robot_on_rail(name: str) -> None:
    arm, r = robot(name), robot(name, "x")
    assert r.nv == arm.nv + 1
    assert r.nq == arm.nq + 1
    assert r.joint_kind(1) == "prismatic"
    assert r.joint_names[1:] == arm.joint_names
    assert r.joint_names[0] in ("rail", "rail_mount")
    assert r.tool_frame == arm.tool_frame
    assert r.rail == RailMount("x", (0.0, 1.0))
    # the rail at s moves the tool by s along x and nothing else
    rng = np.random.default_rng(5)
    x_arm = np.clip(rng.normal(size=arm.nv), arm.lower_limits, arm.upper_limits)
    s = 0.3
    on_rail = tool_pose(r, r.q_from_positions(np.concatenate([[s], x_arm])))
    alone = tool_pose(arm, arm.q_from_positions(x_arm))
    np.testing.assert_allclose(
        on_rail.translation, alone.translation + np.array([s, 0.0, 0.0]), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(on_rail.rotation, alone.rotation, rtol=0, atol=1e-12)


def _check_geometry(geometry: pin.GeometryModel, model: pin.Model) -> int:
    """Every mesh is a resolved file; every object hangs on a joint of the model."""
    meshes = 0
    for obj in geometry.geometryObjects:
        assert 0 <= obj.parentJoint < model.njoints, obj.name
        if isinstance(obj.geometry, coal.BVHModelBase):
            assert Path(obj.meshPath).is_absolute(), obj.meshPath
            assert Path(obj.meshPath).is_file(), obj.meshPath
            meshes += 1
    return meshes


# Mesh loading dominates the run time (about 0.5 s a robot, 4 s for so101): every robot on a
# rail, and without one the robots that exercise the other code paths (primitives, plain meshes,
# catalogue-locked grippers, continuous joints, renamed duplicate frames).
VISUAL_CASES = [(name, "x") for name in robot_names()] + [
    (name, None) for name in ("rail_arm", "ur5", "panda", "kinova", "so100")
]


@pytest.mark.parametrize(("name", "rail"), VISUAL_CASES)
def test_visual_model_loads(name: str, rail: str | None) -> None:
    r = load_robot(name, rail=rail)  # not the cached one: geometry stays with the robot
    visual = r.visual_model
    assert visual.ngeoms > 0
    meshes = _check_geometry(visual, r.model)
    if not CATALOG[name].bundled and name != "double_pendulum":
        assert meshes > 0  # example-robot-data arms have package:// meshes
    if rail is not None:
        assert "rail_carriage_plate" in [g.name for g in visual.geometryObjects]
    assert r.visual_model is visual  # loaded once


def test_collision_model_loads() -> None:
    r = load_robot("ur5", rail="x")
    assert r.collision_model.ngeoms > 0
    _check_geometry(r.collision_model, r.model)


def test_rail_arm_is_the_spec_chain() -> None:
    r = robot("rail_arm")
    assert r.joint_names == ["rail", "yaw1", "yaw2", "pitch1", "pitch2", "roll", "pitch3"]
    assert r.tool_frame == "tool"
    kinds = [r.joint_kind(j) for j in range(1, r.model.njoints)]
    assert kinds == ["prismatic"] + ["revolute"] * 6
    axes = [r.joint_axis(j) for j in range(1, r.model.njoints)]
    np.testing.assert_allclose(
        axes,
        [[1, 0, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0]],
        rtol=0,
        atol=0,
    )
    paper = robot("rail_arm_paper")
    assert paper.joint_kind(1) == "revolute"
    np.testing.assert_allclose(paper.joint_axis(1), [0.0, 0.0, 1.0], rtol=0, atol=0)


# ---------------------------------------------------------------------------------------------
# Rails


def test_ur5_on_rail_x() -> None:
    r = robot("ur5", "x")
    assert r.nq == 7
    assert r.nv == 7
    assert r.joint_names[0] == "rail"
    assert r.joint_kind(1) == "prismatic"
    np.testing.assert_allclose(r.joint_axis(1), [1.0, 0.0, 0.0], rtol=0, atol=0)
    assert r.joint_names[1:] == robot("ur5").joint_names


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_rail_jacobian_column(axis: str) -> None:
    r = robot("ur5", axis)
    assert r.joint_kind(1) == "prismatic"
    np.testing.assert_allclose(r.joint_axis(1), RAIL_UNIT_AXES[axis], rtol=0, atol=0)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = r.q_from_positions(rng.uniform(r.lower_limits, r.upper_limits))
        column = tool_jacobian(r, q)[:, 0]
        np.testing.assert_allclose(column, RAIL_UNIT_AXES[axis] + [0.0] * 3, rtol=0, atol=1e-15)


@pytest.mark.parametrize("travel", [(0.0, 1.0), (-0.25, 1.5), (2.0, 7.5)])
def test_travel_is_the_rail_limit(travel: tuple[float, float]) -> None:
    r = load_robot("ur5", rail="x", travel_m=travel)
    assert r.rail == RailMount("x", travel)
    np.testing.assert_allclose(
        [r.model.lowerPositionLimit[0], r.model.upperPositionLimit[0]], travel, rtol=0, atol=0
    )
    np.testing.assert_allclose([r.lower_limits[0], r.upper_limits[0]], travel, rtol=0, atol=0)
    r.check_within_limits(np.r_[travel[1], np.zeros(6)])
    with pytest.raises(ConfigurationError, match="'rail'"):
        r.check_within_limits(np.r_[travel[1] + 0.01, np.zeros(6)])


def test_rail_mount_object() -> None:
    r = load_robot("panda", rail=RailMount("z", (-1.0, 0.0)))
    np.testing.assert_allclose(r.joint_axis(1), [0.0, 0.0, 1.0], rtol=0, atol=0)
    np.testing.assert_allclose([r.lower_limits[0], r.upper_limits[0]], [-1.0, 0.0], rtol=0)


def test_rail_under_the_rail_arm_gets_another_name() -> None:
    """rail_arm already has a joint called ``rail``: the added one must not clash."""
    r = robot("rail_arm", "y")
    assert r.joint_names[:2] == ["rail_mount", "rail"]
    np.testing.assert_allclose(r.joint_axis(1), [0.0, 1.0, 0.0], rtol=0, atol=0)
    np.testing.assert_allclose(r.joint_axis(2), [1.0, 0.0, 0.0], rtol=0, atol=0)


# ---------------------------------------------------------------------------------------------
# Joint positions and limits


def test_kinova_positions_round_trip() -> None:
    r = robot("kinova")
    assert r.nq > r.nv  # continuous joints are (cos, sin) in q
    kinds = [r.joint_kind(j) for j in range(1, r.model.njoints)]
    assert "continuous" in kinds
    rng = np.random.default_rng(2)
    for _ in range(20):
        x = rng.uniform(r.lower_limits, r.upper_limits)
        q = r.q_from_positions(x)
        assert q.shape == (r.nq,)
        assert np.all(np.isfinite(q))
        np.testing.assert_allclose(r.positions_from_q(q), x, rtol=0, atol=1e-12)
    # a continuous joint's (cos, sin) pair
    j = kinds.index("continuous") + 1
    x = np.zeros(r.nv)
    x[r.model.idx_vs[j]] = 0.3
    q = r.q_from_positions(x)
    iq = r.model.idx_qs[j]
    np.testing.assert_allclose(q[iq : iq + 2], [np.cos(0.3), np.sin(0.3)], rtol=0, atol=1e-15)


def test_positions_of_wrong_length_or_not_finite() -> None:
    r = robot("kinova")
    with pytest.raises(ConfigurationError, match=f"expected {r.nv} joint positions"):
        r.q_from_positions(np.zeros(r.nq))
    with pytest.raises(ConfigurationError, match="finite"):
        r.q_from_positions(np.r_[np.nan, np.zeros(r.nv - 1)])


def test_home_is_within_limits() -> None:
    r = robot("rail_arm")
    home = r.home_positions()
    np.testing.assert_allclose(home, np.zeros(7), rtol=0, atol=0)
    r.check_within_limits(home)
    shifted = load_robot("ur5", rail="x", travel_m=(0.5, 1.0)).home_positions()
    np.testing.assert_allclose(shifted, np.r_[0.5, np.zeros(6)], rtol=0, atol=0)


def test_joint_id() -> None:
    r = robot("rail_arm")
    assert r.joint_id("pitch1") == 4
    with pytest.raises(JointNotFound, match="pitch1") as info:
        r.joint_id("elbow")
    assert "yaw1" in info.value.valid


# ---------------------------------------------------------------------------------------------
# A user's own URDF


def test_user_urdf_loads(tiny_urdf: Path) -> None:
    r = load_robot(tiny_urdf)
    assert r.name == "tiny"
    assert r.urdf_path == tiny_urdf
    assert r.joint_names == ["shoulder", "elbow"]
    assert r.tool_frame == r.model.frames[-1].name == "flange"
    pose = tool_pose(r, np.zeros(2))
    np.testing.assert_allclose(pose.translation, [0.35, 0.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose([r.lower_limits, r.upper_limits], [[-2, -1], [2, 1]], rtol=0)
    assert r.visual_model.ngeoms == 1
    # also as a string path, on a rail, with an explicit tool
    on_rail = load_robot(str(tiny_urdf), rail="x", tool="lower")
    assert on_rail.joint_names == ["rail", "shoulder", "elbow"]
    assert on_rail.tool_frame == "lower"
    assert on_rail.visual_model.ngeoms == 2  # the carriage plate and the cylinder


def test_user_urdf_side_branch_is_held(tmp_path: Path) -> None:
    """A side branch (a finger) off the chain is removed and reported as locked."""
    text = TINY_URDF.replace(
        "</robot>",
        """  <link name="finger"/>
  <joint name="finger_joint" type="prismatic">
    <parent link="upper"/><child link="finger"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/>
  </joint>
</robot>""",
    )
    path = tmp_path / "branch.urdf"
    path.write_text(text)
    r = load_robot(path)
    assert r.joint_names == ["shoulder", "elbow"]
    assert r.locked_joints == ("finger_joint",)
    assert r.tool_frame == "flange"


def test_user_urdf_without_tool_like_name_uses_deepest_frame(tmp_path: Path) -> None:
    path = tmp_path / "plain.urdf"
    path.write_text(TINY_URDF.replace("flange", "end_link"))
    assert load_robot(path).tool_frame == "end_link"
