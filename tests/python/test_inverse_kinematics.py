"""Inverse kinematics (``Arm.inverse_kinematics``) and closing a two-arm chain at an object
pose (``DualArm.grasp``), checked with Pinocchio's forward kinematics.

Targets are the tool poses of random configurations within the joint limits (so they are
reachable); the seeds of the draws are fixed. Required: success on at least 99.5 % of the
targets, a residual of at most 1e-10 (m and rad, from Pinocchio's FK of the returned q), and
every joint within its limits.
"""

import math
from pathlib import Path

import numpy as np
import pytest

import chaindyn
import dualcase
import pinref
import robots

MODELS = Path(__file__).resolve().parents[2] / "models"
N_TARGETS = 300
RESIDUAL = 1e-10

SHIPPED = [
    robots.RobotCase("shipped_ur5", "", "tool0", base_xyz_rpy=((0.1, -0.2, 0.3), (0.1, 0.2, -0.4)),
                     tool_xyz_rpy=((0.0, 0.0, 0.05), (0.0, 0.0, 0.3)), dof=6),
    robots.RobotCase("shipped_panda", "", "panda_hand",
                     locked=(("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)),
                     base_xyz_rpy=((0.3, -0.2, 0.75), (0.1, -0.2, 0.7)),
                     tool_xyz_rpy=((0.0, 0.0, 0.1), (0.0, 0.0, 0.0)), dof=7),
]
ERD = [c for c in robots.CASES if c.id in ("panda", "ur5", "xarm7", "kinova")]
CASES = SHIPPED + ERD


def _path(case):
    if case.id == "shipped_ur5":
        return MODELS / "ur5.urdf"
    if case.id == "shipped_panda":
        return MODELS / "panda.urdf"
    return case.path


def _arms(case):
    path = _path(case)
    arm = chaindyn.Arm.from_urdf(str(path), case.tip_link, base_link=case.base_link,
                                 base_pose=case.base_pose, tool_pose=case.tool_pose,
                                 locked=case.locked_dict, gravity=case.gravity)
    ref = pinref.PinArm(path.read_text(), case.tip_link, case.base_link, case.base_pose,
                        case.tool_pose, case.locked_dict, case.gravity)
    assert ref.joint_names == arm.joint_names
    return arm, ref


def _random_q(arm, rng):
    lo, hi = arm.joint_limits
    lo = np.where(np.isfinite(lo), lo, -math.pi)
    hi = np.where(np.isfinite(hi), hi, math.pi)
    return rng.uniform(lo, hi)


def _residual(ref, q, target):
    x = ref.fk(q)
    dp = np.linalg.norm(x[:3, 3] - target[:3, 3])
    r = x[:3, :3] @ target[:3, :3].T
    angle = math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(r) - 1.0))))
    # acos loses precision near 0: the skew part gives sin θ accurately there.
    s = 0.5 * np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return dp, (math.asin(min(1.0, s)) if angle < 0.5 else angle)


def _within(arm, q):
    lo, hi = arm.joint_limits
    return bool(np.all(q >= lo) and np.all(q <= hi))


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_random_reachable_targets(case):
    arm, ref = _arms(case)
    rng = np.random.default_rng(sum(map(ord, case.id)))
    ok, worst, failures = 0, 0.0, []
    for _ in range(N_TARGETS):
        q_true = _random_q(arm, rng)
        target = ref.fk(q_true)
        try:
            q = arm.inverse_kinematics(target)
        except chaindyn.DynamicsError as e:
            failures.append((e.position_error, e.orientation_error))
            continue
        assert q.shape == (arm.dof,)
        dp, dr = _residual(ref, q, target)
        assert dp <= RESIDUAL and dr <= RESIDUAL, (case.id, dp, dr, q_true, q)
        assert _within(arm, q), (case.id, q, arm.joint_limits)
        worst = max(worst, dp, dr)
        ok += 1
    rate = ok / N_TARGETS
    print(f"{case.id}: success {ok}/{N_TARGETS}, worst residual {worst:.2e}, failures {failures}")
    assert rate >= 0.995, (case.id, rate, failures)


@pytest.mark.parametrize("case", [SHIPPED[0], SHIPPED[1], ERD[-1]], ids=lambda c: c.id)
def test_prefers_the_solution_nearest_the_seed(case):
    """From a seed near a solution, the solution found is that one (a non-redundant arm) or
    one near it (a redundant arm: the null-space pull towards the seed); continuous joints
    are returned within π of the seed."""
    arm, ref = _arms(case)
    rng = np.random.default_rng(5)
    lo, hi = arm.joint_limits
    for _ in range(20):
        q_true = _random_q(arm, rng)
        q_true = np.clip(q_true, lo + 0.1, hi - 0.1)
        seed = np.clip(q_true + rng.uniform(-0.05, 0.05, arm.dof), lo, hi)
        q = arm.inverse_kinematics(ref.fk(q_true), seed)
        distance = np.max(np.abs(q - q_true))
        assert distance < (0.2 if arm.dof > 6 else 1e-6), (case.id, q, q_true)
        assert np.all(np.abs(q - seed) <= math.pi + 1e-9)


def test_continuous_joints_are_turned_nearest_the_seed():
    case = ERD[-1]
    assert case.id == "kinova"
    arm, ref = _arms(case)
    lo, _ = arm.joint_limits
    continuous = ~np.isfinite(lo)
    assert continuous.sum() == 3
    q_true = np.array([0.3, 2.9, 1.2, -0.5, 0.8, 0.2]) 
    seed = q_true + np.where(continuous, 4 * math.pi, 0.0) + 0.01
    q = arm.inverse_kinematics(ref.fk(q_true), seed)
    assert np.allclose(q, q_true + np.where(continuous, 4 * math.pi, 0.0), atol=1e-9), q


def test_the_same_call_gives_the_same_answer():
    arm, ref = _arms(SHIPPED[1])
    rng = np.random.default_rng(9)
    targets = [ref.fk(_random_q(arm, rng)) for _ in range(30)]
    first = [arm.inverse_kinematics(t) for t in targets]
    second = [arm.inverse_kinematics(t) for t in reversed(targets)][::-1]
    for a, b in zip(first, second):
        assert np.array_equal(a, b)


def test_unreachable_target_is_a_dynamics_error_naming_the_arm():
    arm, _ = _arms(SHIPPED[0])
    target = np.eye(4)
    target[:3, 3] = [3.0, 0.0, 0.5]
    with pytest.raises(chaindyn.DynamicsError) as info:
        arm.inverse_kinematics(target, restarts=5)
    e = info.value
    assert arm.base_link in str(e) and arm.tip_link in str(e), str(e)
    assert e.arm == f"{arm.base_link} → {arm.tip_link}"
    assert e.position_error > 1.0 and e.orientation_error >= 0.0
    assert "m," in str(e) and "rad" in str(e)
    assert e.runs == 6
    assert e.best.shape == (arm.dof,) and _within(arm, e.best)


def test_bad_arguments_are_value_errors():
    arm, ref = _arms(SHIPPED[0])
    good = ref.fk(np.zeros(6))
    bad_targets = [np.eye(3), np.full((4, 4), np.nan), 2 * np.eye(4), np.diag([1.0, 1.0, -1.0, 1.0])]
    for t in bad_targets:
        with pytest.raises(ValueError, match="target"):
            arm.inverse_kinematics(t)
    with pytest.raises(ValueError, match="q_seed"):
        arm.inverse_kinematics(good, np.zeros(5))
    with pytest.raises(ValueError, match="q_seed"):
        arm.inverse_kinematics(good, np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]))
    for kwargs, word in [({"tol": 0.0}, "tol"), ({"tol": float("nan")}, "tol"),
                         ({"max_iterations": 0}, "max_iterations"), ({"restarts": -1}, "restarts")]:
        with pytest.raises(ValueError, match=word):
            arm.inverse_kinematics(good, **kwargs)
    with pytest.raises(TypeError):
        arm.inverse_kinematics(good, None, 1e-12)  # tol is keyword-only


def test_a_seed_outside_the_limits_is_clamped():
    arm, ref = _arms(SHIPPED[0])
    q_true = np.array([0.3, -1.2, 1.5, -0.4, 1.1, 0.2])
    seed = q_true.copy()
    seed[0] = -7.85
    q = arm.inverse_kinematics(ref.fk(q_true), seed)
    assert _within(arm, q)
    dp, dr = _residual(ref, q, ref.fk(q_true))
    assert dp <= RESIDUAL and dr <= RESIDUAL


# Closing the chain at an object pose -------------------------------------------------------

def _object_pose(setup, q):
    arm1 = setup.arms[0]
    n1 = arm1.dof
    return arm1.fk(q[:n1]) @ np.linalg.inv(setup.obj.grasp_poses[0])


def _small_motion(rng, scale):
    w = rng.uniform(-scale, scale, 3)
    theta = np.linalg.norm(w)
    if theta == 0.0:
        return np.eye(4)
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    r = np.eye(3) + (math.sin(theta) / theta) * k + ((1 - math.cos(theta)) / theta ** 2) * k @ k
    x = np.eye(4)
    x[:3, :3] = r
    x[:3, 3] = rng.uniform(-0.5 * scale, 0.5 * scale, 3)
    return x


@pytest.mark.parametrize("case_id", ["panda+panda", "panda+ur5"])
def test_grasp_closes_the_chain_within_limits(case_id):
    s = dualcase.setup(case_id)
    system = s.system()
    rng = np.random.default_rng(sum(map(ord, case_id)) + 1)
    states = dualcase.consistent_states(system, s.q0, rng, 10)
    lo = np.concatenate([a.joint_limits[0] for a in s.arms])
    hi = np.concatenate([a.joint_limits[1] for a in s.arms])
    tried, ok = 0, 0
    for q_closed, _, _ in states:
        for k in range(5):
            pose = _object_pose(s, q_closed) @ _small_motion(rng, 0.1 if k else 0.0)
            tried += 1
            seed = None if k % 2 else q_closed
            try:
                q = system.grasp(pose, seed)
            except chaindyn.DynamicsError as e:
                # A perturbed pose may leave one arm's workspace; the error names that arm.
                assert e.arm_index in (1, 2) and f"arm {e.arm_index}" in str(e)
                continue
            ok += 1
            assert q.shape == (system.dof,)
            assert np.linalg.norm(system.closure_error(q)) <= 1e-10
            assert np.all(q >= lo) and np.all(q <= hi)
            # Both tools are on their grasp frames at the object pose.
            n1 = s.arms[0].dof
            for arm, qi, g in zip(s.arms, (q[:n1], q[n1:]), s.obj.grasp_poses):
                assert np.allclose(arm.fk(qi), pose @ g, atol=1e-10)
    assert ok >= 0.9 * tried, (ok, tried)


def test_grasp_errors():
    s = dualcase.setup("panda+ur5")
    system = s.system()
    far = np.eye(4)
    far[:3, 3] = [0.0, -3.0, 0.5]
    with pytest.raises(chaindyn.DynamicsError) as info:
        system.grasp(far, restarts=3)
    assert info.value.arm_index == 1 and "arm 1" in str(info.value)
    # Reachable by arm 1 (at the closed configuration), not by arm 2: move arm 2's grasp away.
    q0 = system.project(s.q0)
    pose = _object_pose(s, q0)
    obj = chaindyn.RigidObject(s.obj.mass, s.obj.inertia, [s.obj.grasp_poses[0], s.obj.grasp_poses[1] @ np.array(
        [[1, 0, 0, 0], [0, 1, 0, 3.0], [0, 0, 1, 0], [0, 0, 0, 1.0]])])
    other = chaindyn.DualArm(s.arms[0], s.arms[1], obj)
    with pytest.raises(chaindyn.DynamicsError) as info:
        other.grasp(pose, restarts=3)
    assert info.value.arm_index == 2 and "arm 2" in str(info.value)
    assert s.arms[1].tip_link in str(info.value)
    with pytest.raises(ValueError, match="object_pose"):
        system.grasp(np.eye(3))
    with pytest.raises(ValueError, match="q_seed"):
        system.grasp(pose, np.zeros(3))
