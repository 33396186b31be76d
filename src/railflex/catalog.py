"""Robots railflex knows by name: the bundled rail arms and example-robot-data's serial arms."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from railflex.exceptions import RobotLoadError
from railflex.resources import bundled_file, robot_data_share_dir


@dataclass(frozen=True)
class CatalogEntry:
    """A robot by name.

    Attributes:
        urdf: Path relative to example-robot-data's ``robots`` folder, or a bundled file name.
        bundled: True for railflex's own URDFs.
        tool: Default tool frame; None picks the last frame of the serial chain.
        locked_joints: Joints held at zero (grippers), removed from the model.
    """

    urdf: str
    bundled: bool = False
    tool: str | None = None
    locked_joints: tuple[str, ...] = field(default_factory=tuple)


# Left out: the humanoids, quadrupeds and hands, which are not serial arms.
CATALOG: dict[str, CatalogEntry] = {
    "rail_arm": CatalogEntry("rail_arm.urdf", bundled=True, tool="tool"),
    "rail_arm_paper": CatalogEntry("rail_arm_paper.urdf", bundled=True, tool="tool"),
    "ur3": CatalogEntry("ur_description/urdf/ur3_robot.urdf", tool="tool0"),
    "ur5": CatalogEntry("ur_description/urdf/ur5_robot.urdf", tool="tool0"),
    "ur10": CatalogEntry("ur_description/urdf/ur10_robot.urdf", tool="tool0"),
    "ur3_limited": CatalogEntry("ur_description/urdf/ur3_joint_limited_robot.urdf", tool="tool0"),
    "ur5_limited": CatalogEntry("ur_description/urdf/ur5_joint_limited_robot.urdf", tool="tool0"),
    "ur10_limited": CatalogEntry("ur_description/urdf/ur10_joint_limited_robot.urdf", tool="tool0"),
    "ur3_gripper": CatalogEntry("ur_description/urdf/ur3_gripper.urdf"),
    "ur5_gripper": CatalogEntry("ur_description/urdf/ur5_gripper.urdf"),
    "panda": CatalogEntry(
        "panda_description/urdf/panda.urdf",
        tool="panda_hand_tcp",
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
    ),
    "kinova": CatalogEntry("kinova_description/robots/kinova.urdf", tool="j2s6s200_end_effector"),
    "xarm7": CatalogEntry("xarm_description/urdf/xarm7.urdf", tool="link_eef"),
    "z1": CatalogEntry(
        "z1_description/urdf/z1.urdf", tool="gripperStator", locked_joints=("jointGripper",)
    ),
    "so100": CatalogEntry(
        "so_arm_description/urdf/so100.urdf", tool="gripper", locked_joints=("gripper",)
    ),
    "so101": CatalogEntry(
        "so_arm_description/urdf/so101.urdf", tool="gripper_frame_link", locked_joints=("gripper",)
    ),
    "talos_left_arm": CatalogEntry(
        "talos_data/robots/talos_left_arm.urdf", locked_joints=("gripper_left_joint",)
    ),
    "finger_edu": CatalogEntry("finger_edu_description/robots/finger_edu.urdf"),
    "double_pendulum": CatalogEntry("double_pendulum_description/urdf/double_pendulum.urdf"),
}


def robot_names() -> list[str]:
    """Names accepted wherever a robot is asked for."""
    return sorted(CATALOG)


def catalog_urdf_path(name: str) -> tuple[Path, list[Path]]:
    """URDF path and ``package://`` search folders of a catalogue robot.

    Raises:
        RobotLoadError: example-robot-data is not installed (for one of its robots).
    """
    entry = CATALOG[name]
    if entry.bundled:
        path = bundled_file(entry.urdf)
        return path, [path.parent]
    share = robot_data_share_dir()
    if share is None:
        raise RobotLoadError(
            f"robot {name!r} comes from example-robot-data, which is not installed; "
            "run `pip install example-robot-data`"
        )
    return share / "example-robot-data" / "robots" / entry.urdf, [share]
