"""Robot descriptions shipped with chaindyn, ready to use as :class:`chaindyn.Arm`.

The URDFs are embedded in the library (no file is needed at run time):

=================  =====================================================  ==============  ===================================
name               what                                                   default tip     default locked joints
=================  =====================================================  ==============  ===================================
``"panda"``        Franka Emika Panda: 7 revolute joints, hand, fingers   ``panda_hand``  both fingers at 0.02 m (a 4 cm gap)
``"ur5"``          Universal Robots UR5: 6 revolute joints                ``tool0``       —
``"spring_plate"`` a 0.3 m plate on a z spring and a roll–pitch gimbal    ``plate_surface`` —
=================  =====================================================  ==============  ===================================

The arm figures come from the descriptions published in ``example-robot-data`` 6.0.0 (Apache-2.0
for the Panda, BSD for the UR5); the plate is chaindyn's own.

>>> import chaindyn
>>> panda = chaindyn.models.panda()
>>> panda.dof, panda.tip_link
(7, 'panda_hand')
>>> ur5 = chaindyn.models.ur5(base_pose=chaindyn.models.translation(0.0, 0.5, 0.0))
>>> ur5.base_pose[:3, 3].tolist()
[0.0, 0.5, 0.0]
>>> sorted(chaindyn.models.names())
['panda', 'spring_plate', 'ur5']
>>> "<robot" in chaindyn.models.urdf("ur5")
True
"""

from __future__ import annotations

from typing import Dict, Mapping, NamedTuple, Optional

import numpy as np
import numpy.typing as npt

from ._chaindyn import SHIPPED_ARMS, SHIPPED_ENVIRONMENTS, Arm, shipped_urdf

__all__ = ["panda", "ur5", "spring_plate", "load", "urdf", "names", "translation", "pose", "DEFAULTS", "Defaults"]

class Defaults(NamedTuple):
    """The options a shipped description is usually cut with."""

    tip_link: str
    locked: Mapping[str, float]


#: Default tip link and locked joints of each shipped description.
DEFAULTS: Mapping[str, Defaults] = {
    "panda": Defaults("panda_hand", {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}),
    "ur5": Defaults("tool0", {}),
    "spring_plate": Defaults("plate_surface", {}),
}

_Pose = Optional[npt.ArrayLike]


class _Unset:
    """The default of ``locked``: the description's own locked joints."""

    def __repr__(self) -> str:
        return "<the description's default>"


_UNSET = _Unset()
_Locked = Optional[Mapping[str, float]]


def names() -> list[str]:
    """The shipped descriptions: arms first, then environments."""
    return list(SHIPPED_ARMS) + list(SHIPPED_ENVIRONMENTS)


def urdf(name: str) -> str:
    """URDF text of a shipped description. Raises ModelError for an unknown name."""
    return shipped_urdf(name)


def load(
    name: str,
    tip_link: Optional[str] = None,
    base_link: Optional[str] = None,
    base_pose: _Pose = None,
    tool_pose: _Pose = None,
    locked: "_Locked | _Unset" = _UNSET,
    gravity: Optional[npt.ArrayLike] = None,
) -> Arm:
    """A shipped description as an :class:`Arm`, with the options of :meth:`Arm.from_urdf`.

    ``tip_link`` and ``locked`` default to the description's :data:`DEFAULTS` (``locked={}``
    locks nothing; a Panda cut at its hand then refuses, since its fingers would be a movable
    branch of the chain). The other options
    default as in ``Arm.from_urdf``: base at the world origin, tool frame on the tip link, gravity
    (0, 0, −9.81). Raises ModelError for an unknown name or options the model cannot honour.
    """
    text = shipped_urdf(name)  # raises ModelError for an unknown name
    defaults = DEFAULTS[name]
    tip = defaults.tip_link if tip_link is None else tip_link
    lock: Optional[Dict[str, float]] = dict(defaults.locked) if isinstance(locked, _Unset) else (None if locked is None else dict(locked))
    return Arm.from_urdf_string(text, tip, base_link=base_link, base_pose=base_pose,
                                tool_pose=tool_pose, locked=lock, gravity=gravity)


def panda(tip_link: Optional[str] = None, base_link: Optional[str] = None, base_pose: _Pose = None,
        tool_pose: _Pose = None, locked: "_Locked | _Unset" = _UNSET,
        gravity: Optional[npt.ArrayLike] = None) -> Arm:
    """The Franka Emika Panda (7 joints; tip ``panda_hand``, fingers locked at 0.02 m by default).
    Options as :func:`load`."""
    return load("panda", tip_link, base_link, base_pose, tool_pose, locked, gravity)


def ur5(tip_link: Optional[str] = None, base_link: Optional[str] = None, base_pose: _Pose = None,
        tool_pose: _Pose = None, locked: "_Locked | _Unset" = _UNSET,
        gravity: Optional[npt.ArrayLike] = None) -> Arm:
    """The Universal Robots UR5 (6 joints; tip ``tool0``, the flange). Options as :func:`load`."""
    return load("ur5", tip_link, base_link, base_pose, tool_pose, locked, gravity)


def spring_plate(tip_link: Optional[str] = None, base_link: Optional[str] = None, base_pose: _Pose = None,
        tool_pose: _Pose = None, locked: "_Locked | _Unset" = _UNSET,
        gravity: Optional[npt.ArrayLike] = None) -> Arm:
    """The spring-mounted plate (3 joints: z, roll, pitch; tip ``plate_surface``), an environment
    for contact tasks (``chaindyn.Environment``). Options as :func:`load`."""
    return load("spring_plate", tip_link, base_link, base_pose, tool_pose, locked, gravity)


def translation(x: float, y: float, z: float) -> "npt.NDArray[np.float64]":
    """A (4, 4) pose that translates by (x, y, z) metres, for ``base_pose`` / ``tool_pose``."""
    return pose((x, y, z))


def pose(xyz: npt.ArrayLike = (0.0, 0.0, 0.0), rpy: npt.ArrayLike = (0.0, 0.0, 0.0)) -> "npt.NDArray[np.float64]":
    """A (4, 4) pose from a translation ``xyz`` (m) and roll–pitch–yaw angles ``rpy`` (rad), as
    in URDF and scenario files: R = Rz(yaw) · Ry(pitch) · Rx(roll).

    >>> import numpy as np
    >>> T = pose([0.0, -0.75, 0.0], [0.0, 0.0, np.pi / 2])
    >>> (np.round(T[:3, 0], 12) + 0.0).tolist()   # the x axis turned onto the world y axis
    [0.0, 1.0, 0.0]
    """
    x = np.asarray(xyz, dtype=float).reshape(3)
    r, p, y = np.asarray(rpy, dtype=float).reshape(3)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = x
    return T
