"""Joint limits from Python: flags and counts in the record, LimitError with limits="stop",
refusal of an initial state outside the limits, K + 1 rows, DualArm.project(within_limits=True)
and joints_outside_limits."""

import numpy as np
import pytest

import chaindyn
import twopandas

N = 14


def _falling(limits="report"):
    plant = twopandas.system()
    return chaindyn.Simulation(plant, chaindyn.ZeroTorque(N), q0=twopandas.q0(), damping=np.zeros(N), limits=limits)




def test_flags_match_the_record_and_stop_keeps_the_row():
    rec = _falling().run(0.6)
    assert len(rec) == 601 and rec.limits.shape == (601, N) and rec.limits.dtype == np.uint8
    lower = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973] * 2)
    upper = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973] * 2)
    vmax = np.array([2.175] * 4 + [2.61] * 3 + [2.175] * 4 + [2.61] * 3)
    pos = (rec.q < lower) | (rec.q > upper)
    vel = np.abs(rec.qd) > vmax
    np.testing.assert_array_equal((rec.limits & 1) != 0, pos)
    np.testing.assert_array_equal((rec.limits & 2) != 0, vel)
    assert not (rec.limits & 4).any()
    counts = rec.limit_counts()
    np.testing.assert_array_equal(counts["position"], pos.sum(axis=0))
    np.testing.assert_array_equal(counts["velocity"], vel.sum(axis=0))
    assert vel.any() and pos.any()
    first = int(np.nonzero(rec.limits.any(axis=1))[0][0])
    assert 0 < first < 600
    with pytest.raises(chaindyn.LimitError) as e:
        _falling("stop").run(0.6)
    err = e.value
    assert isinstance(err, chaindyn.SimulationError)
    assert err.step == first and err.time == pytest.approx(rec.t[first])
    assert len(err.record) == first + 1
    np.testing.assert_array_equal(err.record.q, rec.q[: first + 1])
    j = int(np.nonzero(rec.limits[first])[0][0])
    assert err.arm == (1 if j < 7 else 2) and err.joint == f"panda_joint{j % 7 + 1}"
    assert err.kind in ("position", "velocity")
    assert err.value == (rec.q[first, j] if err.kind == "position" else rec.qd[first, j])
    with pytest.raises(ValueError, match="limits"):
        chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(N), q0=twopandas.q0(), limits="warn")


def test_a_start_outside_the_limits_is_a_model_error():
    q = twopandas.q0().copy()
    q[10] = 0.1
    with pytest.raises(chaindyn.ModelError, match=r"arm 2 .*'panda_joint4' position 0.1 is above its upper limit -0.0698"):
        chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(N), q0=q)
    qd = np.zeros(N)
    qd[0] = 3.0
    with pytest.raises(chaindyn.ModelError, match=r"arm 1 .*'panda_joint1' velocity 3"):
        chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(N), q0=twopandas.q0(), qd0=qd)


def test_k_steps_give_k_plus_one_rows_and_record_state():
    sim = _falling()
    for _ in range(5):
        sim.step()
    assert len(sim.record) == 5
    sim.record_state()
    sim.record_state()
    whole = _falling().run(0.005)
    assert len(whole) == 6
    np.testing.assert_array_equal(sim.record.q, whole.q)
    np.testing.assert_array_equal(sim.record.tau, whole.tau)


def test_project_within_limits_on_two_pandas():
    plant = twopandas.system()
    q = np.full(N, 3.0)
    plain = plant.project(q)
    assert len(plant.joints_outside_limits(plain)) > 0
    inside = plant.project(q, within_limits=True)
    assert plant.joints_outside_limits(inside) == []
    assert np.linalg.norm(plant.closure_error(inside)) <= 1e-10
    outside = plant.joints_outside_limits(q)
    # 3 rad is beyond panda_joint1, 2, 3, 4 and 5 and 7 on each arm (within joint 6's [-0.0175, 3.7525]).
    names = [f"panda_joint{j}" for j in (1, 2, 3, 4, 5, 7)]
    assert outside == [(a, n, 3.0, lo, hi) for a in (1, 2) for n, lo, hi in zip(names, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -2.8973], [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 2.8973])]
    for arm, name, value, lower, upper in outside:
        assert value == 3.0 and not lower <= value <= upper
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = twopandas.q0() + rng.uniform(-0.3, 0.3, N)
        q[3] = 0.3   # beyond panda_joint4's upper limit
        out = plant.project(q, within_limits=True)
        assert plant.joints_outside_limits(out) == []
        assert np.linalg.norm(plant.closure_error(out)) <= 1e-10
