"""Which Python exception each core failure becomes: what the caller chose and cannot be
honoured is a ModelError (also a ValueError); a failure at the given state is a DynamicsError
(not a ValueError), whatever the matrix or the call."""

import dataclasses

import numpy as np
import pytest

import chaindyn
import dualcase
import test_dual_arm_bad_input as bad


def test_reduced_matrix_not_positive_definite_at_the_state_is_a_dynamics_error():
    """A B whose two rows nearly coincide passes T's pivot test but leaves Σᵀ D* Σ so badly
    conditioned that its Cholesky fails at this state: a DynamicsError naming the matrix (it
    was a ModelError before)."""
    sys = bad._sys()
    q, qd, tau = bad._state()
    n, k = sys.dof, sys.chain_dof
    rng = np.random.default_rng(1)
    seen = 0
    for _ in range(20):
        B = rng.normal(size=(k, n))
        B[1] = B[0] + 1e-9 * rng.normal(size=n)
        try:
            red = sys.reduction(q, qd, B=B)
        except chaindyn.ModelError as e:
            assert "T = [A*; B] is singular" in str(e), e
            continue
        try:
            nu_dot, eps = sys.reduced_forward_dynamics(q, qd, tau, red)
        except chaindyn.DynamicsError as e:
            assert not isinstance(e, ValueError)
            assert str(e) == "Σᵀ D* Σ is not positive definite at this state (non-finite or ill-conditioned numbers)"
            seen += 1
        else:
            assert np.all(np.isfinite(nu_dot)) and np.all(np.isfinite(eps))
    assert seen >= 3, seen


def test_object_twist_rank_at_a_state_is_a_dynamics_error():
    """Panda (7 joints) and a UR5 with its last joint locked (5): A* has rank 6, but the
    object twist needs [A*; G] of rank 12 and it has 11 — a failure at the state."""
    case = dualcase.CASE_BY_ID["panda+ur5"]
    ur5 = dataclasses.replace(case.arms[1], locked=(("wrist_3_joint", 0.3),), dof=5)
    arms = (dualcase.make_arm(case.arms[0]), dualcase.make_arm(ur5))
    assert arms[1].dof == 5
    five = dataclasses.replace(case, arms=(case.arms[0], ur5), q0=(case.q0[0], case.q0[1][:5]))
    obj = chaindyn.RigidObject(1.0, dualcase.object_inertia(five), dualcase.grasp_poses(five, arms))
    sys = chaindyn.DualArm(arms[0], arms[1], obj)
    q = np.concatenate([np.array(five.q0[0]), np.array(five.q0[1])])
    with pytest.raises(chaindyn.DynamicsError, match=r"\[A\*; G\] has rank 11 < 12") as info:
        sys.reduction(q, np.zeros(sys.dof), kind="object")
    assert not isinstance(info.value, ValueError)
    # The joint-selection pseudovelocities work at the same state (A* has full rank).
    sys.reduction(q, np.zeros(sys.dof), kind="joints")


def test_too_few_joints_for_the_object_twist_is_a_model_error():
    case = dualcase.CASE_BY_ID["panda+ur5"]
    ur5 = dataclasses.replace(case.arms[1], locked=(("wrist_2_joint", 0.0), ("wrist_3_joint", 0.3)), dof=4)
    arms = (dualcase.make_arm(case.arms[0]), dualcase.make_arm(ur5))
    four = dataclasses.replace(case, arms=(case.arms[0], ur5), q0=(case.q0[0], case.q0[1][:4]))
    obj = chaindyn.RigidObject(1.0, dualcase.object_inertia(four), dualcase.grasp_poses(four, arms))
    sys = chaindyn.DualArm(arms[0], arms[1], obj)
    with pytest.raises(chaindyn.ModelError, match=r"need N12 ≥ 12 joints, the arms have 11"):
        sys.reduction(np.zeros(sys.dof), np.zeros(sys.dof), kind="object")


def test_arms_under_different_gravity_name_both_vectors():
    case = dualcase.CASE_BY_ID["panda+ur5"]
    moon = dataclasses.replace(case.arms[1], gravity=(0.0, 0.0, -1.62))
    arms = (dualcase.make_arm(case.arms[0]), dualcase.make_arm(moon))
    obj = chaindyn.RigidObject(1.0, dualcase.object_inertia(case), dualcase.grasp_poses(case, arms))
    with pytest.raises(chaindyn.ModelError, match=r"different gravity vectors \(\[0\.0, 0\.0, -9\.81\] and \[0\.0, 0\.0, -1\.62\]"):
        chaindyn.DualArm(arms[0], arms[1], obj)
