"""The closed-chain simulation of k = 3 and 4 unlike arms from Python: its record holds every
arm (``f`` (K, k, 6), ``eps`` (K, 6(k − 1)), the grasp channels (K, k)), whose rows are
Pinocchio's ``constraintDynamics`` at the row's state and applied torque (the tools' wrenches
and q̈, the chains of test_multi_arm_vs_pinocchio.py) and satisfy Y = Σ L_i f_i and
ε_j = L_j f_j − c_j Y; its summary has a grasp and an arm group per arm; a simulation pickled
mid-run continues bit for bit, with the decoupled controller of k arms as with ZeroTorque."""

import pickle

import numpy as np
import pytest

import chaindyn
from test_multi_arm_vs_pinocchio import _object_state, _rel, _setup

RTOL = 1e-12


def _l(r, f):
    """L [f; n] = [f; n + r × f]: a wrench at a point r from the centre, moved to the centre."""
    return np.concatenate([f[:3], f[3:] + np.cross(r, f[:3])])


def _simulation(k, seed, controller):
    arms, sys, pin_sys, grasps, states = _setup(k, seed)
    q0 = states[0][0]
    if controller == "decoupled":
        ctrl = chaindyn.DecoupledController(sys, "joints", q0=q0, ki=2.0)
    else:
        ctrl = chaindyn.ZeroTorque(sys.dof)
    sim = chaindyn.Simulation(sys, ctrl, dt=1e-3, q0=q0, torque_limits=False)
    return arms, sys, pin_sys, grasps, sim


@pytest.mark.parametrize("k,seed", [(3, 1), (4, 3)])
def test_a_k_arm_record_holds_every_arm_and_matches_constraint_dynamics(k, seed):
    arms, sys, pin_sys, grasps, sim = _simulation(k, seed, "decoupled")
    rec = sim.run(0.02)
    n, rows, e = sys.dof, len(rec), 6 * (k - 1)
    assert rec.arms == k and rows == 21
    assert rec.eps.shape == rec.eps_ref.shape == rec.closure_error.shape == (rows, e)
    assert rec.f.shape == (rows, k, 6) and rec.c.shape == (rows, k)
    assert rec.grasp_margin.shape == rec.grasp_binding.shape == rec.grasp_normal.shape == (rows, k)
    assert rec.grasp_cop.shape == (rows, k, 2)
    np.testing.assert_array_equal(rec.f1, rec.f[:, 0])
    np.testing.assert_array_equal(rec.f2, rec.f[:, 1])
    np.testing.assert_array_equal(rec.c, np.tile(sys.c, (rows, 1)))
    np.testing.assert_array_equal(rec.c1, rec.c[:, 0])
    assert np.all(np.isinf(rec.grasp_margin)) and not np.any(rec.grasp_binding)
    # The controller's ε_d (zero references: only its integral's share) fills every block.
    assert rec.eps_ref.shape[1] == e
    worst = {"pinocchio": 0.0, "identities": 0.0}
    for row in range(rows):
        q, qd, tau = rec.q[row], rec.qd[row], rec.tau[row]
        x_c, twist = _object_state(arms, grasps, q, qd)
        qdd, _, lambdas, rotations, residual = pin_sys.forward_dynamics(q, qd, tau, x_c, twist)
        assert residual < 1e-10
        for i, (lam, R) in enumerate(zip(lambdas, rotations)):
            f_pin = -np.concatenate([R @ lam[:3], R @ lam[3:]])
            err = _rel(rec.f[row, i], f_pin)
            assert err <= 1e-10, f"row {row}: f{i + 1} relative error {err:.2e} against Pinocchio"
            worst["pinocchio"] = max(worst["pinocchio"], err)
        # The identities, with the grasp points from the row's joint angles.
        centre = rec.object_pose[row][:3, 3]
        starts = np.cumsum([0] + [a.dof for a in arms])
        levers = [a.fk(q[starts[i]:starts[i + 1]])[:3, 3] - centre for i, a in enumerate(arms)]
        # Relative to the row's largest wrench entry (ε itself may be near zero).
        scale = max(np.abs(rec.f[row]).max(), np.abs(rec.y[row]).max())
        y = sum(_l(levers[i], rec.f[row, i]) for i in range(k))
        worst["identities"] = max(worst["identities"], np.abs(y - rec.y[row]).max() / scale)
        for j in range(1, k):
            eps_j = _l(levers[j], rec.f[row, j]) - rec.c[row, j] * rec.y[row]
            worst["identities"] = max(worst["identities"], np.abs(eps_j - rec.eps[row, 6 * (j - 1):6 * j]).max() / scale)
        # The same values as the plant's forward dynamics at the row's state.
        r = sys.forward_dynamics(q, qd, tau)
        for got, want in ((rec.eps[row], r.eps), (rec.f[row], r.f), (rec.y[row], r.Y)):
            assert np.abs(got - want).max() <= RTOL * scale, (row, np.abs(got - want).max() / scale)
    assert worst["identities"] <= RTOL, worst
    print(f"k={k}: against Pinocchio {worst['pinocchio']:.1e}, identities {worst['identities']:.1e}")
    # The summary: a grasp and an arm group per arm, described by summary_schema(arms=k).
    s = rec.summary()
    assert list(s) == [f["name"] for f in chaindyn.summary_schema(arms=k)]
    assert len(s) == len(chaindyn.summary_schema()) + 15 * (k - 2)  # 8 grasp and 7 arm fields per arm
    assert s[f"grasp{k}_contact"] == "rigid" and s[f"grasp{k}_min_margin"] == np.inf
    assert s[f"arm{k}_peak_velocity_pct"] is not None
    names = list(s)
    assert names.index(f"grasp{k}_first_slip_binding") < names.index("arm1_peak_torque_pct") < names.index(f"arm{k}_min_position_margin_unit") < names.index("force_policy_solved_steps")
    with pytest.raises(ValueError, match="arms"):
        chaindyn.summary_schema(arms=1)


@pytest.mark.parametrize("controller", ["decoupled", "zero"])
def test_a_k_arm_simulation_pickled_mid_run_continues_bit_for_bit(controller):
    *_, sim = _simulation(3, 2, controller)
    sim.run(0.01)
    copy = pickle.loads(pickle.dumps(sim))
    a, b = sim.run(0.01), copy.run(0.01)
    for c in chaindyn.record_schema():
        x, y = getattr(a, c["name"]), getattr(b, c["name"])
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), c["name"]
    assert a.summary() == b.summary()
    # The record pickles too, with its summary.
    back = pickle.loads(pickle.dumps(a))
    assert back.arms == 3 and back.f.tobytes() == a.f.tobytes() and back.summary() == a.summary()


def test_the_k_arm_controller_takes_k_measured_wrenches():
    arms, sys, _, _, states = _setup(3, 1)
    q, qd, _ = states[0]
    ctrl = chaindyn.DecoupledController(sys, "joints", q0=q)
    f = np.zeros((3, 6))
    tau = ctrl.torque(q, qd, 0.0, f)
    assert tau.shape == (sys.dof,)
    with pytest.raises(ValueError, match=r"f: expected 3 \(6,\) wrenches"):
        ctrl.torque(q, qd, 0.0, f[:2])
    back = pickle.loads(pickle.dumps(ctrl))
    np.testing.assert_array_equal(back.torque(q, qd, 0.001, f), ctrl.torque(q, qd, 0.001, f))
