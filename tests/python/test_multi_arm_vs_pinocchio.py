"""The closed chain of k = 3 and 4 unlike arms against Pinocchio's ``constraintDynamics``: the
same arms plus the object as a free-flyer body welded to every tool frame by k 6D constraints
(:class:`pinref.PinMultiArm`), with random bases, grasps and states (fixed seeds).

Each chain is closed by construction: the arms are put at random configurations, the object
frame is placed near arm 1's tool, and grasp i is where tool i is in the object frame. The
states are then perturbed and projected back onto the closed chain by ``DualArm.project``.

Sign convention (as in test_dual_arm_vs_pinocchio.py): λ_i = ``cds[i].contact_force`` is the
wrench the object exerts on tool i in its frame, so chaindyn's f_i (the tool's wrench on the
object, world, at the tool origin) is −[R_Ei λ_lin; R_Ei λ_ang].
"""

import dataclasses
import functools
import pickle

import numpy as np
import pytest

import chaindyn
import pinref
import robots

# Relative to the reference's largest entry. Measured: at most 5.0e-14 (k = 3) and 2.9e-13
# (k = 4) over these states, with the one step of iterative refinement that more than two arms
# take (without it 4.4e-12 and 1.3e-11: the Schur-complement solve's rounding, not the model).
RTOL = 1e-12
N_STATES = 8
ROBOTS = {c.id: c for c in robots.CASES}
CHAINS = {
    3: ("panda", "ur5", "kinova"),
    4: ("panda", "ur5", "kinova", "xarm7"),
}


def _rel(got, ref):
    return float(np.max(np.abs(np.asarray(got) - np.asarray(ref))) / max(np.max(np.abs(ref)), 1e-300))


def _inverse(T):
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


@functools.lru_cache(maxsize=None)
def _setup(k, seed):
    rng = np.random.default_rng(seed)
    arms, refs, q_parts = [], [], []
    for name in CHAINS[k]:
        base = (tuple(rng.uniform(-0.6, 0.6, 3)), tuple(rng.uniform(-1.0, 1.0, 3)))
        case = dataclasses.replace(ROBOTS[name], base_xyz_rpy=base, gravity=(0.0, 0.0, -9.81))
        arm, ref = pinref.arm_and_reference(case)
        lo, hi = arm.joint_limits
        q_parts.append(rng.uniform(np.maximum(lo, -2.5), np.minimum(hi, 2.5)))
        arms.append(arm)
        refs.append(ref)
    tools = [arm.fk(q) for arm, q in zip(arms, q_parts)]
    offset = np.eye(4)
    offset[:3, :3] = pinref.pin.rpy.rpyToMatrix(*rng.uniform(-1.0, 1.0, 3))
    offset[:3, 3] = rng.uniform(-0.1, 0.1, 3)
    x_c = tools[0] @ offset
    grasps = [_inverse(x_c) @ t for t in tools]
    mass, inertia = 2.5, np.diag([0.05, 0.07, 0.09])
    obj = chaindyn.RigidObject.for_arms(mass, inertia, grasps)
    c = rng.uniform(0.1, 1.0, k)
    c = list(c / c.sum())
    c[-1] = 1.0 - sum(c[:-1])
    sys = chaindyn.DualArm.from_arms(arms, obj, c)
    pin_sys = pinref.PinMultiArm(refs, mass, inertia, grasps)
    q0 = np.concatenate(q_parts)
    assert np.linalg.norm(sys.closure_error(q0)) < 1e-12
    states = []
    while len(states) < N_STATES:
        start = q0 + (rng.uniform(-0.05, 0.05, q0.size) if states else 0.0)
        q = sys.project(start, tol=1e-13, max_iterations=50)
        qd = sys.project_velocity(q, rng.normal(size=q0.size))
        tau = rng.normal(scale=10.0, size=q0.size)
        states.append((q, qd, tau))
    return arms, sys, pin_sys, grasps, states


def _object_state(arms, grasps, q, qd):
    """The object pose (carried by arm 1) and its twist [ṗ_c; ω_c] (world) from arm 1."""
    n1 = arms[0].dof
    x1 = arms[0].fk(q[:n1])
    x_c = x1 @ _inverse(grasps[0])
    tw = arms[0].jacobian(q[:n1]) @ qd[:n1]
    v, w = tw[:3], tw[3:]
    return x_c, np.concatenate([v + np.cross(w, x_c[:3, 3] - x1[:3, 3]), w])


@pytest.mark.parametrize("k,seed", [(3, 1), (3, 2), (4, 3), (4, 4)])
def test_k_arm_forward_dynamics_matches_constraint_dynamics(k, seed):
    arms, sys, pin_sys, grasps, states = _setup(k, seed)
    assert sys.arm_count == k
    worst = 0.0
    for s, (q, qd, tau) in enumerate(states):
        x_c, twist = _object_state(arms, grasps, q, qd)
        qdd, _, lambdas, rotations, residual = pin_sys.forward_dynamics(q, qd, tau, x_c, twist)
        assert residual < 1e-12, f"state {s}: Pinocchio's welds are not closed ({residual:.1e})"
        r = sys.forward_dynamics(q, qd, tau)
        assert r.eps.shape == (6 * (k - 1),)
        assert r.f.shape == (k, 6)
        np.testing.assert_array_equal(r.f[0], r.f1)
        np.testing.assert_array_equal(r.f[1], r.f2)
        err = _rel(r.qdd, qdd)
        assert err <= RTOL, f"k={k} state {s}: q̈ relative error {err:.2e}"
        worst = max(worst, err)
        for i, (lam, R) in enumerate(zip(lambdas, rotations)):
            f_pin = -np.concatenate([R @ lam[:3], R @ lam[3:]])
            err = _rel(r.f[i], f_pin)
            assert err <= RTOL, f"k={k} state {s}: f{i + 1} relative error {err:.2e}"
            worst = max(worst, err)
    print(f"k={k} seed={seed}: worst relative error {worst:.1e}")


def test_k_arm_bad_input_is_a_model_error():
    arms, sys, _, grasps, states = _setup(3, 1)
    q, qd, tau = states[0]
    obj = chaindyn.RigidObject.for_arms(2.5, np.diag([0.05, 0.07, 0.09]), grasps)
    with pytest.raises(chaindyn.ModelError, match=r"^a closed chain needs at least 2 arms, got 1$"):
        chaindyn.DualArm.from_arms(arms[:1], obj, [1.0])
    with pytest.raises(chaindyn.ModelError, match=r"^load shares must sum to 1"):
        chaindyn.DualArm.from_arms(arms, obj, [0.5, 0.5, 0.5])
    with pytest.raises(chaindyn.ModelError, match=r"^the object has 3 grasp frames, the chain has 2 arms"):
        chaindyn.DualArm.from_arms(arms[:2], obj, [0.5, 0.5])
    with pytest.raises(ValueError, match=r"^grasp_poses: expected at least 2 poses, got 1$"):
        chaindyn.RigidObject.for_arms(2.5, np.eye(3), grasps[:1])
    with pytest.raises(ValueError, match=r"^DualArm: terms needs exactly 2 arms, got 3$"):
        sys.terms(q, qd)
    # The Python controller and simulation take k arms (test_multi_arm_simulation.py).
    assert chaindyn.Simulation(sys, chaindyn.ZeroTorque(sys.dof), q0=q).run(0.002).f.shape == (3, 3, 6)
    # Two arms through the general constructor: the two-arm model, bit for bit.
    two = chaindyn.RigidObject.for_arms(2.5, np.diag([0.05, 0.07, 0.09]), grasps[:2])
    a = chaindyn.DualArm.from_arms(arms[:2], two, [0.3, 0.7]).forward_dynamics(q[:13], qd[:13], tau[:13])
    b = chaindyn.DualArm(arms[0], arms[1], two, 0.3).forward_dynamics(q[:13], qd[:13], tau[:13])
    for name in ("qdd", "eps", "Y", "f1", "f2", "f"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert b.eps.shape == (6,) and b.f.shape == (2, 6)


def test_k_arm_model_pickles_bit_for_bit():
    arms, sys, _, grasps, states = _setup(4, 3)
    q, qd, tau = states[1]
    copy = pickle.loads(pickle.dumps(sys))
    assert copy.arm_count == 4 and copy.c == sys.c
    a, b = sys.forward_dynamics(q, qd, tau), copy.forward_dynamics(q, qd, tau)
    for name in ("qdd", "eps", "Y", "f"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    obj = pickle.loads(pickle.dumps(sys.object))
    assert len(obj.grasp_poses) == 4
    for g, h in zip(obj.grasp_poses, sys.object.grasp_poses):
        np.testing.assert_array_equal(g, h)
