"""Analytic dynamics derivatives against Pinocchio's ``computeRNEADerivatives`` and
``computeABADerivatives`` on the arms of example-robot-data (UR5, Panda, Kinova, xArm),
random states (seeded), within 1e-10 of the largest entry of each matrix."""

import functools

import numpy as np
import pinocchio as pin
import pytest

import chaindyn
import checks
import pinref
import robots

N_STATES = 25
TOL = 1e-10
CASE_BY_ID = {c.id: c for c in robots.CASES}
ARMS = ["ur5", "panda", "kinova", "xarm7"]


@functools.lru_cache(maxsize=None)
def _setup(case_id):
    case = CASE_BY_ID[case_id]
    arm, ref = pinref.arm_and_reference(case)
    assert list(arm.joint_names) == ref.joint_names  # the same joint order, so no permutation
    rng = np.random.default_rng(1000 + sum(map(ord, case_id)))
    return arm, ref, checks.random_states(rng, ref.lower, ref.upper, N_STATES)


def _full(m):
    """Pinocchio fills the upper triangle of M and M⁻¹ only."""
    m = np.array(m)
    return np.triu(m) + np.triu(m, 1).T


def _check(what, got, want, k):
    assert got.shape == want.shape, what
    scale = np.abs(want).max()
    err = np.abs(got - want).max()
    assert err <= TOL * scale, f"state {k}, {what}: error {err:.3e} > {TOL:.0e} × {scale:.3e}"


@pytest.mark.parametrize("case_id", ARMS)
def test_rnea_derivatives_match_pinocchio(case_id):
    arm, ref, states = _setup(case_id)
    for k, (q, qd, qdd, _) in enumerate(states):
        dq, dqd, m = arm.rnea_derivatives(q, qd, qdd)
        pdq, pdqd, pm = pin.computeRNEADerivatives(ref.model, ref.data, q, qd, qdd)
        _check("dtau_dq", dq, np.array(pdq), k)
        _check("dtau_dqd", dqd, np.array(pdqd), k)
        _check("M", m, _full(pm), k)
        np.testing.assert_array_equal(m, arm.mass_matrix(q))


@pytest.mark.parametrize("case_id", ARMS)
def test_forward_dynamics_derivatives_match_pinocchio(case_id):
    arm, ref, states = _setup(case_id)
    for k, (q, qd, _, tau) in enumerate(states):
        dq, dqd, minv = arm.forward_dynamics_derivatives(q, qd, tau)
        pdq, pdqd, pminv = pin.computeABADerivatives(ref.model, ref.data, q, qd, tau)
        _check("dqdd_dq", dq, np.array(pdq), k)
        _check("dqdd_dqd", dqd, np.array(pdqd), k)
        _check("Minv", minv, _full(pminv), k)


def test_derivatives_reject_bad_input():
    arm, _, _ = _setup("panda")
    n = arm.dof
    good = np.zeros(n)
    for bad in (np.zeros(n + 1), np.full(n, np.nan), [[0.0] * n]):
        with pytest.raises(ValueError):
            arm.rnea_derivatives(bad, good, good)
        with pytest.raises(ValueError):
            arm.forward_dynamics_derivatives(good, bad, good)
    # Results that overflow are a DynamicsError naming the first non-finite matrix.
    big = np.full(n, 1e200)
    with pytest.raises(chaindyn.DynamicsError, match=r"^dtau_dq: the result is not finite"):
        arm.rnea_derivatives(good, big, good)
    with pytest.raises(chaindyn.DynamicsError, match=r"^dqdd_dq: the result is not finite"):
        arm.forward_dynamics_derivatives(good, big, good)
