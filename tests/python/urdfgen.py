"""Seeded random URDF generator for chaindyn's tests.

``random_arm(seed)`` builds a serial arm that exercises every model-building rule:

- revolute, prismatic and continuous joints about random (unit) axes, sometimes a
  coordinate axis;
- joint origins with random ``xyz`` and ``rpy``;
- inertials with a random origin (``xyz`` and ``rpy``), random mass and a rotational
  inertia ``R diag(I1, I2, I3) Rᵀ`` whose principal moments satisfy the triangle
  inequality (physically valid);
- links without ``<inertial>`` (massless, as URDF defines) along the chain;
- fixed joints in the middle of the chain (bodies folded into their parent);
- a side branch hanging from a moving link by a revolute joint that must be locked,
  with a fixed child below it;
- a fixed tool link at the end (the usual tip), and things hanging below the tip
  (a fixed link and a locked prismatic joint);
- a movable joint hanging from the fixed base (ignored by the arm), an inertial on the
  root link (ignored: it never moves), and an optional fixed "mount" link between the
  URDF root and the arm's base link.

Every number is printed with ``repr`` (shortest round-trip), so every parser reads the
same doubles. The returned :class:`RandomArm` carries the XML and everything a test needs
to load the same arm into chaindyn and into a reference implementation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, List, Optional, Tuple

import numpy as np

__all__ = [
    "RandomArm",
    "random_arm",
    "random_rotation",
    "rpy_to_matrix",
    "matrix_to_rpy",
    "random_pose",
    "random_inertia",
    "inertial_xml",
    "fmt",
]


def fmt(x: float) -> str:
    """Shortest round-trip decimal text of a float."""
    return repr(float(x))


def fmt3(v) -> str:
    return " ".join(fmt(x) for x in v)


def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_to_rpy(R: np.ndarray) -> Tuple[float, float, float]:
    """Inverse of :func:`rpy_to_matrix` (away from pitch = ±π/2)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly random rotation matrix (from a random unit quaternion)."""
    qv = rng.normal(size=4)
    w, x, y, z = qv / np.linalg.norm(qv)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def random_pose(rng: np.random.Generator, scale: float = 0.5) -> np.ndarray:
    """A random rigid transform (4×4), translation in [-scale, scale]³."""
    T = np.eye(4)
    T[:3, :3] = random_rotation(rng)
    T[:3, 3] = rng.uniform(-scale, scale, size=3)
    return T


def random_inertia(rng: np.random.Generator, mass: float) -> np.ndarray:
    """A rotated rotational inertia whose principal moments obey the triangle inequality.

    Principal moments from the second moments (a, b, c) of a random mass distribution:
    I1 = b + c, I2 = a + c, I3 = a + b, so I_i + I_j ≥ I_k holds strictly.
    """
    a, b, c = mass * rng.uniform(0.002, 0.05, size=3)
    diag = np.diag([b + c, a + c, a + b])
    R = random_rotation(rng)
    I = R @ diag @ R.T
    return 0.5 * (I + I.T)


def inertial_xml(mass: float, inertia: np.ndarray, xyz, rpy, indent: str = "    ") -> str:
    I = inertia
    return (
        f"{indent}<inertial>\n"
        f"{indent}  <origin xyz=\"{fmt3(xyz)}\" rpy=\"{fmt3(rpy)}\"/>\n"
        f"{indent}  <mass value=\"{fmt(mass)}\"/>\n"
        f"{indent}  <inertia ixx=\"{fmt(I[0, 0])}\" ixy=\"{fmt(I[0, 1])}\" ixz=\"{fmt(I[0, 2])}\""
        f" iyy=\"{fmt(I[1, 1])}\" iyz=\"{fmt(I[1, 2])}\" izz=\"{fmt(I[2, 2])}\"/>\n"
        f"{indent}</inertial>\n"
    )


@dataclasses.dataclass
class RandomArm:
    """A generated URDF and how to load the arm it describes."""

    seed: int
    xml: str
    tip_link: str
    base_link: Optional[str]            # None: the URDF root
    locked: Dict[str, float]            # joints that must be locked (name -> value)
    joint_names: List[str]              # the arm's movable joints, base to tip
    joint_types: List[str]              # "revolute" | "prismatic" | "continuous"
    lower: np.ndarray                   # sampling range of each joint coordinate
    upper: np.ndarray
    ignored_joints: List[str]           # movable joints hanging from the fixed base

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def random_q(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.lower, self.upper)


class _Builder:
    def __init__(self, name: str):
        self.name = name
        self.parts: List[str] = []

    def link(self, name: str, inertial: Optional[str] = None) -> None:
        if inertial is None:
            self.parts.append(f"  <link name=\"{name}\"/>\n")
        else:
            self.parts.append(f"  <link name=\"{name}\">\n{inertial}  </link>\n")

    def joint(self, name: str, jtype: str, parent: str, child: str, xyz, rpy,
              axis=None, limit: Optional[Tuple[float, float]] = None) -> None:
        s = (f"  <joint name=\"{name}\" type=\"{jtype}\">\n"
             f"    <parent link=\"{parent}\"/>\n"
             f"    <child link=\"{child}\"/>\n"
             f"    <origin xyz=\"{fmt3(xyz)}\" rpy=\"{fmt3(rpy)}\"/>\n")
        if axis is not None:
            s += f"    <axis xyz=\"{fmt3(axis)}\"/>\n"
        if jtype in ("revolute", "prismatic"):
            lo, hi = limit
            s += f"    <limit lower=\"{fmt(lo)}\" upper=\"{fmt(hi)}\" effort=\"100\" velocity=\"10\"/>\n"
        elif jtype == "continuous":
            s += "    <limit effort=\"100\" velocity=\"10\"/>\n"
        s += "  </joint>\n"
        self.parts.append(s)

    def xml(self) -> str:
        return f"<?xml version=\"1.0\"?>\n<robot name=\"{self.name}\">\n" + "".join(self.parts) + "</robot>\n"


def _random_axis(rng: np.random.Generator) -> np.ndarray:
    if rng.random() < 0.25:
        axis = np.zeros(3)
        axis[rng.integers(3)] = rng.choice([-1.0, 1.0])
        return axis
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _random_rpy(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-math.pi, math.pi, size=3)


def _random_body(rng: np.random.Generator, mass_range=(0.3, 3.0)) -> str:
    m = rng.uniform(*mass_range)
    return inertial_xml(m, random_inertia(rng, m), rng.uniform(-0.1, 0.1, size=3), _random_rpy(rng))


def random_arm(seed: int, n_joints: Optional[int] = None) -> RandomArm:
    """A random serial arm (see the module docstring). Deterministic in ``seed``."""
    rng = np.random.default_rng(seed)
    n = int(n_joints if n_joints is not None else rng.integers(1, 9))
    b = _Builder(f"random_arm_{seed}")

    # Root with an inertial (never moves: ignored), a movable joint hanging from the fixed
    # base (ignored), optionally a fixed mount link that serves as the arm's base.
    root = "world"
    b.link(root, _random_body(rng))
    ignored: List[str] = []
    if rng.random() < 0.6:
        b.link("base_sensor", _random_body(rng))
        b.joint("base_sensor_joint", "revolute", root, "base_sensor", rng.uniform(-0.3, 0.3, 3),
                _random_rpy(rng), _random_axis(rng), (-1.0, 1.0))
        ignored.append("base_sensor_joint")
    base_link: Optional[str] = None
    parent = root
    if rng.random() < 0.5:
        b.link("mount", _random_body(rng))
        b.joint("mount_joint", "fixed", root, "mount", rng.uniform(-0.5, 0.5, 3), _random_rpy(rng))
        parent = "mount"
        if rng.random() < 0.7:
            base_link = "mount"

    names: List[str] = []
    types: List[str] = []
    lower: List[float] = []
    upper: List[float] = []
    locked: Dict[str, float] = {}
    branch_at = int(rng.integers(0, n))  # a side branch hangs from this moving link
    massless_left = max(1, n // 3)

    for i in range(n):
        jtype = rng.choice(["revolute", "revolute", "prismatic", "continuous"])
        link = f"link{i + 1}"
        axis = _random_axis(rng)
        xyz = rng.uniform(-0.3, 0.3, size=3)
        rpy = _random_rpy(rng)
        if jtype == "revolute":
            lo, hi = sorted(rng.uniform(-3.0, 3.0, size=2))
            if hi - lo < 0.5:
                lo, hi = -2.0, 2.0
            limit = (lo, hi)
            qrange = (lo, hi)
        elif jtype == "prismatic":
            limit = (-0.4, 0.4)
            qrange = limit
        else:
            limit = None
            qrange = (-math.pi, math.pi)
        # Some links are massless; the last moving link always has mass so the tip
        # body has full spatial inertia.
        massless = i < n - 1 and massless_left > 0 and rng.random() < 0.3
        if massless:
            massless_left -= 1
            b.link(link)
        else:
            b.link(link, _random_body(rng))
        jname = f"joint{i + 1}"
        b.joint(jname, str(jtype), parent, link, xyz, rpy, axis, limit)
        names.append(jname)
        types.append(str(jtype))
        lower.append(qrange[0])
        upper.append(qrange[1])
        parent = link

        # A fixed joint in the middle: a rigid extension folded into the moving body,
        # and the next joint hangs from it.
        if i < n - 1 and rng.random() < 0.4:
            ext = f"link{i + 1}_ext"
            b.link(ext, _random_body(rng) if rng.random() < 0.7 else None)
            b.joint(f"joint{i + 1}_ext", "fixed", parent, ext, rng.uniform(-0.2, 0.2, 3), _random_rpy(rng))
            parent = ext

        if i == branch_at:
            # Side branch: a revolute joint that must be locked, a fixed child below it.
            b.link("branch", _random_body(rng))
            b.joint("branch_joint", "revolute", parent, "branch", rng.uniform(-0.2, 0.2, 3),
                    _random_rpy(rng), _random_axis(rng), (-1.5, 1.5))
            locked["branch_joint"] = float(rng.uniform(-1.5, 1.5))
            b.link("branch_tip", _random_body(rng, (0.1, 0.5)))
            b.joint("branch_tip_joint", "fixed", "branch", "branch_tip", rng.uniform(-0.2, 0.2, 3),
                    _random_rpy(rng))

    # The tool link (the tip), fixed at the end; something hangs below it.
    tip = "tool"
    b.link(tip, _random_body(rng, (0.1, 1.0)) if rng.random() < 0.7 else None)
    b.joint("tool_joint", "fixed", parent, tip, rng.uniform(-0.2, 0.2, 3), _random_rpy(rng))
    b.link("tool_extra", _random_body(rng, (0.05, 0.5)))
    b.joint("tool_extra_joint", "fixed", tip, "tool_extra", rng.uniform(-0.1, 0.1, 3), _random_rpy(rng))
    if rng.random() < 0.5:
        b.link("tool_slider", _random_body(rng, (0.05, 0.5)))
        b.joint("tool_slider_joint", "prismatic", tip, "tool_slider", rng.uniform(-0.1, 0.1, 3),
                _random_rpy(rng), _random_axis(rng), (-0.05, 0.05))
        locked["tool_slider_joint"] = float(rng.uniform(-0.05, 0.05))

    return RandomArm(
        seed=seed,
        xml=b.xml(),
        tip_link=tip,
        base_link=base_link,
        locked=locked,
        joint_names=names,
        joint_types=types,
        lower=np.array(lower),
        upper=np.array(upper),
        ignored_joints=ignored,
    )


if __name__ == "__main__":  # pragma: no cover - manual inspection
    import sys

    print(random_arm(int(sys.argv[1]) if len(sys.argv) > 1 else 0).xml)
