"""Every class a user would ship to a worker pickles to an equal object: equal bit for bit in
every readable attribute (recursively, so that a field added to a class but left out of its
pickled state is caught) and in what it computes; a controller or a simulation taken mid-run
continues bit for bit as the original. Pickle protocols 2 to 5; a multiprocessing pool (spawn)
runs a simulation as the local process does; a corrupted or foreign state raises ValueError
(or the chaindyn error of the constructor), never a panic."""

from __future__ import annotations

import inspect
import multiprocessing
import pickle
import struct

import numpy as np
import pytest

import chaindyn
import twopandas
from chaindyn.models import pose

PROTOCOLS = range(2, pickle.HIGHEST_PROTOCOL + 1)


def roundtrip(obj, protocol=pickle.HIGHEST_PROTOCOL):
    return pickle.loads(pickle.dumps(obj, protocol=protocol))


# --- bit-for-bit comparison -------------------------------------------------------------


def same(a, b, where="obj"):
    """Assert a and b are equal bit for bit (arrays: dtype, shape and bytes; floats: bits;
    chaindyn objects: every readable attribute, recursively)."""
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
        assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), f"{where}: values differ"
    elif isinstance(a, float):
        assert isinstance(b, float) and struct.pack("<d", a) == struct.pack("<d", b), f"{where}: {a!r} vs {b!r}"
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), f"{where}: {a!r} vs {b!r}"
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys {list(a)} vs {list(b)}"
        for k in a:
            same(a[k], b[k], f"{where}[{k!r}]")
    elif type(a).__module__.startswith("chaindyn") and not isinstance(a, BaseException):
        assert type(a) is type(b), where
        for name in readable(a):
            same(getattr(a, name), getattr(b, name), f"{where}.{name}")
        if hasattr(a, "sample"):  # references and schedules: what they give over time
            for t in (0.0, 0.37, 1.1):
                same(a.sample(t), b.sample(t), f"{where}.sample({t})")
        if hasattr(a, "__reduce__") and type(a).__reduce__ is not object.__reduce__:
            same(a.__reduce__()[1], b.__reduce__()[1], f"{where} state")
    else:
        assert a == b and type(a) is type(b), f"{where}: {a!r} vs {b!r}"


def readable(obj):
    """The names of every property (getter) of obj's class."""
    out = []
    for name in dir(type(obj)):
        if name.startswith("_"):
            continue
        raw = inspect.getattr_static(type(obj), name)
        if inspect.isgetsetdescriptor(raw) or inspect.ismemberdescriptor(raw) or isinstance(raw, property):
            out.append(name)
    return out


def test_the_comparison_can_fail():
    a = np.array([0.0, 1.0])
    with pytest.raises(AssertionError):
        same(a, np.array([-0.0, 1.0]))
    with pytest.raises(AssertionError):
        same(chaindyn.Schedule.constant(0.5), chaindyn.Schedule.constant(0.5 + 2**-52))
    with pytest.raises(AssertionError):
        same(twopandas.box(2.0), twopandas.box(2.0 + 1e-15))
    assert "inertia" in readable(twopandas.box()) and "c1" in readable(twopandas.system())


# --- fixtures ---------------------------------------------------------------------------

RNG = np.random.default_rng(20261221)


def states(n, count=3):
    return [(RNG.uniform(-1, 1, n), RNG.uniform(-1, 1, n), RNG.uniform(-1, 1, n)) for _ in range(count)]


def arms():
    tool = pose([0.0, 0.0, 0.1], [0.1, 0.2, 0.3])
    yield chaindyn.models.panda(base_pose=pose([0.1, -0.7, 0.2], [0.0, 0.0, 1.2]), tool_pose=tool, gravity=[0.1, 0.0, -9.7])
    yield chaindyn.models.ur5()
    yield twopandas.panda(0.75, -np.pi / 2)  # from a file
    yield chaindyn.Arm.from_urdf(twopandas.PANDA_URDF, "panda_hand", base_link="panda_link1",
                                 locked={"panda_joint3": 0.3, **twopandas.LOCKED})


def controller(sys, kind="object"):
    q0 = twopandas.q0()
    X0 = sys.terms(q0, np.zeros(14)).object_pose
    X1 = X0.copy()
    X1[:3, 3] += [0.02, -0.01, 0.05]
    g1, g2 = (g[:3, 3] for g in sys.object.grasp_poses)
    squeeze = chaindyn.WrenchReference.squeeze(g1, g2, 15.0)
    c = chaindyn.DecoupledController(
        sys, kind, q0=q0, kp=[90, 80, 70, 60, 50, 40], kd=15.0, ki=[4, 3, 2, 1, 0.5, 0.25], posture_kp=20.0,
        posture_kd=7.0, pose=chaindyn.PoseReference.minimum_jerk(X0, X1, start=0.01, duration=0.2),
        eps=chaindyn.WrenchReference.step(squeeze, 1.5 * squeeze, at=0.03), c1=chaindyn.Schedule.ramp(0.5, 0.4, 0.0, 0.1))
    c.posture = c.posture + 0.01
    return c


def simulation(**kw):
    sys = twopandas.system(c1=0.45)
    return chaindyn.Simulation(sys, controller(sys), dt=2e-3, **kw)


# --- the models -------------------------------------------------------------------------


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_arm_round_trip_is_bit_for_bit(protocol):
    for arm in arms():
        copy = roundtrip(arm, protocol)
        same(arm, copy, "arm")
        assert repr(copy) == repr(arm)
        for q, qd, qdd in states(arm.dof):
            for name, args in [("fk", (q,)), ("jacobian", (q,)), ("rnea", (q, qd, qdd)), ("mass_matrix", (q,)),
                               ("forward_dynamics", (q, qd, qdd)), ("jdot_qdot", (q, qd)), ("op_space", (q, qd)),
                               ("potential_energy", (q,)), ("kinetic_energy", (q, qd)), ("link_poses", (q,))]:
                same(getattr(arm, name)(*args), getattr(copy, name)(*args), name)


def test_a_pickled_arm_does_not_need_its_file(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(twopandas.PANDA_URDF.read_text())
    arm = chaindyn.Arm.from_urdf(path, "panda_hand", locked=twopandas.LOCKED)
    data = pickle.dumps(arm)
    path.unlink()
    q = RNG.uniform(-1, 1, arm.dof)
    same(pickle.loads(data).mass_matrix(q), arm.mass_matrix(q))


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_object_and_closed_chain_round_trip(protocol):
    obj = twopandas.box(2.5)
    same(obj, roundtrip(obj, protocol), "object")
    sys = twopandas.system(c1=0.5)
    sys.c1 = 0.3
    copy = roundtrip(sys, protocol)
    same(sys, copy, "dual_arm")
    q = twopandas.q0()
    for _, qd, tau in states(14):
        qd = sys.project_velocity(q, qd)
        same(sys.terms(q, qd), copy.terms(q, qd), "terms")
        same(sys.forward_dynamics(q, qd, tau), copy.forward_dynamics(q, qd, tau), "forward_dynamics")
        same(sys.reduction(q, qd, kind="joints"), copy.reduction(q, qd, kind="joints"), "reduction")
        same(sys.inertia_matrix(q, qd), copy.inertia_matrix(q, qd), "inertia_matrix")
    q1 = q + 0.01
    same(sys.project(q1), copy.project(q1), "project")


# --- references and controllers -----------------------------------------------------------


def references():
    X = pose([0.1, 0.2, 0.3], [0.3, -0.2, 0.1])
    Y = pose([0.2, 0.1, 0.4], [0.1, 0.2, -0.3])
    w = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.3])
    return [
        chaindyn.PoseReference.hold(X),
        chaindyn.PoseReference.minimum_jerk(X, Y, start=0.1, duration=0.7),
        chaindyn.PoseReference.sinusoid(X, [0.01, 0.02, 0.03, 0.1, 0.2, 0.3], 1.3, phase=0.4),
        chaindyn.WrenchReference.constant(w),
        chaindyn.WrenchReference.step(w, -w, at=0.3),
        chaindyn.Schedule.constant(0.3),
        chaindyn.Schedule.step(0.2, 0.8, at=0.5),
        chaindyn.Schedule.ramp(0.1, 0.9, start=0.2, duration=0.6),
        chaindyn.ZeroTorque(14),
    ]


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_references_round_trip(protocol):
    for ref in references():
        copy = roundtrip(ref, protocol)
        same(ref, copy, type(ref).__name__)
        assert repr(copy) == repr(ref)
        if hasattr(ref, "sample"):
            for t in (0.0, 0.1, 0.33, 0.5, 0.8, 2.0):
                same(ref.sample(t), copy.sample(t), f"{ref!r}.sample({t})")


def drive(ctrl, q, qd, t, f, steps):
    out = []
    for k in range(steps):
        out.append(ctrl.torque(q + 1e-3 * k, qd, t + 1e-3 * k, f))
        out.append(ctrl.last)
    return out


@pytest.mark.parametrize("kind", ["object", "joints"])
@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_controller_mid_run_continues_bit_for_bit(kind, protocol):
    sys = twopandas.system(c1=0.45)
    sim = chaindyn.Simulation(sys, controller(sys, kind), dt=2e-3)
    sim.run(0.06)
    ctrl = sim.controller  # with its integral state and last diagnostics
    assert np.any(ctrl.last.integral != 0.0) and ctrl.last.eps_measured is not None
    copy = roundtrip(ctrl, protocol)
    same(ctrl, copy, "controller")
    f = (RNG.uniform(-5, 5, 6), RNG.uniform(-5, 5, 6))
    q, qd = sim.q, sim.qd
    same(drive(ctrl, q, qd, sim.time, f, 4), drive(copy, q, qd, sim.time, f, 4), "torques")
    same(ctrl, copy, "controller after")
    same(ctrl.tau_p(q, qd), copy.tau_p(q, qd), "tau_p")


def test_a_fresh_controller_and_its_diagnostics_round_trip():
    sys = twopandas.system()
    ctrl = chaindyn.DecoupledController(sys, q0=twopandas.q0())
    same(ctrl, roundtrip(ctrl), "fresh controller")
    assert roundtrip(ctrl).last is None
    ctrl.torque(twopandas.q0(), np.zeros(14), 0.0)
    same(ctrl.last, roundtrip(ctrl.last), "diagnostics")


# --- simulations and records --------------------------------------------------------------


def continue_both(sim, copy, duration):
    a, b = sim.run(duration), copy.run(duration)
    same(a.to_dict(), b.to_dict(), "record")
    same(a.summary(), b.summary(), "summary")
    same(sim, copy, "simulation")
    return a


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_simulation_mid_run_continues_bit_for_bit(protocol):
    sim = simulation()
    sim.run(0.05)
    copy = roundtrip(sim, protocol)
    same(sim, copy, "simulation")
    rec = continue_both(sim, copy, 0.07)
    assert len(rec) == 25 + 35 + 1


@pytest.mark.parametrize("options", [
    dict(integrator="euler"),
    dict(record_every=3),  # the state after 25 steps is evaluated but not recorded
    dict(torque_limits=False, damping=np.full(14, 0.3), limits="stop", max_closure_error=1e-2),
])
def test_simulation_options_and_states_survive(options):
    sim = simulation(**options)
    copy = roundtrip(sim)  # before any step
    same(sim, copy, "fresh simulation")
    continue_both(sim, copy, 0.05)
    for _ in range(3):  # stepped by hand: the state is not evaluated
        sim.step()
    copy = roundtrip(sim)
    for _ in range(2):
        sim.step(), copy.step()
    sim.record_state(), copy.record_state()
    continue_both(sim, copy, 0.02)


def test_a_simulation_with_a_new_controller_and_zero_torque():
    sim = simulation()
    sim.run(0.02)
    sys = twopandas.system(c1=0.45)
    sim.controller = chaindyn.DecoupledController(sys, "joints", q0=sim.q)
    copy = roundtrip(sim)
    continue_both(sim, copy, 0.02)
    # run_batch starts from the controller last given: the copy too.
    q0 = np.stack([twopandas.q0(), twopandas.q0()])
    same(sim.run_batch(q0, 0.01), copy.run_batch(q0, 0.01), "run_batch")
    free = chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(14), dt=1e-3, q0=twopandas.q0())
    free.run(0.01)
    continue_both(free, roundtrip(free), 0.01)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_records_round_trip(protocol):
    sim = simulation()
    rec = sim.run(0.03)
    copy = roundtrip(rec, protocol)
    same(rec, copy, "record")
    same(rec.to_dict(), copy.to_dict(), "record channels")
    same(rec.summary(), copy.summary(), "summary")
    same(rec.limit_counts(), copy.limit_counts(), "limit_counts")
    assert len(copy) == len(rec) and repr(copy) == repr(rec)
    assert set(rec.to_dict()) <= set(readable(rec))


# --- other processes ----------------------------------------------------------------------


def _advance(sim, duration):
    rec = sim.run(duration)
    return sim, rec


def test_a_spawned_worker_runs_a_simulation_as_the_local_process():
    sim = simulation()
    sim.run(0.02)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        remote_sim, remote_rec = pool.apply(_advance, (sim, 0.04))
    local_rec = sim.run(0.04)
    same(local_rec.to_dict(), remote_rec.to_dict(), "record")
    same(sim, remote_sim, "simulation")


# --- bad states ---------------------------------------------------------------------------


def state_of(obj):
    f, (state,) = obj.__reduce__()
    return f, state


def test_wrong_formats_and_classes_are_refused():
    for obj in [twopandas.panda(0.75, 0.0), twopandas.box(), twopandas.system(), *references(),
                controller(twopandas.system()), simulation(), simulation().run(0.002)]:
        f, state = state_of(obj)
        name = type(obj).__name__
        with pytest.raises(ValueError, match=f"{name}: cannot unpickle: state format 99"):
            f({**state, "format": 99})
        with pytest.raises(ValueError, match="cannot unpickle: the state is a"):
            f({**state, "class": "Something"})
        with pytest.raises(ValueError, match="expected a state dict"):
            f([1, 2, 3])
        for key in state:
            if key in ("format", "class"):
                continue
            broken = dict(state)
            del broken[key]
            with pytest.raises(ValueError, match=f"no '{key}'"):
                f(broken)
        bad = pickle.dumps(obj).replace(b"format", b"formal")
        with pytest.raises(ValueError):
            pickle.loads(bad)


def test_corrupted_values_raise_value_or_chaindyn_errors():
    errors = (ValueError, chaindyn.ChaindynError)
    f, state = state_of(twopandas.panda(0.75, 0.0))
    with pytest.raises(chaindyn.ModelError):
        f({**state, "urdf": "<robot name='x'/>"})
    with pytest.raises(ValueError, match="base_pose"):
        f({**state, "base_pose": np.eye(4) * 2})
    with pytest.raises(ValueError, match="'locked' has the wrong type"):
        f({**state, "locked": 3})
    f, state = state_of(controller(twopandas.system()))
    with pytest.raises(chaindyn.ModelError):
        f({**state, "selection": [0, 0]})
    with pytest.raises(errors):
        f({**state, "kp": -np.ones(6)})
    with pytest.raises(chaindyn.ModelError):
        f({**state, "c1": {**state["c1"], "value": 3.0, "kind": "constant"}})
    with pytest.raises(ValueError, match="unknown kind"):
        f({**state, "pose": {**state["pose"], "kind": "teleport"}})
    sim = simulation()
    sim.run(0.004)
    f, state = state_of(sim)
    record = dict(state["record"])
    record["q"] = record["q"][:-1]
    with pytest.raises(ValueError, match="'q': expected"):
        f({**state, "record": record})
    record = {**state["record"], "limits": record["limits"].astype(np.float64)}
    with pytest.raises(ValueError, match="'limits'"):
        f({**state, "record": record})
    with pytest.raises(ValueError, match="q: expected length 14"):
        f({**state, "q": state["q"][:7]})
    with pytest.raises(ValueError, match="not finite"):
        f({**state, "t": float("nan")})
    with pytest.raises(ValueError, match="dt"):
        f({**state, "options": {**state["options"], "dt": -1.0}})
    with pytest.raises(ValueError, match="a controller of 13 joints for a plant of 14"):
        other = chaindyn.ZeroTorque(13)
        f({**state, "plant": state["plant"], "controller": other.__reduce__()[1][0],
           "start_controller": other.__reduce__()[1][0]})
    f, state = state_of(sim.record)
    with pytest.raises(ValueError, match="channel 'eps'"):
        f({**state, "channels": {**state["channels"], "eps": np.zeros((len(sim.record) + 1, 6))}})


def test_exceptions_pickle_with_their_attributes():
    sys = twopandas.system()
    with pytest.raises(chaindyn.DynamicsError) as info:
        sys.project(twopandas.q0() + 0.3, max_iterations=1)
    copy = roundtrip(info.value)
    assert type(copy) is chaindyn.DynamicsError and str(copy) == str(info.value)
    assert copy.__dict__.keys() == info.value.__dict__.keys()
    with pytest.raises(chaindyn.ModelError) as info:
        chaindyn.Arm.from_urdf_string("<robot name='x'/>", "tip")
    copy = roundtrip(info.value)
    assert type(copy) is chaindyn.ModelError and str(copy) == str(info.value)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_result_classes_round_trip(protocol):
    sys = twopandas.system()
    q = twopandas.q0()
    qd = sys.project_velocity(q, RNG.uniform(-1, 1, 14))
    tau = RNG.uniform(-1, 1, 14)
    same(sys.terms(q, qd), roundtrip(sys.terms(q, qd), protocol), "terms")
    same(sys.forward_dynamics(q, qd, tau), roundtrip(sys.forward_dynamics(q, qd, tau), protocol), "dynamics")
    batch = sys.forward_dynamics_batch(np.stack([q, q]), np.stack([qd, qd]), np.stack([tau, tau]))
    same(batch, roundtrip(batch, protocol), "batch dynamics")
    B = RNG.uniform(-1, 1, (8, 14))
    for red in [sys.reduction(q, qd), sys.reduction(q, qd, kind="joints"), sys.reduction(q, qd, B=B, B_dot_qd=np.ones(8))]:
        copy = roundtrip(red, protocol)
        same(red, copy, "reduction")
        same(sys.reduced_forward_dynamics(q, qd, tau, red), sys.reduced_forward_dynamics(q, qd, tau, copy), "reduced")


# --- grasp contacts ------------------------------------------------------------------------


def patch_simulation(**kw):
    a1, a2 = twopandas._arms((0.0, 0.0, -9.81))
    o = twopandas.box()
    contacts = [chaindyn.GraspContact.patch((0.04, 0.03), 0.5), chaindyn.GraspContact.suction(0.6, 30.0, 2.0, 1.0)]
    obj = chaindyn.RigidObject(o.mass, o.inertia, o.grasp_poses, contacts=contacts)
    sys = chaindyn.DualArm(a1, a2, obj, c1=0.45)
    return chaindyn.Simulation(sys, controller(sys), dt=2e-3, **kw)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_grasp_contacts_and_an_object_holding_them_round_trip(protocol):
    for c in [chaindyn.GraspContact.rigid(), chaindyn.GraspContact.patch((0.04, 0.03), 0.5), chaindyn.GraspContact.point(0.7),
              chaindyn.GraspContact.suction(0.6, 30.0, 2.0, 1.0)]:
        copy = roundtrip(c, protocol)
        assert copy == c and repr(copy) == repr(c) and copy.figures == c.figures
        same(c.rows(), copy.rows(), "rows")
    obj = patch_simulation().plant.object
    copy = roundtrip(obj, protocol)
    same(obj, copy, "object")
    assert copy.contacts == obj.contacts and [c.kind for c in obj.contacts] == ["patch", "suction"]


def test_a_simulation_of_held_grasps_continues_bit_for_bit_and_stops_on_the_same_slip():
    sim = patch_simulation()
    sim.run(0.04)
    continue_both(sim, roundtrip(sim), 0.04)
    # Stopped at the first lost grasp: the copy made at the stop stops there again.
    sim = patch_simulation(on_slip="stop")
    with pytest.raises(chaindyn.SlipError) as first:
        sim.run(0.5)
    copy = roundtrip(sim)
    same(sim, copy, "stopped simulation")
    errors = []
    for s in (sim, copy):
        with pytest.raises(chaindyn.SlipError) as again:
            s.run(0.1)
        errors.append((again.value.time, again.value.arm, again.value.margin, again.value.binding))
    assert errors[0] == errors[1] == (first.value.time, first.value.arm, first.value.margin, first.value.binding)
