"""Two-arm closed chains as test cases: two arms from example-robot-data facing each other
about 1 m apart, each with its own base pose and tool offset, holding one rigid object.

The grasp frames are defined from a nominal configuration ``q0`` (``G_i = X_c⁻¹ X_Ei(q0)``
for a chosen object pose ``X_c``), so the chain is closed at ``q0``; consistent states are
``q0`` plus a random perturbation, projected back onto the chain by ``DualArm.project``,
with random joint velocities projected onto ``A* q̇ = 0`` by ``DualArm.project_velocity``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import List, Tuple

import numpy as np

import chaindyn
import robots
from urdfgen import rpy_to_matrix

PANDA_LOCKED = (("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.03))
UR5 = "ur_description/urdf/ur5_robot.urdf"


@dataclasses.dataclass(frozen=True)
class DualCase:
    id: str
    arms: Tuple[robots.RobotCase, robots.RobotCase]
    q0: Tuple[Tuple[float, ...], Tuple[float, ...]]
    mass: float = 1.7
    box: Tuple[float, float, float] = (0.25, 0.12, 0.08)       # side lengths (inertia)
    inertia_rpy: Tuple[float, float, float] = (0.3, -0.2, 0.5)  # principal axes in the object frame
    com_offset: Tuple[float, float, float] = (0.01, 0.02, -0.03)  # from the tools' midpoint
    object_rpy: Tuple[float, float, float] = (0.2, -0.1, 0.3)


def _panda(name, base_xyz, base_rpy, tool_xyz, tool_rpy):
    return robots.RobotCase(name, robots.PANDA, "panda_hand", locked=PANDA_LOCKED,
                            base_xyz_rpy=(base_xyz, base_rpy), tool_xyz_rpy=(tool_xyz, tool_rpy),
                            dof=7)


def _ur5(name, base_xyz, base_rpy, tool_xyz, tool_rpy):
    return robots.RobotCase(name, UR5, "tool0", base_xyz_rpy=(base_xyz, base_rpy),
                            tool_xyz_rpy=(tool_xyz, tool_rpy), dof=6)


CASES = [
    DualCase(
        "panda+panda",
        (_panda("panda1", (0.0, -0.5, 0.0), (0.02, -0.03, math.pi / 2),
                (0.01, -0.02, 0.1034), (0.0, 0.0, -math.pi / 4)),
         _panda("panda2", (0.03, 0.5, 0.01), (-0.02, 0.04, -math.pi / 2 + 0.1),
                (0.0, 0.015, 0.11), (0.1, -0.05, math.pi / 4))),
        ((0.1, -0.4, 0.05, -2.5, 0.1, 2.1, 0.8), (-0.1, -0.3, -0.1, -2.4, -0.1, 2.2, 0.7)),
    ),
    DualCase(
        "panda+ur5",
        (_panda("panda1", (0.0, -0.5, 0.0), (0.02, -0.03, math.pi / 2),
                (0.01, -0.02, 0.1034), (0.0, 0.0, -math.pi / 4)),
         _ur5("ur5", (0.02, 0.5, 0.0), (0.03, 0.0, -math.pi / 2),
              (0.0, 0.01, 0.12), (0.0, 0.2, 0.1))),
        ((0.1, -0.4, 0.05, -2.5, 0.1, 2.1, 0.8), (0.0, -1.3, 1.6, -1.8, -1.57, 0.3)),
        mass=2.3,
    ),
]
CASE_BY_ID = {c.id: c for c in CASES}


def make_arm(case: robots.RobotCase) -> chaindyn.Arm:
    return chaindyn.Arm.from_urdf(str(case.path), case.tip_link, base_link=case.base_link,
                                  base_pose=case.base_pose, tool_pose=case.tool_pose,
                                  locked=case.locked_dict, gravity=case.gravity)


def object_inertia(case: DualCase) -> np.ndarray:
    a, b, c = case.box
    k = case.mass / 12.0
    R = rpy_to_matrix(case.inertia_rpy)
    return R @ np.diag([k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b)]) @ R.T


def grasp_poses(case: DualCase, arms) -> List[np.ndarray]:
    """Grasp frames (in the object frame) that close the chain at ``q0``."""
    X = [arm.fk(np.array(q)) for arm, q in zip(arms, case.q0)]
    Xc = np.eye(4)
    Xc[:3, :3] = rpy_to_matrix(case.object_rpy)
    Xc[:3, 3] = 0.5 * (X[0][:3, 3] + X[1][:3, 3]) + np.array(case.com_offset)
    Xc_inv = np.linalg.inv(Xc)
    out = []
    for x in X:
        g = Xc_inv @ x
        g[3] = [0.0, 0.0, 0.0, 1.0]
        out.append(g)
    return out


@dataclasses.dataclass
class Setup:
    case: DualCase
    arms: Tuple[chaindyn.Arm, chaindyn.Arm]
    obj: chaindyn.RigidObject
    q0: np.ndarray

    def system(self, c1: float = 0.5) -> chaindyn.DualArm:
        return chaindyn.DualArm(self.arms[0], self.arms[1], self.obj, c1=c1)


@functools.lru_cache(maxsize=None)
def setup(case_id: str) -> Setup:
    case = CASE_BY_ID[case_id]
    arms = (make_arm(case.arms[0]), make_arm(case.arms[1]))
    obj = chaindyn.RigidObject(case.mass, object_inertia(case), grasp_poses(case, arms))
    return Setup(case, arms, obj, np.concatenate([np.array(q) for q in case.q0]))


def consistent_states(sys: chaindyn.DualArm, q0: np.ndarray, rng: np.random.Generator, n: int,
                      spread: float = 0.3, qd_scale: float = 1.0, tau_scale: float = 10.0):
    """``n`` consistent states (q, qd, tau): ``q0`` perturbed by ±spread and projected onto
    the closed chain (‖closure error‖ ≤ 1e-12), q̇ random and projected onto A* q̇ = 0."""
    out = []
    while len(out) < n:
        q_start = q0 + rng.uniform(-spread, spread, size=q0.size)
        try:
            q = sys.project(q_start, tol=1e-13, max_iterations=50)
        except chaindyn.DynamicsError:
            continue  # a perturbation that Newton cannot bring back: draw another
        assert np.linalg.norm(sys.closure_error(q)) <= 1e-12
        qd = sys.project_velocity(q, rng.normal(scale=qd_scale, size=q0.size))
        tau = rng.normal(scale=tau_scale, size=q0.size)
        out.append((q, qd, tau))
    return out


def mismatch(what: str, got, ref, rtol: float, atol: float = 1e-12) -> str:
    """'' if max |got − ref| ≤ max(rtol ‖ref‖, atol), else a description (not recorded in the
    Pinocchio summary: for identities within chaindyn)."""
    got = np.asarray(got, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if got.shape != ref.shape:
        return f"{what}: shape {got.shape}, expected {ref.shape}"
    if not np.all(np.isfinite(got)):
        return f"{what}: non-finite {got}"
    err = float(np.max(np.abs(got - ref))) if got.size else 0.0
    tol = max(rtol * float(np.linalg.norm(ref)), atol)
    return "" if err <= tol else f"{what}: max abs error {err:.3e} > tolerance {tol:.1e}"


def assert_all_close(checks: List[Tuple[str, object, object]], rtol: float, atol: float = 1e-12):
    failures = [m for m in (mismatch(w, g, r, rtol, atol) for w, g, r in checks) if m]
    assert not failures, f"{len(failures)} mismatches; first:\n" + "\n".join(failures[:5])
