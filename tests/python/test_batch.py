"""The batch API from Python: `Arm.forward_dynamics_batch`, `rnea_batch`, `mass_matrix_batch`,
`DualArm.forward_dynamics_batch`, `Simulation.run_batch` and `chaindyn.run_simulations`.
Shapes; every row exactly equal to the single-state call; any array layout or dtype; the
`threads` argument; bad shapes and non-finite entries (ValueError naming the row); a failing
row or run (a chaindyn exception naming it); the GIL released during a batch."""

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import chaindyn
import twopandas
from test_contact_sim import task as contact_task

MODELS = Path(__file__).resolve().parents[2] / "models"
N = 14


@pytest.fixture(scope="module")
def arm():
    return twopandas.panda(0.0, 0.0)


def _states(rng, b, n, scale=(2.0, 2.0, 5.0)):
    return tuple(rng.uniform(-s, s, (b, n)) for s in scale)


# --- one arm ----------------------------------------------------------------------------

@pytest.mark.parametrize("b", [0, 1, 2, 7, 33])
def test_arm_batches_equal_the_single_calls_exactly(arm, b):
    n = arm.dof
    Q, V, U = _states(np.random.default_rng(b), b, n)
    qdd = arm.forward_dynamics_batch(Q, V, U)
    tau = arm.rnea_batch(Q, V, U)
    M = arm.mass_matrix_batch(Q)
    assert qdd.shape == (b, n) and tau.shape == (b, n) and M.shape == (b, n, n)
    for x in (qdd, tau, M):
        assert x.dtype == np.float64 and x.flags.c_contiguous
    for i in range(b):
        np.testing.assert_array_equal(qdd[i], arm.forward_dynamics(Q[i], V[i], U[i]))
        np.testing.assert_array_equal(tau[i], arm.rnea(Q[i], V[i], U[i]))
        np.testing.assert_array_equal(M[i], arm.mass_matrix(Q[i]))
    # Inverse of forward dynamics, row by row.
    if b:
        np.testing.assert_allclose(arm.rnea_batch(Q, V, qdd), U, atol=1e-9)


def test_any_layout_and_dtype_is_accepted(arm):
    n = arm.dof
    Q, V, U = _states(np.random.default_rng(5), 6, n)
    want = arm.forward_dynamics_batch(Q, V, U)
    views = [
        (np.asfortranarray(Q), np.asfortranarray(V), np.asfortranarray(U)),
        (np.ascontiguousarray(Q.T).T, V.copy(order="F"), U),
        (np.repeat(Q, 2, axis=0)[::2], V, U),                       # strided rows
        (Q.tolist(), V.tolist(), U.tolist()),                        # nested lists
    ]
    for q, v, u in views:
        np.testing.assert_array_equal(arm.forward_dynamics_batch(q, v, u), want)
    # float32 and integer arrays are converted (float32 rounds the values themselves).
    Q32 = Q.astype(np.float32)
    np.testing.assert_array_equal(arm.forward_dynamics_batch(Q32, V, U), arm.forward_dynamics_batch(Q32.astype(np.float64), V, U))
    Z = np.zeros((3, n), dtype=np.int64)
    np.testing.assert_array_equal(arm.rnea_batch(Z, Z, Z), np.tile(arm.gravity_torques(np.zeros(n)), (3, 1)))


@pytest.mark.parametrize("threads", [None, 1, 2, 3, 8])
def test_threads_do_not_change_a_bit(arm, threads):
    n = arm.dof
    Q, V, U = _states(np.random.default_rng(8), 41, n)
    np.testing.assert_array_equal(arm.forward_dynamics_batch(Q, V, U, threads=threads), arm.forward_dynamics_batch(Q, V, U, threads=1))
    np.testing.assert_array_equal(arm.rnea_batch(Q, V, U, threads=threads), arm.rnea_batch(Q, V, U))
    np.testing.assert_array_equal(arm.mass_matrix_batch(Q, threads=threads), arm.mass_matrix_batch(Q))


def test_bad_batches_raise_value_errors_naming_the_argument(arm):
    n = arm.dof
    Q, V, U = _states(np.random.default_rng(9), 5, n)
    cases = [
        ((Q[0], V[0], U[0]), r"q: expected shape \(B, 7\), got \(7,\)"),
        ((Q, V[:, :6], U), r"qd: expected shape \(B, 7\), got \(5, 6\)"),
        ((Q, V, U[None]), r"tau: expected shape \(B, 7\), got \(1, 5, 7\)"),
        ((Q, V[:4], U), r"qd: expected 5 rows like q, got 4"),
        ((Q, V, np.zeros((0, n))), r"tau: expected 5 rows like q, got 0"),
        ((Q, V, "abc"), r"tau: expected an array of floats"),
    ]
    for args, match in cases:
        with pytest.raises(ValueError, match=match):
            arm.forward_dynamics_batch(*args)
    bad = Q.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match=r"q contains a non-finite value \(NaN at row 3, column 2\)"):
        arm.forward_dynamics_batch(bad, V, U)
    bad = V.copy()
    bad[4, 6] = np.inf
    with pytest.raises(ValueError, match=r"qdd contains a non-finite value \(inf at row 4, column 6\)"):
        arm.rnea_batch(Q, Q, bad)
    for threads in (0, -2):
        with pytest.raises(ValueError, match=rf"threads: expected an integer ≥ 1 or None, got {threads}"):
            arm.mass_matrix_batch(Q, threads=threads)
    with pytest.raises(TypeError):
        arm.mass_matrix_batch(Q, threads=1.5)


# --- two arms holding a box -------------------------------------------------------------

def _closed_states(sys, rng, b):
    q0 = twopandas.q0()
    Q, V = np.empty((b, N)), np.empty((b, N))
    for i in range(b):
        Q[i] = sys.project(q0 + rng.uniform(-0.1, 0.1, N), tol=1e-13)
        V[i] = sys.project_velocity(Q[i], rng.uniform(-1.0, 1.0, N))
    return Q, V, rng.uniform(-20.0, 20.0, (b, N))


@pytest.mark.parametrize("b", [0, 1, 6])
def test_dual_arm_batch_equals_the_single_calls_exactly(b):
    sys = twopandas.system(0.4)
    Q, V, T = _closed_states(sys, np.random.default_rng(20 + b), b)
    r = sys.forward_dynamics_batch(Q, V, T)
    assert isinstance(r, chaindyn.DualArmDynamics)
    assert r.qdd.shape == (b, N)
    for name in ("eps", "Y", "f1", "f2"):
        assert getattr(r, name).shape == (b, 6), name
    for i in range(b):
        one = sys.forward_dynamics(Q[i], V[i], T[i])
        for name in ("qdd", "eps", "Y", "f1", "f2"):
            np.testing.assert_array_equal(getattr(r, name)[i], getattr(one, name), err_msg=f"{name}, row {i}")
    r2 = sys.forward_dynamics_batch(Q, V, T, threads=2)
    np.testing.assert_array_equal(r2.qdd, r.qdd)
    np.testing.assert_array_equal(r2.f2, r.f2)
    assert "DualArmDynamics(" in repr(r)
    with pytest.raises(ValueError, match=r"q: expected shape \(B, 14\), got \(3, 7\)"):
        sys.forward_dynamics_batch(np.zeros((3, 7)), np.zeros((3, 14)), np.zeros((3, 14)))


def _stretched_pandas():
    """Both Pandas stretched out at q = 0 (joints 1, 3, 5 in line), bases facing each other
    (yaw ±π/2): each arm loses the rotation about world y, so A* has rank 5 at q = 0. The
    grasps close the chain there."""
    a1, a2 = twopandas.panda(-0.75, math.pi / 2), twopandas.panda(0.75, -math.pi / 2)
    X1, X2 = a1.fk(np.zeros(7)), a2.fk(np.zeros(7))
    Xo = np.eye(4)
    Xo[:3, 3] = 0.5 * (X1[:3, 3] + X2[:3, 3])
    grasps = [np.linalg.solve(Xo, X1), np.linalg.solve(Xo, X2)]
    return chaindyn.DualArm(a1, a2, chaindyn.RigidObject(1.0, np.diag([0.02, 0.01, 0.02]), grasps))


def test_a_failing_dual_arm_row_raises_dynamics_error_naming_the_row():
    sys = _stretched_pandas()
    regular = sys.project(np.full(N, 0.3))
    Q = np.array([regular, regular, np.zeros(N), regular, np.zeros(N)])
    V = np.zeros((5, N))
    T = np.tile(np.linspace(-1.0, 1.0, N), (5, 1))
    with pytest.raises(chaindyn.DynamicsError, match=r"A\* has rank 5 < 6") as single:
        sys.forward_dynamics(Q[2], V[2], T[2])
    for threads in (None, 1, 2, 4):
        with pytest.raises(chaindyn.DynamicsError) as info:
            sys.forward_dynamics_batch(Q, V, T, threads=threads)
        assert str(info.value) == f"row 2: {single.value}"
        assert info.value.row == 2
    # The regular rows alone are fine.
    r = sys.forward_dynamics_batch(Q[[0, 1, 3]], V[:3], T[:3])
    np.testing.assert_array_equal(r.qdd[2], sys.forward_dynamics(regular, V[0], T[0]).qdd)


# --- the GIL ----------------------------------------------------------------------------

def test_a_batch_releases_the_gil_and_the_arm_stays_usable():
    sys = twopandas.system()
    Q, V, T = _closed_states(sys, np.random.default_rng(30), 4)
    # Size the batch from a measured rate so that it runs ≈ 0.5 s on one thread, whatever the
    # machine's speed or load: the 20 ms pause below is then small beside the run.
    probe = [np.tile(x, (2000, 1)) for x in (Q, V, T)]
    t0 = time.perf_counter()
    sys.forward_dynamics_batch(*probe, threads=1)
    per_row = (time.perf_counter() - t0) / 8000
    reps = int(min(max(0.5 / per_row / 4, 6000), 500_000))
    Q, V, T = (np.tile(x, (reps, 1)) for x in (Q, V, T))
    times, results = {}, {}
    started = threading.Event()

    def work():
        times["start"] = time.perf_counter()
        started.set()
        results["batch"] = sys.forward_dynamics_batch(Q, V, T, threads=1)
        times["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    worker.start()
    started.wait()
    time.sleep(0.02)
    times["main"] = time.perf_counter()        # needs the GIL: only now if the batch released it
    # The same DualArm object is usable meanwhile (its single-state calls have their own workspace).
    one = sys.forward_dynamics(Q[1], V[1], T[1])
    times["single"] = time.perf_counter()
    worker.join()
    run = times["end"] - times["start"]
    assert run > 0.2, run
    assert times["single"] - times["start"] < 0.5 * run, times
    np.testing.assert_array_equal(results["batch"].qdd[1::4], np.tile(one.qdd, (reps, 1)))


def test_two_threads_run_batches_at_once_and_both_are_right(arm):
    n = arm.dof
    rng = np.random.default_rng(31)
    inputs = [_states(rng, 3000, n) for _ in range(2)]
    want = [arm.forward_dynamics_batch(*x, threads=1) for x in inputs]
    got = [None, None]

    def work(k):
        got[k] = arm.forward_dynamics_batch(*inputs[k])

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(2):
        np.testing.assert_array_equal(got[k], want[k])


# --- simulations ------------------------------------------------------------------------

def _lift_controller(mass=twopandas.MASS):
    start = twopandas.system().terms(twopandas.q0(), np.zeros(N)).object_pose
    target = start.copy()
    target[:3, :3] = twopandas.rot_z(math.radians(30.0)) @ start[:3, :3]
    target[2, 3] += 0.2
    g = twopandas.grasps()
    return chaindyn.DecoupledController(
        twopandas.system(0.5, mass=mass), "object", q0=twopandas.q0(),
        pose=chaindyn.PoseReference.minimum_jerk(start, target, 0.0, 2.0),
        eps=chaindyn.WrenchReference.squeeze(g[0][:3, 3], g[1][:3, 3], 20.0))


def _initial_states(b):
    rng = np.random.default_rng(40)
    sys = twopandas.system()
    return np.array([sys.project(twopandas.q0() + rng.uniform(-0.02, 0.02, N)) for _ in range(b)])


def test_run_batch_equals_separate_simulations():
    plant, ctrl = twopandas.system(0.5), _lift_controller()
    sim = chaindyn.Simulation(plant, ctrl, dt=1e-3, record_every=2)
    Q0 = _initial_states(3)
    QD0 = np.zeros((3, N))
    QD0[1, 0] = 0.05
    out = sim.run_batch(Q0, 0.03, qd0=QD0)
    K = 16   # 30 steps recorded every 2nd: the states after 0, 2, ..., 30 steps
    assert out["t"].shape == (3, K) and out["q"].shape == (3, K, N) and out["object_pose"].shape == (3, K, 4, 4)
    assert out["eps"].shape == (3, K, 6) and out["saturated"].shape == (3, K) and out["saturated"].dtype == np.int64
    assert sim.time == 0.0 and len(sim.record) == 0           # the template does not move
    for b in range(3):
        alone = chaindyn.Simulation(plant, ctrl, dt=1e-3, record_every=2, q0=Q0[b], qd0=QD0[b]).run(0.03).to_dict()
        assert set(alone) == set(out)
        for name, value in alone.items():
            np.testing.assert_array_equal(out[name][b], value, err_msg=f"{name}, run {b}")
    again = sim.run_batch(Q0, 0.03, qd0=QD0, threads=1)
    for name in out:
        np.testing.assert_array_equal(again[name], out[name], err_msg=name)
    # No initial velocity given: zeros; no rows: empty channels.
    np.testing.assert_array_equal(sim.run_batch(Q0[:1], 0.01)["q"][0], chaindyn.Simulation(plant, ctrl, record_every=2, q0=Q0[0]).run(0.01).q)
    empty = sim.run_batch(np.zeros((0, N)), 0.01)
    assert empty["q"].shape == (0, 0, N)
    with pytest.raises(ValueError, match=r"qd0: expected 3 rows like q0, got 2"):
        sim.run_batch(Q0, 0.01, qd0=QD0[:2])
    with pytest.raises(ValueError, match=r"duration: expected a finite value ≥ 0"):
        sim.run_batch(Q0, -1.0)


def test_run_batch_uses_the_controller_as_given_not_its_state_after_a_run():
    plant, ctrl = twopandas.system(0.5), _lift_controller()
    sim = chaindyn.Simulation(plant, ctrl)
    before = sim.run_batch(_initial_states(2), 0.01)
    sim.run(0.05)                                # the simulation's own controller integrates
    after = sim.run_batch(_initial_states(2), 0.01)
    np.testing.assert_array_equal(after["tau"], before["tau"])


def test_a_diverging_run_of_a_batch_names_the_run():
    sim = chaindyn.Simulation(twopandas.system(), _lift_controller(), max_closure_error=1e-300)
    with pytest.raises(chaindyn.SimulationError, match=r"^run 0: simulation diverged at t = 0\.0010 s") as info:
        sim.run_batch(_initial_states(2), 0.01)
    assert info.value.index == 0
    assert isinstance(info.value.record, chaindyn.SimulationRecord) and len(info.value.record) == 1


def _scenarios():
    """Two closed-chain runs (box of 2 kg and 3 kg in the plant, the controller's model 2 kg),
    one that diverges at once, and a contact run."""
    Q0 = _initial_states(2)
    return [
        chaindyn.Simulation(twopandas.system(0.5), _lift_controller(), q0=Q0[0]),
        chaindyn.Simulation(twopandas.system(0.5, mass=3.0), _lift_controller(), q0=Q0[1]),
        chaindyn.Simulation(twopandas.system(0.5), _lift_controller(), max_closure_error=1e-300),
        contact_task("fixed"),  # a Panda pressing its flat tool on a fixed table, sliding along a 5 cm circle
    ]


def _assert_records_equal(a, b, what):
    da, db = a.to_dict(), b.to_dict()
    assert set(da) == set(db)
    for name in da:
        np.testing.assert_array_equal(da[name], db[name], err_msg=f"{what}: {name}")


def test_run_simulations_runs_each_as_if_alone():
    duration = 0.02
    alone = _scenarios()
    expected = []
    for s in alone:
        try:
            expected.append(s.run(duration))
        except chaindyn.SimulationError as e:
            expected.append(e)
    assert isinstance(expected[2], chaindyn.SimulationError)
    for threads in (None, 1, 3):
        sims = _scenarios()
        got = chaindyn.run_simulations(sims, duration, threads=threads, on_error="return")
        assert len(got) == 4
        assert isinstance(got[0], chaindyn.SimulationRecord) and isinstance(got[3], chaindyn.ContactRecord)
        for i in (0, 1, 3):
            _assert_records_equal(got[i], expected[i], f"run {i}, {threads} threads")
            assert sims[i].time == pytest.approx(alone[i].time)
        np.testing.assert_array_equal(sims[0].q, alone[0].q)
        err = got[2]
        assert isinstance(err, chaindyn.SimulationError) and err.index == 2
        assert str(err) == f"run 2: {expected[2]}"
        _assert_records_equal(err.record, expected[2].record, "the diverged run")
    # The heavier box needs other torques: the runs really differ.
    assert not np.array_equal(expected[0].tau, expected[1].tau)


def test_run_simulations_raises_for_the_first_failing_run():
    sims = _scenarios()
    with pytest.raises(chaindyn.SimulationError, match=r"^run 2: simulation diverged") as info:
        chaindyn.run_simulations(sims, 0.01)
    assert info.value.index == 2
    # Every run was done all the same.
    assert sims[0].time == pytest.approx(0.01) and sims[3].steps == 10
    assert chaindyn.run_simulations([], 1.0) == []


def test_run_simulations_bad_arguments():
    sim = chaindyn.Simulation(twopandas.system(), _lift_controller())
    with pytest.raises(ValueError, match=r"simulations\[1\]: already in use"):
        chaindyn.run_simulations([sim, sim], 0.01)
    with pytest.raises(TypeError, match=r"simulations\[1\]: expected a chaindyn.Simulation or chaindyn.ContactSimulation, got int"):
        chaindyn.run_simulations([sim, 3], 0.01)
    with pytest.raises(TypeError, match="simulations: expected a sequence"):
        chaindyn.run_simulations(5, 0.01)
    with pytest.raises(ValueError, match="on_error: expected 'raise' or 'return', got 'ignore'"):
        chaindyn.run_simulations([sim], 0.01, on_error="ignore")
    with pytest.raises(ValueError, match="threads: expected an integer ≥ 1 or None, got 0"):
        chaindyn.run_simulations([sim], 0.01, threads=0)
    assert sim.time == 0.0
