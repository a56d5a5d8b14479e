"""The closed-chain simulation from Python (docs/theory.md §7): two Pandas lift and turn a box while
squeezing it, the record's shapes and dtypes and its consistency with the plant, the
controller's copy inside the simulation, robustness to a wrong object mass, energy
conservation of the free chain, a diverging run (SimulationError with the partial record),
the GIL released during a run, and bad options (ValueError naming the argument)."""

import math
import threading
import time

import numpy as np
import pytest

import chaindyn
import twopandas

N = 14


def _start_pose():
    return twopandas.system().terms(twopandas.q0(), np.zeros(N)).object_pose


def _lift_target(start):
    """0.2 m up and 30° about the vertical."""
    X = start.copy()
    X[:3, :3] = twopandas.rot_z(math.radians(30.0)) @ start[:3, :3]
    X[2, 3] += 0.2
    return X


def _squeeze(newtons):
    g = twopandas.grasps()
    return chaindyn.WrenchReference.squeeze(g[0][:3, 3], g[1][:3, 3], newtons)


def _angle(R):
    return math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))


def _position_and_angle_errors(rec, rows):
    e = rec.pose_error[rows]
    return np.linalg.norm(e[:, :3], axis=1).max(), math.degrees(np.linalg.norm(e[:, 3:], axis=1).max())


def test_two_pandas_lift_and_turn_a_box_while_squeezing():
    plant = twopandas.system(0.5)
    q0 = twopandas.q0()
    start = _start_pose()
    target = _lift_target(start)
    ctrl = chaindyn.DecoupledController(
        twopandas.system(0.5), "object", q0=q0,
        pose=chaindyn.PoseReference.minimum_jerk(start, target, 0.0, 2.0),
        eps=_squeeze(20.0))
    sim = chaindyn.Simulation(plant, ctrl, dt=1e-3, integrator="rk4")
    rec = sim.run(3.0)
    K = 3001   # 3000 steps: the state at the start of each, then the final state
    assert sim.time == pytest.approx(3.0, abs=1e-12)
    assert len(rec) == K and rec.dof == N

    # Shapes and dtypes.
    shapes = {"t": (K,), "q": (K, N), "qd": (K, N), "tau": (K, N), "object_pose": (K, 4, 4),
              "object_twist": (K, 6), "eps": (K, 6), "eps_ref": (K, 6), "f": (K, 2, 6),
              "y": (K, 6), "c1": (K,), "c": (K, 2), "closure_error": (K, 6), "energy": (K,), "pose_error": (K, 6),
              "saturated": (K,), "limits": (K, N), "grasp_margin": (K, 2), "grasp_binding": (K, 2),
              "grasp_normal": (K, 2), "grasp_cop": (K, 2, 2), "force_policy": (K,), "grasp_slip_distance": (K, 2),
              "grasp_slip_angle": (K, 2), "grasp_relative_twist": (K, 2, 6), "grasp_contact_mode": (K, 2, 4)}
    channels = rec.to_dict()
    assert set(channels) == set(shapes)
    # Arms 1 and 2's wrenches, as before the k-arm channel: views of it.
    assert rec.f1.shape == rec.f2.shape == (K, 6)
    np.testing.assert_array_equal(rec.f1, rec.f[:, 0])
    np.testing.assert_array_equal(rec.f2, rec.f[:, 1])
    np.testing.assert_array_equal(rec.c, np.stack([rec.c1, 1.0 - rec.c1], axis=1))
    for name, shape in shapes.items():
        a = getattr(rec, name)
        assert isinstance(a, np.ndarray) and a.shape == shape, (name, a.shape)
        assert a.dtype == {"saturated": np.int64, "limits": np.uint8, "grasp_binding": np.uint8, "force_policy": np.uint8, "grasp_contact_mode": np.uint8}.get(name, np.float64), (name, a.dtype)
        assert channels[name] is a
        # Rigid grasps have no margin (+inf) and nothing binds (0).
        assert np.all(np.isfinite(a)) if name != "grasp_margin" else np.all(a == np.inf), name
    assert np.all(rec.grasp_binding == 0)
    np.testing.assert_allclose(np.diff(rec.t), 1e-3, rtol=1e-9)
    assert rec.t[0] == 0.0 and np.all(rec.c1 == 0.5)

    # At the end (after 1 s of hold): pose error < 1 mm and 0.1°, the object 0.2 m up and
    # turned by 30°.
    last_half_second = rec.t >= 2.5
    ep, ea = _position_and_angle_errors(rec, last_half_second)
    assert ep < 1e-3 and ea < 0.1, (ep, ea)
    X = rec.object_pose[-1]
    assert abs(X[2, 3] - start[2, 3] - 0.2) < 1e-3
    assert abs(math.degrees(_angle(X[:3, :3] @ start[:3, :3].T)) - 30.0) < 0.1

    # The 20 N squeeze is held within 1 % over the hold.
    hold = rec.t >= 2.0
    squeeze_error = np.linalg.norm(rec.eps[hold] - rec.eps_ref[hold], axis=1).max() / 20.0
    assert squeeze_error < 0.01, squeeze_error
    np.testing.assert_allclose(np.linalg.norm(rec.eps_ref[:, :3], axis=1), 20.0, rtol=1e-12)
    # The closed chain stays closed.
    assert np.linalg.norm(rec.closure_error, axis=1).max() < 1e-6

    # The record against the plant: object pose from arm 1, the object wrench Y = L1 f1 + L2 f2,
    # ε = L2 f2 − c2 Y, and the reference turned with the object.
    for k in [0, 1234, K - 1]:
        t = plant.terms(rec.q[k], rec.qd[k])
        np.testing.assert_allclose(rec.object_pose[k], t.object_pose, atol=1e-12)
        np.testing.assert_allclose(rec.object_twist[k], t.object_twist, atol=1e-10)
        Y = t.L[0] @ rec.f1[k] + t.L[1] @ rec.f2[k]
        np.testing.assert_allclose(rec.y[k], Y, atol=1e-8)
        np.testing.assert_allclose(rec.eps[k], t.L[1] @ rec.f2[k] - 0.5 * Y, atol=1e-8)
        R = rec.object_pose[k][:3, :3]
        np.testing.assert_allclose(rec.eps_ref[k][:3], R @ _squeeze(20.0)[:3], atol=1e-12)

    # The simulation ran its own copy of the controller: the one given is untouched.
    assert ctrl.last is None
    d = sim.controller.last
    # The controller's last evaluation is the final state's (the record's last row).
    assert d.time == pytest.approx(3.0, abs=1e-9)
    np.testing.assert_allclose(d.reference_pose, target, atol=1e-14)
    assert "Simulation(time=3.0000" in repr(sim) and "steps=3001" in repr(rec)


def test_the_simulations_controller_can_be_replaced_mid_run():
    # A 0.1 m step in the object reference after 0.5 s of hold: the object follows and ε
    # barely changes (the cross-talk check of the issue, driven from Python).
    q0 = twopandas.q0()
    ctrl = chaindyn.DecoupledController(twopandas.system(), q0=q0, kp=25.0, kd=10.0, eps=_squeeze(20.0))
    sim = chaindyn.Simulation(twopandas.system(), ctrl)
    sim.run(0.5)
    moved = _start_pose()
    moved[2, 3] += 0.1
    c = sim.controller
    c.pose = chaindyn.PoseReference.hold(moved)
    sim.controller = c   # a copy of c is installed
    c.pose = chaindyn.PoseReference.hold(_start_pose())   # no effect on the simulation
    rec = sim.run(1.5)
    assert len(rec) == 2001
    rose = rec.object_pose[-1][2, 3] - rec.object_pose[0][2, 3]
    assert abs(rose - 0.1) < 1e-3, rose
    assert np.linalg.norm(rec.eps - rec.eps_ref, axis=1).max() < 0.1
    # Replacing it with a ZeroTorque is allowed, then the record shows no pose error.
    sim.controller = chaindyn.ZeroTorque(N)
    assert isinstance(sim.controller, chaindyn.ZeroTorque)
    sim.step()
    assert not sim.record.pose_error[-1].any()


def test_integral_action_recovers_the_squeeze_with_a_wrong_object_mass():
    # The controller's model thinks the box is 20 % heavier than it is.
    q0 = twopandas.q0()
    ctrl = chaindyn.DecoupledController(twopandas.system(mass=2.4), q0=q0, eps=_squeeze(20.0))
    rec = chaindyn.Simulation(twopandas.system(), ctrl).run(3.0)
    err = np.linalg.norm(rec.eps - rec.eps_ref, axis=1) / 20.0
    # Measured: 3.2 % at first, within 1 % from t = 0.22 s on, 1e-8 at the end.
    assert err[0] > 0.02   # the model error shows at first
    assert np.all(err[rec.t >= 0.5] < 0.01)
    assert err[-1] < 1e-4


def test_free_closed_chain_conserves_energy():
    # τ = 0 (a ZeroTorque controller; a zero-gain decoupled controller still compensates the
    # dynamics), no gravity, no damping.
    plant = twopandas.system(gravity=(0.0, 0.0, 0.0))
    q0 = twopandas.q0()
    rng = np.random.default_rng(41)
    qd0 = plant.project_velocity(q0, rng.uniform(-0.5, 0.5, N))
    drifts = {}
    for integrator in ["rk4", "euler"]:
        sim = chaindyn.Simulation(plant, chaindyn.ZeroTorque(N), integrator=integrator, q0=q0, qd0=qd0,
                                  damping=np.zeros(N), record_every=10)
        rec = sim.run(2.0)
        assert len(rec) == 201 and sim.integrator == integrator
        assert not rec.tau.any() and not rec.saturated.any()
        drifts[integrator] = np.abs(rec.energy - rec.energy[0]).max() / rec.energy[0]
        assert rec.energy[0] > 0.01
        np.testing.assert_allclose(rec.qd[0], qd0, atol=1e-12)
    # Measured: RK4 ~3e-13, semi-implicit Euler ~1e-3 over 2 s at 1 kHz.
    assert drifts["rk4"] < 1e-9, drifts
    assert drifts["euler"] < 1e-2, drifts


def test_a_diverging_run_raises_with_its_partial_record():
    q0 = twopandas.q0()
    target = _start_pose()
    target[2, 3] += 1.0
    ctrl = chaindyn.DecoupledController(twopandas.system(), q0=q0, kp=1e9, kd=0.0,
                                        pose=chaindyn.PoseReference.hold(target))
    sim = chaindyn.Simulation(twopandas.system(), ctrl, dt=1e-2, torque_limits=False)
    with pytest.raises(chaindyn.SimulationError, match=r"diverged at t = \d+\.\d+ s") as info:
        sim.run(5.0)
    e = info.value
    assert isinstance(e, chaindyn.ChaindynError)
    rec = e.record
    assert isinstance(rec, chaindyn.SimulationRecord)
    assert 0 < len(rec) < 500
    assert rec.q.shape == (len(rec), N) and rec.closure_error.shape == (len(rec), 6)
    assert np.all(np.isfinite(rec.q))
    assert e.time == pytest.approx(rec.t[-1] + 1e-2, abs=1e-12)
    assert len(sim.record) == len(rec)
    # Stepping on raises again, each time with the record so far.
    with pytest.raises(chaindyn.SimulationError) as again:
        sim.step()
    assert isinstance(again.value.record, chaindyn.SimulationRecord)


def test_step_and_record_every():
    q0 = twopandas.q0()
    sim = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0),
                              dt=2e-3, integrator="euler", record_every=3)
    assert sim.time == 0.0 and len(sim.record) == 0 and sim.dt == 2e-3
    np.testing.assert_allclose(sim.q, q0, atol=1e-12)
    np.testing.assert_array_equal(sim.qd, np.zeros(N))
    for _ in range(7):
        sim.step()
    assert sim.time == pytest.approx(0.014, abs=1e-15)
    np.testing.assert_allclose(sim.record.t, [0.0, 0.006, 0.012], atol=1e-15)
    # Holding at q0 under gravity: the object stays put.
    assert np.linalg.norm(sim.q - q0) < 1e-6


def test_the_run_releases_the_gil():
    q0 = twopandas.q0()
    sim = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0))
    # Choose the duration from a measured rate so that the run takes ≈ 0.5 s on this machine.
    t0 = time.perf_counter()
    sim.run(0.5)
    rate = 0.5 / (time.perf_counter() - t0)          # simulated seconds per wall second
    duration = min(max(0.5 * rate, 5.0), 2000.0)
    times = {}
    started = threading.Event()

    def work():
        times["start"] = time.perf_counter()
        started.set()
        sim.run(duration)
        times["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    worker.start()
    started.wait()
    time.sleep(0.02)
    times["main"] = time.perf_counter()   # needs the GIL: only now if the run released it
    worker.join()
    run = times["end"] - times["start"]
    assert run > 0.2, run
    assert times["main"] - times["start"] < 0.5 * run, times


# --- bad options ------------------------------------------------------------------------

def test_bad_options():
    plant, q0 = twopandas.system(), twopandas.q0()
    ctrl = chaindyn.DecoupledController(twopandas.system(), q0=q0)
    for kwargs, match in [
        (dict(dt=0.0), "dt: expected a finite value > 0, got 0"),
        (dict(dt=-1e-3), "dt: expected a finite value > 0"),
        (dict(dt=math.nan), "dt: expected a finite value > 0"),
        (dict(integrator="midpoint"), "integrator: expected 'rk4' or 'euler', got 'midpoint'"),
        (dict(damping=np.zeros(13)), "damping: expected length 14, got 13"),
        (dict(damping=-np.ones(14)), "damping: expected values ≥ 0, got -1"),
        (dict(damping=[0.0] * 13 + [math.inf]), "damping contains a non-finite"),
        (dict(record_every=0), "record_every: expected an integer from 1 to 1000000000000, got 0"),
        (dict(q0=q0[:13]), "q0: expected length 14, got 13"),
        (dict(qd0=np.zeros(15)), "qd0: expected length 14, got 15"),
        (dict(max_closure_error=0.0), "max_closure_error: expected a finite value > 0"),
        (dict(projection_tol=-1.0), "projection_tol: expected a finite value > 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            chaindyn.Simulation(plant, ctrl, **kwargs)
    with pytest.raises(ValueError, match="q0: required with a ZeroTorque controller"):
        chaindyn.Simulation(plant, chaindyn.ZeroTorque(N))
    with pytest.raises(ValueError, match="controller: it drives 13 joints, the plant has 14"):
        chaindyn.Simulation(plant, chaindyn.ZeroTorque(13), q0=q0)
    with pytest.raises(ValueError, match="dof: expected an integer from 1 to 2000, got 0"):
        chaindyn.ZeroTorque(0)
    with pytest.raises(TypeError, match="controller: expected a chaindyn.DecoupledController"):
        chaindyn.Simulation(plant, "pid")
    sim = chaindyn.Simulation(plant, ctrl)
    with pytest.raises(ValueError, match="duration: expected a finite value ≥ 0"):
        sim.run(-1.0)
    with pytest.raises(ValueError, match="controller: it drives 13 joints"):
        sim.controller = chaindyn.ZeroTorque(13)
    # A start that cannot be closed is the closed chain's own error (a start within the
    # limits: panda_joint4's range is [-3.0718, -0.0698]).
    q_in = np.zeros(N)
    q_in[[3, 10]] = -0.1
    with pytest.raises(chaindyn.DynamicsError):
        chaindyn.Simulation(plant, ctrl, q0=q_in, projection_tol=1e-300)
    # A start outside the limits is refused, naming the arm, the joint, the value and the limit.
    with pytest.raises(chaindyn.ModelError, match=r"arm 1 .*'panda_joint4' position 0 is above its upper limit -0.0698"):
        chaindyn.Simulation(plant, ctrl, q0=np.zeros(N))
