"""``chaindyn.TorqueReplay`` (docs/derivatives.md §10): a torque schedule replayed by a
simulation, with or without the feedback ``K_k (x − x̄_k)``: the torques the decoupled
controller commanded, replayed, reproduce its run bit for bit; the internal wrenches given are
its reported ε_d; bad input; a run longer than the schedule; pickling.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import chaindyn
import twopandas

N = 14
STEPS = 120


def _decoupled():
    """The decoupled controller's run of STEPS steps driven one step at a time: the start, the
    record and the torque commanded at each of the STEPS + 1 states, rebuilt from the record's
    applied torque (the command less the damping, which is set to zero here)."""
    plant, q0 = twopandas.system(), twopandas.q0()
    ctrl = chaindyn.DecoupledController(plant, q0=q0)
    sim = chaindyn.Simulation(plant, ctrl, q0=q0, damping=np.zeros(N))
    rec = sim.run(STEPS * sim.dt)
    assert rec.saturated.sum() == 0
    return plant, q0, rec


def _replay_sim(plant, q0, replay):
    return chaindyn.Simulation(plant, replay, q0=q0, damping=np.zeros(N))


def _assert_same(a, b):
    for key in ("t", "q", "qd", "tau", "object_pose", "object_twist", "eps", "f1", "f2", "y", "c1", "energy",
                "closure_error", "saturated", "limits"):
        x, y = getattr(a, key), getattr(b, key)
        assert x.shape == y.shape and np.array_equal(x.view(np.uint8), y.view(np.uint8)), key


def test_the_decoupled_controllers_torques_replayed_give_its_run_bit_for_bit():
    plant, q0, rec = _decoupled()
    replay = chaindyn.TorqueReplay(rec.tau, 1e-3)
    assert (replay.rows, replay.dof, replay.dt) == (STEPS + 1, N, 1e-3)
    assert np.array_equal(replay.tau, rec.tau) and replay.gains is None and replay.states is None
    sim = _replay_sim(plant, q0, replay)
    _assert_same(rec, sim.run(STEPS * 1e-3))
    assert np.all(sim.record.eps_ref == 0) and np.all(sim.record.pose_error == 0)
    # With a feedback about the run's own states, exactly the same run.
    x = np.hstack([rec.q, rec.qd])
    gains = np.random.default_rng(3).uniform(-50.0, 50.0, (STEPS + 1, N, 2 * N))
    replay = chaindyn.TorqueReplay(rec.tau, 1e-3, gains=gains, states=x)
    assert np.array_equal(replay.gains, gains) and np.array_equal(replay.states, x)
    _assert_same(rec, _replay_sim(plant, q0, replay).run(STEPS * 1e-3))
    # The simulation's controller is a copy of the replay; set again, it runs on from there.
    sim = _replay_sim(plant, q0, replay)
    assert isinstance(sim.controller, chaindyn.TorqueReplay) and "TorqueReplay" in repr(sim)
    sim.run(0.05)
    sim.controller = chaindyn.TorqueReplay(rec.tau, 1e-3)
    _assert_same(rec, sim.run(STEPS * 1e-3 - 0.05))


def test_the_internal_wrenches_given_are_the_reported_reference():
    plant, q0, rec = _decoupled()
    replay = chaindyn.TorqueReplay(rec.tau, 1e-3, eps_ref=rec.eps)
    assert np.array_equal(replay.eps_ref, rec.eps)
    again = _replay_sim(plant, q0, replay).run(STEPS * 1e-3)
    _assert_same(rec, again)
    assert np.array_equal(again.eps_ref, rec.eps)
    assert again.summary()["max_eps_force_error_n"] == 0.0
    with pytest.raises(ValueError, match=r"^eps_ref: expected shape \(121, 6\), got \(121, 3\)"):
        chaindyn.TorqueReplay(rec.tau, 1e-3, eps_ref=rec.eps[:, :3])
    with pytest.raises(ValueError, match=r"^torque schedule: eps_ref has 6 values, expected a positive multiple of 6 \(one row per state\) for 121 rows"):
        chaindyn.TorqueReplay(rec.tau, 1e-3, eps_ref=rec.eps[:1])


def test_a_run_longer_than_the_schedule_is_refused_before_any_step():
    plant, q0, rec = _decoupled()
    sim = _replay_sim(plant, q0, chaindyn.TorqueReplay(rec.tau[:11], 1e-3))
    with pytest.raises(ValueError, match=r"^duration: a run of 11 steps from row 0 of the torque schedule needs rows up to 11; it has 11"):
        sim.run(0.011)
    assert sim.time == 0.0 and len(sim.record) == 0
    sim.run(0.01)
    with pytest.raises(ValueError, match=r"from row 10 .* needs rows up to 11"):
        sim.run(0.001)
    assert len(sim.record) == 11
    # Stepping on past the end stops with the core's error, the record kept.
    sim.step()
    with pytest.raises(chaindyn.SimulationError, match="torque schedule has 11 rows .* none for the state at row 11") as e:
        sim.step()
    assert len(e.value.record) == 11
    assert isinstance(e.value.__cause__, chaindyn.ModelError)


def test_bad_schedules_are_value_errors():
    tau = np.zeros((4, N))
    for call, match in [
        (lambda: chaindyn.TorqueReplay(np.zeros(N), 1e-3), r"^tau: expected shape \(R, N12\), got \(14,\)"),
        (lambda: chaindyn.TorqueReplay(np.zeros((0, N)), 1e-3), r"^torque schedule: tau has 0 values"),
        (lambda: chaindyn.TorqueReplay(tau, 0.0), r"^torque schedule: dt must be positive, got 0"),
        (lambda: chaindyn.TorqueReplay(tau, np.inf), r"^torque schedule: dt must be positive"),
        (lambda: chaindyn.TorqueReplay(np.zeros((4, 0)), 1e-3), r"^torque schedule: dof must be 1 to"),
        (lambda: chaindyn.TorqueReplay(np.where(np.arange(4 * N).reshape(4, N) == 17, np.nan, 0.0), 1e-3),
         r"^torque schedule: tau\[1\]\[3\] is not finite \(NaN\)"),
        (lambda: chaindyn.TorqueReplay(tau, 1e-3, gains=np.zeros((4, N, 2 * N))), r"^gains, states: give both"),
        (lambda: chaindyn.TorqueReplay(tau, 1e-3, states=np.zeros((4, 2 * N))), r"^gains, states: give both"),
        (lambda: chaindyn.TorqueReplay(tau, 1e-3, np.zeros((4, N, N)), np.zeros((4, 2 * N))),
         r"^gains: expected shape \(4, 14, 28\), got \(4, 14, 14\)"),
        (lambda: chaindyn.TorqueReplay(tau, 1e-3, np.zeros((3, N, 2 * N)), np.zeros((4, 2 * N))),
         r"^torque schedule: gains has 1176 values, expected a positive multiple of 392 \(one row per state\) for 4 rows"),
        (lambda: chaindyn.TorqueReplay(tau, 1e-3, np.zeros((4, N, 2 * N)), np.zeros((4, N))),
         r"^states: expected shape \(4, 28\), got \(4, 14\)"),
        (lambda: chaindyn.TorqueReplay(tau, 1e-3, np.full((4, N, 2 * N), np.inf), np.zeros((4, 2 * N))),
         r"^torque schedule: gains\[0\]\[0\] is not finite"),
    ]:
        with pytest.raises(ValueError, match=match):
            call()
    plant = twopandas.system()
    with pytest.raises(ValueError, match=r"^controller: it drives 7 joints, the plant has 14"):
        chaindyn.Simulation(plant, chaindyn.TorqueReplay(np.zeros((4, 7)), 1e-3), q0=twopandas.q0())
    with pytest.raises(ValueError, match=r"^controller: a torque schedule of dt = 0.002 s for a simulation of dt = 0.001 s"):
        chaindyn.Simulation(plant, chaindyn.TorqueReplay(tau, 2e-3), q0=twopandas.q0())
    with pytest.raises(ValueError, match=r"^q0: required with a TorqueReplay controller"):
        chaindyn.Simulation(plant, chaindyn.TorqueReplay(tau, 1e-3))
    sim = chaindyn.Simulation(plant, chaindyn.ZeroTorque(N), q0=twopandas.q0())
    with pytest.raises(ValueError, match=r"^controller: a torque schedule of dt = 0.002 s"):
        sim.controller = chaindyn.TorqueReplay(tau, 2e-3)


def test_a_replay_and_its_simulation_pickle_bit_for_bit():
    plant, q0, rec = _decoupled()
    x = np.hstack([rec.q, rec.qd])
    replay = chaindyn.TorqueReplay(rec.tau, 1e-3, np.full((STEPS + 1, N, 2 * N), 0.5), x, eps_ref=rec.eps)
    back = pickle.loads(pickle.dumps(replay))
    assert np.array_equal(back.tau, replay.tau) and np.array_equal(back.gains, replay.gains)
    assert np.array_equal(back.eps_ref, rec.eps)
    assert np.array_equal(back.states, replay.states) and back.dt == replay.dt
    sim = _replay_sim(plant, q0, replay)
    sim.run(0.04)
    copy = pickle.loads(pickle.dumps(sim))
    a, b = sim.run(STEPS * 1e-3 - 0.04), copy.run(STEPS * 1e-3 - 0.04)
    _assert_same(a, b)
    assert np.array_equal(a.eps_ref, b.eps_ref) and np.array_equal(a.eps_ref, rec.eps)
    _assert_same(rec, a)
