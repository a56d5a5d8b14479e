"""``Simulation.controlled_step_derivatives`` (docs/derivatives.md §11): the Jacobians of one
closed-loop step with the decoupled controller attached, against central differences of the
controller's torque (a fresh copy per evaluation: ``Simulation.controller`` returns one)
followed by the simulator's open-loop step; the state it reaches against ``Simulation.step``;
the refusals.

Step rule of the differences: ``h = 1e-6 · max(1, |z_j|)`` for each entry ``z_j`` of the input
(q, q̇, a reference entry); the Jacobians must agree within 1e-5 of the largest entry of each
matrix (with a 1e-9 floor for a matrix that is zero to rounding).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import chaindyn
import twopandas

N = 14


def _controller(pose=None, eps=None, policy=False):
    start = twopandas.system().terms(twopandas.q0(), np.zeros(N)).object_pose
    target = start.copy()
    target[:3, :3] = twopandas.rot_z(math.radians(30.0)) @ start[:3, :3]
    target[2, 3] += 0.2
    g = twopandas.grasps()
    ctrl = chaindyn.DecoupledController(
        twopandas.system(0.5), "object", q0=twopandas.q0(),
        pose=pose if pose is not None else chaindyn.PoseReference.minimum_jerk(start, target, 0.0, 2.0),
        eps=eps if eps is not None else chaindyn.WrenchReference.squeeze(g[0][:3, 3], g[1][:3, 3], 20.0))
    if policy:
        ctrl.set_force_policy("friction", margin=0.1)
    return ctrl


def _sim(ctrl=None) -> chaindyn.Simulation:
    return chaindyn.Simulation(twopandas.system(0.5), ctrl if ctrl is not None else _controller(), q0=twopandas.q0())


def _check(name, a, fd):
    err = np.abs(a - fd).max()
    assert err <= 1e-5 * np.abs(fd).max() + 1e-9, f"{name}: error {err:.3e} against {np.abs(fd).max():.3e}"


def _closed_loop(sim, ctrl, q, qd):
    tau = ctrl.torque(q, qd, sim.time)
    d = sim.step_derivatives(tau, q=q, qd=qd)
    return np.concatenate([d["q"], d["qd"]])


def _central(z, f):
    cols = []
    for j in range(len(z)):
        h = 1e-6 * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        cols.append((f(zp) - f(zm)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_closed_loop_jacobians_match_central_differences(integrator):
    sim = chaindyn.Simulation(twopandas.system(0.5), _controller(), q0=twopandas.q0(), integrator=integrator,
                              qd0=np.zeros(N))
    q, qd = sim.q.copy(), sim.qd.copy()
    rng = np.random.default_rng(5)
    qd = twopandas.system(0.5).project_velocity(q, rng.uniform(-0.3, 0.3, N))
    d = sim.controlled_step_derivatives(q=q, qd=qd)
    assert d["dx_dx"].shape == (2 * N, 2 * N) and d["dx_dref"].shape == (2 * N, 24)
    assert d["dtau_dx"].shape == (N, 2 * N) and d["dx_dintegral"].shape == (2 * N, 6)
    np.testing.assert_array_equal(d["tau"], sim.controller.torque(q, qd, sim.time))
    x = np.concatenate([q, qd])
    fx = _central(x, lambda x: _closed_loop(sim, sim.controller, x[:N], x[N:]))
    _check("dx_dx", d["dx_dx"], fx)
    ft = _central(x, lambda x: sim.controller.torque(x[:N], x[N:], sim.time))
    _check("dtau_dx", d["dtau_dx"], ft)
    # The pose references' position and orientation (a hold pose, so no twist or acceleration)
    # and eps_ref (object frame), through controllers built with the perturbed references.
    start = twopandas.system().terms(twopandas.q0(), np.zeros(N)).object_pose

    def held(v):
        p = start.copy()
        p[:3, 3] += v[:3]
        th = np.linalg.norm(v[3:])
        if th > 0:
            k = v[3:] / th
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            p[:3, :3] = (np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K) @ start[:3, :3]
        return _controller(pose=chaindyn.PoseReference.hold(p))

    base = chaindyn.Simulation(twopandas.system(0.5), held(np.zeros(6)), q0=twopandas.q0(), integrator=integrator)
    dh = base.controlled_step_derivatives(q=q, qd=qd)
    fr = _central(np.zeros(6), lambda v: held(v).torque(q, qd, base.time))
    _check("dtau_dref (pose)", dh["dtau_dref"][:, :6], fr)
    eps0 = np.array([0.0, 20.0, 0.0, 0.0, 0.0, 0.5])
    withe = chaindyn.Simulation(twopandas.system(0.5), _controller(eps=chaindyn.WrenchReference.constant(eps0)),
                                q0=twopandas.q0(), integrator=integrator)
    de = withe.controlled_step_derivatives(q=q, qd=qd)
    fe = _central(eps0, lambda e: _controller(eps=chaindyn.WrenchReference.constant(e)).torque(q, qd, withe.time))
    _check("dtau_dref (eps_ref)", de["dtau_dref"][:, 18:], fe)
    np.testing.assert_allclose(d["dx_dx"], d["dx_dx_open"] + d["dx_du"] @ d["dtau_dx"], rtol=0, atol=1e-12)


def test_the_state_is_the_simulators_step_bit_for_bit_mid_run():
    sim = _sim()
    for _ in range(30):
        sim.step()
    q, qd, t = sim.q.copy(), sim.qd.copy(), sim.time
    d = sim.controlled_step_derivatives()
    np.testing.assert_array_equal(sim.q, q)
    assert sim.time == t
    sim.step()
    np.testing.assert_array_equal(sim.q, d["q"])
    np.testing.assert_array_equal(sim.qd, d["qd"])


def test_refusals():
    sim = _sim()
    sim.run(0.01)  # ends with the final state evaluated, its integral increment taken
    with pytest.raises(chaindyn.SimulationError, match="already evaluated"):
        sim.controlled_step_derivatives()
    sim.step()
    sim.controlled_step_derivatives()
    zero = chaindyn.Simulation(twopandas.system(0.5), chaindyn.ZeroTorque(N), q0=twopandas.q0())
    with pytest.raises(chaindyn.SimulationError, match="decoupled"):
        zero.controlled_step_derivatives()
    with pytest.raises(chaindyn.SimulationError, match="force policy"):
        _sim(_controller(policy=True)).controlled_step_derivatives()
    with pytest.raises(ValueError):
        sim.controlled_step_derivatives(q=np.zeros(3))
