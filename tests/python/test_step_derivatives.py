"""``Simulation.step_derivatives`` (docs/derivatives.md §8): the Jacobians of one open-loop step
of the closed-chain simulator against central differences of that same step, the state it
reaches against ``Simulation.step``, and bad input.

Step rule of the differences: ``h = 1e-6 · max(1, |z_j|)`` for each entry ``z_j`` of
``(q, q̇, u)``; the Jacobians must agree within 1e-5 of the largest entry of each matrix.
"""

from __future__ import annotations

import numpy as np
import pytest

import chaindyn
import twopandas

N = 14


def _sim(integrator: str, damping=None) -> chaindyn.Simulation:
    return chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(N), q0=twopandas.q0(), integrator=integrator,
                               damping=damping)


def _state(sim: chaindyn.Simulation, seed: int):
    """A closed state: the simulation's own after a few steps from a random velocity."""
    rng = np.random.default_rng(seed)
    qd0 = rng.uniform(-0.5, 0.5, N)
    s = chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(N), q0=sim.q, qd0=qd0)
    return s.q.copy(), s.qd.copy(), rng.uniform(-5.0, 5.0, N)


def _central(sim, q, qd, u):
    z = np.concatenate([q, qd, u])
    out = np.zeros((2 * N, 3 * N))
    for j in range(3 * N):
        h = 1e-6 * max(1.0, abs(z[j]))
        rows = []
        for sign in (1.0, -1.0):
            zz = z.copy()
            zz[j] += sign * h
            d = sim.step_derivatives(zz[2 * N:], q=zz[:N], qd=zz[N:2 * N])
            rows.append(np.concatenate([d["q"], d["qd"]]))
        out[:, j] = (rows[0] - rows[1]) / (2 * h)
    return out[:, :2 * N], out[:, 2 * N:]


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
@pytest.mark.parametrize("damped", [False, True])
def test_step_jacobians_match_central_differences(integrator, damped):
    sim = _sim(integrator, damping=np.full(N, 0.3) if damped else None)
    q, qd, u = _state(sim, 3 if damped else 4)
    d = sim.step_derivatives(u, q=q, qd=qd)
    assert d["dx_dx"].shape == (2 * N, 2 * N) and d["dx_du"].shape == (2 * N, N)
    fx, fu = _central(sim, q, qd, u)
    for name, a, fd in (("dx_dx", d["dx_dx"], fx), ("dx_du", d["dx_du"], fu)):
        err = np.abs(a - fd).max()
        assert err <= 1e-5 * np.abs(fd).max(), f"{name}: error {err:.3e} against {np.abs(fd).max():.3e}"


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_step_derivatives_reach_the_step_bit_for_bit(integrator):
    # A zero-torque simulation: its step holds u = 0.
    sim = _sim(integrator)
    sim.step()
    for _ in range(3):
        t, q = sim.time, sim.q.copy()
        d = sim.step_derivatives(np.zeros(N))
        assert sim.time == t and np.array_equal(sim.q, q)
        sim.step()
        assert np.array_equal(sim.q, d["q"]) and np.array_equal(sim.qd, d["qd"])


def test_step_derivatives_clip_at_the_effort_limits():
    sim = _sim("rk4")
    u = np.zeros(N)
    u[3] = 1e4
    d = sim.step_derivatives(u)
    assert np.all(d["dx_du"][:, 3] == 0.0) and np.abs(d["dx_du"][:, 2]).max() > 0.0


def test_step_derivatives_refuse_bad_input():
    sim = _sim("rk4")
    with pytest.raises(ValueError, match="tau"):
        sim.step_derivatives(np.zeros(N - 1))
    with pytest.raises(ValueError, match="qd"):
        sim.step_derivatives(np.zeros(N), qd=np.zeros(3))
    u = np.zeros(N)
    u[5] = np.nan
    with pytest.raises(ValueError, match="tau contains a non-finite value"):
        sim.step_derivatives(u)
    # Far from the closed chain: the closure error before the projection is beyond its maximum.
    q = sim.q.copy()
    q[0] += 0.1
    with pytest.raises(chaindyn.SimulationError, match="closure"):
        sim.step_derivatives(np.zeros(N), q=q)


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_the_linear_prediction_is_second_order(integrator):
    # Tolerance 1e-14 (docs/derivatives.md §8.2): the projected step's offset from the manifold
    # does not shrink with δ; the default 1e-12 is the size of the second-order term here.
    sim = chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(N), q0=twopandas.q0(), integrator=integrator,
                              projection_tol=1e-14)
    q, qd, u = _state(sim, 5)
    d = sim.step_derivatives(u, q=q, qd=qd)
    x1 = np.concatenate([d["q"], d["qd"]])
    jac = np.hstack([d["dx_dx"], d["dx_du"]])
    rng = np.random.default_rng(6)
    z = np.concatenate([q, qd, u])
    for _ in range(3):
        direction = rng.uniform(-1.0, 1.0, 3 * N)
        direction /= np.linalg.norm(direction)
        res = []
        for size in (1e-6, 5e-7):
            zz = z + size * direction
            m = sim.step_derivatives(zz[2 * N:], q=zz[:N], qd=zz[N:2 * N])
            res.append(np.linalg.norm(np.concatenate([m["q"], m["qd"]]) - x1 - jac @ (size * direction)))
        assert 3.0 <= res[0] / res[1] <= 5.0, res


def test_the_batch_is_the_single_calls():
    sim = _sim("rk4", damping=np.full(N, 0.3))
    rows = [_state(sim, s) for s in (7, 8, 9)]
    q, qd, u = (np.stack([r[k] for r in rows]) for k in range(3))
    for threads in (1, 2):
        out = sim.step_derivatives_batch(u, q, qd, threads=threads)
        assert out["dx_dx"].shape == (3, 2 * N, 2 * N) and out["dx_du"].shape == (3, 2 * N, N)
        for b in range(3):
            d = sim.step_derivatives(u[b], q=q[b], qd=qd[b])
            for key in ("q", "qd", "dx_dx", "dx_du"):
                assert np.array_equal(out[key][b], d[key]), (key, b)
    far = q.copy()
    far[1, 0] += 0.1
    with pytest.raises(chaindyn.SimulationError, match="row 1") as e:
        sim.step_derivatives_batch(u, far, qd)
    assert e.value.row == 1


def test_the_batch_raises_the_single_calls_exception_for_a_failure_at_a_state():
    # Both arms straight up: A* loses rank inside the step. The single call raises a
    # SimulationError (with the record, the closed-chain failure as its cause); the batch the
    # same, naming the row.
    sim = chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(N), q0=twopandas.q0(), max_closure_error=100.0)
    singular = np.zeros(N)
    with pytest.raises(chaindyn.SimulationError, match="rank 5 < 6") as single:
        sim.step_derivatives(np.zeros(N), q=singular, qd=np.zeros(N))
    with pytest.raises(chaindyn.SimulationError, match=r"^row 1: at t = 0\.0000 s: .*rank 5 < 6") as batch:
        sim.step_derivatives_batch(np.zeros((2, N)), np.stack([sim.q, singular]), np.zeros((2, N)))
    assert type(batch.value) is type(single.value)
    assert batch.value.row == 1
    assert type(batch.value.__cause__) is type(single.value.__cause__) is chaindyn.DynamicsError
    assert len(batch.value.record) == len(single.value.record) == 0
    assert str(batch.value) == "row 1: " + str(single.value)
