"""Robot arms from the installed ``example-robot-data`` package, as test cases.

The URDF folder is found from the installed distribution's file list, never from a
hard-coded path.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
import math
from pathlib import Path
from typing import Dict, Optional, Tuple

import numpy as np

from urdfgen import rpy_to_matrix


@functools.lru_cache(maxsize=None)
def robots_dir() -> Path:
    """``.../share/example-robot-data/robots`` of the installed example-robot-data."""
    files = importlib.metadata.files("example-robot-data") or []
    suffix = "example-robot-data/robots/panda_description/urdf/panda.urdf"
    for f in files:
        if str(f).replace("\\", "/").endswith(suffix):
            return Path(f.locate()).resolve().parents[2]
    raise FileNotFoundError("example-robot-data is not installed (no panda.urdf in its files)")


def urdf_path(relative: str) -> Path:
    return robots_dir() / relative


def pose(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = xyz
    return T


@dataclasses.dataclass(frozen=True)
class RobotCase:
    id: str
    urdf: str                        # relative to robots_dir()
    tip_link: str
    base_link: Optional[str] = None
    locked: Tuple[Tuple[str, float], ...] = ()
    base_xyz_rpy: Tuple[Tuple[float, float, float], Tuple[float, float, float]] = ((0, 0, 0), (0, 0, 0))
    tool_xyz_rpy: Tuple[Tuple[float, float, float], Tuple[float, float, float]] = ((0, 0, 0), (0, 0, 0))
    gravity: Tuple[float, float, float] = (0.0, 0.0, -9.81)
    dof: int = 0

    @property
    def path(self) -> Path:
        return urdf_path(self.urdf)

    @property
    def locked_dict(self) -> Dict[str, float]:
        return dict(self.locked)

    @property
    def base_pose(self) -> np.ndarray:
        return pose(*self.base_xyz_rpy)

    @property
    def tool_pose(self) -> np.ndarray:
        return pose(*self.tool_xyz_rpy)


PANDA = "panda_description/urdf/panda.urdf"

CASES = [
    # Franka Panda, fingers locked, tip the hand.
    RobotCase("panda", PANDA, "panda_hand",
              locked=(("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.03)),
              base_xyz_rpy=((0.3, -0.2, 0.75), (0.1, -0.2, 0.7)),
              tool_xyz_rpy=((0.01, -0.02, 0.1034), (0.0, 0.0, -math.pi / 4)),
              dof=7),
    # Panda with the tip on a finger (a locked joint on the path) and joint 3 locked too;
    # non-default gravity.
    RobotCase("panda_finger_j3_locked", PANDA, "panda_leftfinger",
              locked=(("panda_finger_joint1", 0.035), ("panda_finger_joint2", 0.01),
                      ("panda_joint3", 0.4)),
              base_xyz_rpy=((-0.5, 0.4, 0.1), (math.pi, 0.05, -1.2)),
              tool_xyz_rpy=((0.0, 0.01, 0.045), (0.3, 0.2, 0.1)),
              gravity=(0.4, -0.3, -9.7),
              dof=6),
    # UR5: root link is `world`, tip tool0.
    RobotCase("ur5", "ur_description/urdf/ur5_robot.urdf", "tool0",
              base_xyz_rpy=((0.1, 0.2, 0.3), (0.3, 0.4, -0.5)),
              tool_xyz_rpy=((0.02, 0.0, 0.15), (0.0, math.pi / 2, 0.2)),
              gravity=(1.0, 2.0, -9.5),
              dof=6),
    # xArm7.
    RobotCase("xarm7", "xarm_description/urdf/xarm7.urdf", "link_eef",
              base_xyz_rpy=((0.0, 0.5, 1.0), (-0.3, 0.0, 2.0)),
              tool_xyz_rpy=((0.0, 0.0, 0.12), (0.1, -0.1, 0.5)),
              dof=7),
    # Kinova Jaco2: three continuous joints.
    RobotCase("kinova", "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector",
              base_xyz_rpy=((0.2, 0.2, 0.0), (0.0, 0.0, 0.9)),
              tool_xyz_rpy=((0.0, 0.0, 0.05), (0.2, 0.0, 0.0)),
              dof=6),
    # Unitree Z1: gripper joint hangs below the tip and is locked.
    RobotCase("z1", "z1_description/urdf/z1.urdf", "gripperStator",
              locked=(("jointGripper", -0.6),),
              base_xyz_rpy=((0.0, 0.0, 0.5), (0.0, math.pi, 0.0)),
              tool_xyz_rpy=((0.05, 0.0, 0.0), (0.0, 0.0, 0.3)),
              dof=6),
    # Baxter's right arm: base link inside the tree (not the root); the head and the left
    # arm hang from the fixed torso and are ignored; the gripper fingers are locked.
    RobotCase("baxter_right", "baxter_description/urdf/baxter.urdf", "right_hand_link",
              base_link="right_arm_mount",
              locked=(("r_gripper_l_finger_joint", 0.01), ("r_gripper_r_finger_joint", -0.01)),
              base_xyz_rpy=((0.0, -0.3, 1.0), (0.2, 0.0, -0.8)),
              tool_xyz_rpy=((0.0, 0.0, 0.1), (0.0, 0.0, 0.0)),
              dof=7),
]
