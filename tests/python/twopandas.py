"""Two Pandas holding a box: the Python twin of the core's ``scenarios::two_pandas_box``.

The shipped ``models/panda.urdf`` (fingers locked at 2 cm, tool frame 10 cm beyond the hand),
bases 1.5 m apart on the world y axis facing each other, a 2 kg box of 0.2 × 0.3 × 0.15 m held
level between the horizontal hands (tool z into the box, tool x up), its centre 0.7 m above
the floor midway between the bases; both arms at the same joint angles, closed by
``DualArm.project``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

import chaindyn

PANDA_URDF = Path(__file__).resolve().parents[2] / "models" / "panda.urdf"
LOCKED = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
Q_ARM = (0.000403, -0.245792, -0.000250, -2.149647, 0.000492, 3.474652, 0.784872)
MASS = 2.0
SIZE = (0.2, 0.3, 0.15)


def homogeneous(R=None, p=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = p
    return T


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def panda(base_y: float, yaw: float, gravity=(0.0, 0.0, -9.81)) -> chaindyn.Arm:
    return chaindyn.Arm.from_urdf(PANDA_URDF, "panda_hand", locked=LOCKED,
                                  base_pose=homogeneous(rot_z(yaw), (0.0, base_y, 0.0)),
                                  tool_pose=homogeneous(p=(0.0, 0.0, 0.1)), gravity=gravity)


def grasps():
    # Columns: tool x, y, z in the object frame.
    g1 = homogeneous(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]), (0.0, -0.15, 0.0))
    g2 = homogeneous(np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]), (0.0, 0.15, 0.0))
    return [g1, g2]


def box(mass: float = MASS) -> chaindyn.RigidObject:
    a, b, c = SIZE
    k = mass / 12.0
    inertia = np.diag([k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b)])
    return chaindyn.RigidObject(mass, inertia, grasps())


@functools.lru_cache(maxsize=None)
def _arms(gravity):
    return panda(-0.75, math.pi / 2, gravity), panda(0.75, -math.pi / 2, gravity)


def system(c1: float = 0.5, mass: float = MASS, gravity=(0.0, 0.0, -9.81)) -> chaindyn.DualArm:
    """A new DualArm (its own workspace) of the two Pandas and the box."""
    a1, a2 = _arms(tuple(gravity))
    return chaindyn.DualArm(a1, a2, box(mass), c1=c1)


@functools.lru_cache(maxsize=None)
def q0() -> np.ndarray:
    """The closed configuration (14,), closed to 1e-13."""
    q = system().project(np.array(Q_ARM * 2), tol=1e-13)
    q.setflags(write=False)
    return q
