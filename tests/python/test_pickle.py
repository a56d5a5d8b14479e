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


def saved_objects():
    """One object of each class that pickles as the core's state bytes."""
    import test_contact_sim as cs
    sim = simulation()
    sim.run(0.004)
    return [twopandas.panda(0.75, 0.0), twopandas.box(), twopandas.system(), *references(),
            controller(twopandas.system()), sim.controller.last, sim, sim.record,
            cs.task("plate").run(0.004)]


def flipped(state, i):
    b = bytearray(state)
    b[i] ^= 0xFF
    return bytes(b)


def refuses_bad_bytes(obj):
    """obj's state bytes round-trip; bytes of another version or kind, truncated or with
    trailing bytes are refused with a ValueError naming the class; flipped bytes are refused
    or give a valid object, never a panic."""
    f, (state, *rest) = obj.__reduce__()
    name = type(obj).__name__
    assert isinstance(state, bytes) and state[:4] == b"CDST", name
    same(obj, f(state, *rest), name)
    with pytest.raises(ValueError, match=f"^{name}: cannot unpickle: expected the state's bytes, got dict$"):
        f({"format": 1}, *rest)
    with pytest.raises(ValueError, match=f"^{name}: cannot unpickle: state: not a chaindyn state"):
        f(b"XXXX" + state[4:], *rest)
    with pytest.raises(ValueError, match=r"format version 99, this chaindyn \(.*\) reads version 3"):
        f(state[:4] + (99).to_bytes(2, "little") + state[6:], *rest)
    kind = int.from_bytes(state[6:8], "little")
    other = 2 if kind == 1 else 1
    with pytest.raises(ValueError, match=f"^{name}: cannot unpickle: state: the bytes hold a .*, expected a"):
        f(state[:6] + other.to_bytes(2, "little") + state[8:], *rest)
    with pytest.raises(ValueError, match="kind code 999"):
        f(state[:6] + (999).to_bytes(2, "little") + state[8:], *rest)
    with pytest.raises(ValueError, match="1 bytes after the end of the state"):
        f(state + b"\0", *rest)
    # Truncated at every length of a small state, at 200 lengths of a large one.
    step = max(1, len(state) // 200)
    for n in range(0, len(state), step):
        with pytest.raises(ValueError, match=f"^{name}: cannot unpickle: "):
            f(state[:n], *rest)
    # Each byte flipped (sampled in a large state): refused or a valid object, never a panic.
    for i in range(0, len(state), step):
        try:
            f(flipped(state, i), *rest)
        except ValueError as e:
            assert str(e).startswith(f"{name}: cannot unpickle: "), str(e)


def test_state_bytes_of_another_version_kind_or_length_are_refused():
    for obj in saved_objects():
        refuses_bad_bytes(obj)


def test_states_that_do_not_fit_are_refused_by_the_core():
    sim = simulation()
    sim.run(0.004)
    f, (state, start, c1) = sim.__reduce__()
    other = chaindyn.ZeroTorque(13).__reduce__()[1][0]
    free = chaindyn.Simulation(twopandas.system(), chaindyn.ZeroTorque(14), q0=twopandas.q0())
    zero_start = free.__reduce__()[1][1]
    assert zero_start[-1] == 14
    with pytest.raises(ValueError, match="a starting controller of 13 joints for a plant of 14"):
        f(state, zero_start[:-1] + bytes([13]), c1)
    with pytest.raises(ValueError, match="the bytes hold a ZeroTorque, expected a ChainController"):
        f(state, other, c1)
    with pytest.raises(chaindyn.ModelError):
        f(state, start, 1.5)
    with pytest.raises(ValueError, match="Simulation: cannot unpickle: state: the bytes hold a ZeroTorque, expected a Simulation"):
        f(other, start, c1)
    # A ZeroTorque state of too many joints: the core's bound, before anything is allocated.
    z = chaindyn.ZeroTorque(3).__reduce__()[1][0]
    with pytest.raises(ValueError, match="zero-torque dof is 9223372036854775807, more than 2000"):
        chaindyn.ZeroTorque._from_state(z[:8] + bytes([0xFF] * 8 + [0x7F]))
    # A damaged record in a simulation's state: its channel lengths against its rows.
    rec = sim.record
    t = np.ascontiguousarray(rec.t)
    marker = bytes([14, len(rec)]) + t[:2].tobytes()
    at = state.rfind(marker)
    assert at > 0
    bad = state[:at] + bytes([14, len(rec) - 1]) + t[:len(rec) - 1].tobytes() + state[at + 2 + 8 * len(rec):]
    k = len(rec)
    with pytest.raises(ValueError, match=f"record channel 1 .* has {14 * k} entries, expected {14 * (k - 1)}"):
        f(bad, start, c1)
    # The same damage in a record's own state (the record with its summary).
    f, (state,) = sim.record.__reduce__()
    assert state.find(marker) == 8
    bad = state[:8] + bytes([14, k - 1]) + t[:k - 1].tobytes() + state[8 + 2 + 8 * k:]
    with pytest.raises(ValueError, match=f"^SimulationRecord: cannot unpickle: Record state: record channel 1 .* has {14 * k} entries, expected {14 * (k - 1)}"):
        f(bad)
    # A closed chain's record is not a contact record.
    with pytest.raises(ValueError, match="^ContactRecord: cannot unpickle: state: the bytes hold a RecordWithSummary, expected a ContactRecordWithSummary$"):
        chaindyn.ContactRecord._from_state(state)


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


def test_bad_result_states_are_refused():
    sys = twopandas.system()
    q = twopandas.q0()
    qd = sys.project_velocity(q, RNG.uniform(-1, 1, 14))
    tau = RNG.uniform(-1, 1, 14)
    batch = sys.forward_dynamics_batch(np.stack([q, q]), np.stack([qd, qd]), np.stack([tau, tau]))
    B = RNG.uniform(-1, 1, (8, 14))
    for obj in [sys.terms(q, qd), sys.forward_dynamics(q, qd, tau), batch, sys.reduction(q, qd, kind="object"),
                sys.reduction(q, qd, B=B, B_dot_qd=np.ones(8))]:
        refuses_bad_bytes(obj)
    f, state = state_of(sys.terms(q, qd))
    with pytest.raises(ValueError, match="^DualArmDynamics: cannot unpickle: state: the bytes hold a ChainTerms, expected a ChainDynamics$"):
        chaindyn.DualArmDynamics._from_state(state)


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

def test_a_force_policy_with_its_warm_start_and_the_damping_compensation_continue_bit_for_bit():
    base = patch_simulation()
    sys = base.plant
    ctrl = controller(sys)
    ctrl.set_force_policy("friction", margin=0.1, objective="torque", reference_weight=0.5, load="optimal")
    ctrl.damping_compensation = np.linspace(0.001, 0.01, 14)
    copy = roundtrip(ctrl)
    assert copy.force_policy == ctrl.force_policy and copy.force_policy["load"] == "optimal"
    same(copy.damping_compensation, ctrl.damping_compensation, "damping_compensation")
    # Mid-run: the policy's last ε_d and its program's warm start go with the simulation.
    sim = chaindyn.Simulation(sys, ctrl, dt=2e-3, damping=np.linspace(0.001, 0.01, 14))
    rec = sim.run(0.04)
    assert np.all(rec.force_policy == 1), rec.force_policy
    continue_both(sim, roundtrip(sim), 0.04)
    # A controller driven by hand: its torques continue bit for bit too.
    q, qd = twopandas.q0(), np.zeros(14)
    for k in range(3):
        ctrl.torque(q, qd, 0.01 * k)
    twin = roundtrip(ctrl)
    for k in range(3, 6):
        a = ctrl.torque(q, qd + 0.01 * k, 0.01 * k)
        b = twin.torque(q, qd + 0.01 * k, 0.01 * k)
        assert a.tobytes() == b.tobytes(), k
    # (A state with a warm start no program could end with is refused by the core:
    # tests/rust/state.rs.)
    ctrl.damping_compensation = None
    assert ctrl.damping_compensation is None and roundtrip(ctrl).damping_compensation is None
    with pytest.raises(ValueError, match=r"damping_compensation: damping must be finite and non-negative, got -1 for joint 3"):
        ctrl.damping_compensation = np.where(np.arange(14) == 3, -1.0, 0.0)
    with pytest.raises(ValueError, match="damping_compensation"):
        ctrl.damping_compensation = np.zeros(13)
    assert ctrl.damping_compensation is None


# --- the contact model's building blocks ---------------------------------------------------


def contact_objects():
    """One of each picklable contact-model object, from varied arguments (lists, arrays,
    defaults, custom bases that are not orthonormal)."""
    from pathlib import Path
    models = Path(__file__).resolve().parents[2] / "models"
    A = RNG.uniform(-1, 1, (6, 6))
    phi = A @ A.T + 0.5 * np.eye(6)
    sc = RNG.uniform(-1, 1, (6, 4))
    yield chaindyn.ChangeOfBasis(phi, sc)
    yield chaindyn.ChangeOfBasis(phi.tolist(), sc[:, :2], chaindyn.reciprocal_complement(sc[:, :2]) @ np.diag([1.0, 2.0, -1.0, 0.5]))
    surface = pose([0.1, -0.2, 0.3], [0.3, -0.1, 0.7])
    yield chaindyn.Contact.point()
    yield chaindyn.Contact.point(surface)
    yield chaindyn.Contact.face(surface, [0.02, 0.03])
    yield chaindyn.Contact.face(half_extents=None)
    yield chaindyn.Contact.custom(sc[:, :3], unilateral=1, surface=surface, reference=pose([0.0, 0.0, 0.01], [0.1, 0.0, 0.0]))
    yield chaindyn.Contact.custom(sc[:, :5], T2=chaindyn.reciprocal_complement(sc[:, :5]) * 3.0)
    yield chaindyn.Environment.fixed(surface)
    yield chaindyn.Environment.free_body(2.5, [0.02, -0.01, 0.03], np.diag([0.05, 0.04, 0.03]) + 0.001, gravity=[0.1, 0.0, -9.7])
    yield chaindyn.Environment.free_body(1.0, np.zeros(3), np.eye(3) * 1e-2)
    plate = chaindyn.Arm.from_urdf(models / "spring_plate.urdf", "plate_surface", base_pose=pose([0.5, 0.0, 0.3], [0.0, 0.0, 0.2]))
    n = plate.dof
    yield chaindyn.Environment.passive(plate, RNG.uniform(10, 100, n), RNG.uniform(-0.3, 0.3, n), RNG.uniform(0.1, 2.0, n))
    yield chaindyn.Environment.passive(plate, np.ones(n), np.zeros(n))
    K = np.diag([3e4, 3e4, 5e4, 300.0, 300.0, 200.0])
    K[0, 4] = K[4, 0] = 50.0
    I = np.array([[2e-3, 1e-4, 0], [1e-4, 2.5e-3, 0], [0, 0, 1.5e-3]])
    yield chaindyn.CompliantWrist(0.8, [0.0, 0.01, -0.03], I, K, 0.01 * K, pose([0.0, 0.0, 0.05], [0.0, 0.0, 0.0]), [0.0, 0.0, -9.81])
    yield chaindyn.CompliantWrist(1.2, np.zeros(3), I, K, 0.02 * K)
    yield chaindyn.Circle([0.5, 0.1, 0.3], 0.05, 4.0)
    yield chaindyn.Circle(np.array([0.5, 0.1, 0.3]), 0.07, 3.0, rotation=pose([0, 0, 0], [np.pi, 0.0, 0.0])[:3, :3],
                          axis=[0.0, 0.3, 1.0], u=[1.0, 0.0, 0.0])


def contact_behaviour(obj):
    """What obj computes, at fixed random inputs (a fresh generator each call, so both copies
    see the same inputs)."""
    rng = np.random.default_rng(7)
    if isinstance(obj, chaindyn.ChangeOfBasis):
        return [obj.motion_coords(rng.uniform(-1, 1, 6)), obj.force_coords(rng.uniform(-1, 1, 6))]
    if isinstance(obj, chaindyn.Contact):
        body = pose(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3))
        tool = body @ obj.surface @ pose(rng.uniform(-0.01, 0.01, 3), rng.uniform(-0.1, 0.1, 3))
        return [obj.geometry(body), obj.sdot_alpha(body, rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)),
                obj.position_error(body, tool)]
    if isinstance(obj, chaindyn.Environment):
        out = []
        for _ in range(2):
            if obj.kind == "free_body":
                q = obj.free_body_state(pose(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)))
            else:
                q = rng.uniform(-0.3, 0.3, obj.nq)
            v = rng.uniform(-1, 1, obj.nv)
            p = rng.uniform(-1, 1, 3)
            out += [obj.body_pose(q), obj.terms(q, v, p), obj.derivative(q, v, p, rng.uniform(-5, 5, 6))]
        return out
    if isinstance(obj, chaindyn.CompliantWrist):
        X = [pose(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)) for _ in range(2)]
        w = [rng.uniform(-1, 1, 6) for _ in range(2)]
        return [obj.terms(X[0], w[0]), obj.wrench(X[0], w[0], X[1], w[1]), obj.flange_target(rng.uniform(-5, 5, 6), X[1])]
    if isinstance(obj, chaindyn.Circle):
        return [obj.sample(t) for t in (0.0, 0.37, 1.1, 17.3)]
    raise AssertionError(type(obj))


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_contact_model_objects_round_trip_bit_for_bit(protocol):
    for obj in contact_objects():
        copy = roundtrip(obj, protocol)
        same(obj, copy, repr(obj))
        same(contact_behaviour(obj), contact_behaviour(copy), repr(obj))


def test_contact_objects_keep_their_arguments_not_the_callers_arrays():
    phi = np.eye(6) * 2.0
    sc = np.eye(6)[:, :3]
    cb = chaindyn.ChangeOfBasis(phi, sc)
    center = np.array([0.5, 0.1, 0.3])
    circle = chaindyn.Circle(center, 0.05, 4.0)
    phi[0, 0] = 7.0
    sc[:] = 1.0
    center[:] = 9.0
    same(cb, roundtrip(cb))
    same(circle, roundtrip(circle))
    assert roundtrip(circle).sample(0.0)[0][0, 3] == 0.55


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_contact_solutions_round_trip(protocol):
    A = RNG.uniform(-1, 1, (6, 6))
    phi = A @ A.T + 0.5 * np.eye(6)
    c = chaindyn.Contact.face()
    frame, S_c, T2 = c.geometry(np.eye(4))
    sol = chaindyn.contact_dynamics(phi, RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6), np.zeros((6, 6)), np.zeros(6),
                                    S_c, RNG.uniform(-1, 1, 6), T2)
    same(sol, roundtrip(sol, protocol), "solution")
    assert len(sol.f2c) == 3


def test_contact_model_objects_in_a_spawned_worker():
    objs = list(contact_objects())
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        remote = pool.map(contact_behaviour, objs)
    for obj, r in zip(objs, remote):
        same(contact_behaviour(obj), r, repr(obj))


def test_bad_contact_states_are_refused():
    A = RNG.uniform(-1, 1, (6, 6))
    objs = [obj for obj in contact_objects()]
    sol = chaindyn.contact_dynamics(A @ A.T + np.eye(6), np.zeros(6), np.zeros(6), np.zeros((6, 6)), np.zeros(6),
                                    np.eye(6)[:, :5], np.zeros(6))
    for obj in objs + [sol]:
        refuses_bad_bytes(obj)
    # The state of one class is not read as another's.
    f, state = state_of(chaindyn.Environment.fixed(np.eye(4)))
    with pytest.raises(ValueError, match="^Contact: cannot unpickle: state: the bytes hold a Environment, expected a Contact$"):
        chaindyn.Contact._from_state(state)
    with pytest.raises(ValueError, match="^Environment: cannot unpickle: state: the bytes hold a Schedule, expected a Environment$"):
        f(chaindyn.Schedule.constant(0.5).__reduce__()[1][0])
    with pytest.raises(ValueError, match="^Circle: cannot unpickle: expected the state's bytes, got dict$"):
        chaindyn.Circle._from_state({"format": 1, "class": "Circle"})


def hybrid_controllers():
    circle = chaindyn.Circle([0.5, 0.1, 0.3], 0.05, 4.0, rotation=pose([0, 0, 0], [np.pi, 0.0, 0.0])[:3, :3])
    yield chaindyn.HybridController(circle, [10.0], 400.0, 40.0)
    yield chaindyn.HybridController(chaindyn.PoseReference.hold(pose([0.4, 0.0, 0.2], [0.1, 0.2, 0.3])), [5.0, 0.1, -0.2], 300.0, 30.0,
                                    kp_rot=100.0, kd_rot=10.0, ki_force=2.0, force_rate=[1.0, 0.0, 0.5], frame="surface",
                                    constraint_feedforward=True)
    yield chaindyn.HybridController(pose([0.4, 0.0, 0.2], [0.0, 0.0, 0.0]).tolist(), np.array([3.0]), 100.0, 20.0, ki_force=0.5)


def hybrid_drive(ctrl, steps, seed):
    """update_integral and control at fixed random inputs; returns what control gives."""
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1, 1, (6, 6))
    phi = A @ A.T + 0.5 * np.eye(6)
    c = chaindyn.Contact.point() if ctrl.d == 1 else chaindyn.Contact.face()
    out = []
    for i in range(steps):
        t = 0.01 * i
        ctrl.update_integral(t, 0.01, rng.uniform(0, 20, ctrl.d))
        ctrl.measured_transmission = rng.uniform(-1, 1, 6)
        body = pose(rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.1, 0.1, 3))
        frame, S_c, T2 = c.geometry(body)
        out.append(ctrl.control(t, phi, rng.uniform(-1, 1, 6), pose(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)),
                                rng.uniform(-1, 1, 6), S_c, T2, contact_frame=frame, v_e=rng.uniform(-1, 1, 6)))
        out.append(ctrl.force_reference(t))
    return out


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_hybrid_controller_mid_run_continues_bit_for_bit(protocol):
    for ctrl in hybrid_controllers():
        fresh = roundtrip(ctrl, protocol)
        same(ctrl, fresh, repr(ctrl))
        assert fresh.measured_f2c is None
        hybrid_drive(ctrl, 3, 1)
        copy = roundtrip(ctrl, protocol)
        same(ctrl, copy, repr(ctrl))
        assert copy.measured_f2c is not None
        same(hybrid_drive(ctrl, 4, 2), hybrid_drive(copy, 4, 2), repr(ctrl))
        same(ctrl, copy, repr(ctrl))


def test_bad_hybrid_controller_states_are_refused():
    for ctrl in hybrid_controllers():
        hybrid_drive(ctrl, 2, 3)
        refuses_bad_bytes(ctrl)
        f, state = state_of(ctrl)
        with pytest.raises(ValueError, match="^ContactSimulation: cannot unpickle: state: the bytes hold a HybridController, expected a ContactSimulation$"):
            chaindyn.ContactSimulation._from_state(state)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_contact_records_round_trip(protocol):
    import test_contact_sim as cs
    sim = cs.task("plate")
    rec = sim.run(0.02)
    copy = roundtrip(rec, protocol)
    same(rec, copy, "record")
    same(rec.to_dict(), copy.to_dict(), "channels")
    same(rec.summary(), copy.summary(), "summary")
    same(rec.limit_counts(), copy.limit_counts(), "limit counts")
    assert len(copy) == 21 and copy.d == 3
    rec.summary()["steps"] = -1  # summary() returns a copy
    same(rec.summary(), copy.summary(), "summary")
    controller = roundtrip(sim.controller, protocol)  # a simulation's controller copy pickles
    same(sim.controller, controller, "controller")


def test_bad_contact_record_states_are_refused():
    import test_contact_sim as cs
    for kind in ("plate", "wrist"):
        sim = cs.task("plate") if kind == "plate" else contact_sim("wrist")
        rec = sim.run(0.005)
        f, state = state_of(rec)
        assert isinstance(state, bytes) and state[:4] == b"CDST"
        n, nqe, nve, k = rec.q.shape[1], rec.env_q.shape[1], rec.env_v.shape[1], len(rec)
        t = np.ascontiguousarray(rec.t)
        # The payload: the record's sizes, then its time's rows.
        at = state.find(bytes([n, nqe, nve, rec.d, k]) + t[:2].tobytes())
        assert at == 8, kind
        with pytest.raises(ValueError, match="^ContactRecord: cannot unpickle: ContactRecord state: record d is 7, more than 6$"):
            f(state[:11] + bytes([7]) + state[12:])
        # One row fewer of the time: the robot's positions have a row too many.
        short = state[:12] + bytes([k - 1]) + t[:k - 1].tobytes() + state[13 + 8 * k:]
        with pytest.raises(ValueError, match=f"^ContactRecord: cannot unpickle: ContactRecord state: record q has {n * k} entries, expected {n * (k - 1)}$"):
            f(short)
        # The wrist's end-effector channels: every row or none.
        if kind == "plate":
            assert rec.ee_q.shape == (k, 0) and rec.ee_v.shape == (k, 0)
        else:
            assert rec.ee_q.shape == (k, 7) and rec.ee_v.shape == (k, 6)
        same(rec, f(state), kind)


# --- the contact simulation ---------------------------------------------------------------


def contact_sim(robot="arm", **kw):
    """The spring plate task: a rigid Panda tool (test_contact_sim) or the compliant wrist
    (test_contact_wrist), options as given."""
    if robot == "arm":
        import test_contact_sim as cs
        return cs.task("plate")
    import test_contact_wrist as cw
    return cw.wrist_task("plate", **kw)


def channels_equal(a, b):
    da, db = a.to_dict(), b.to_dict()
    assert list(da) == list(db)
    for name in da:
        assert np.array_equal(da[name], db[name]), name
        same(da[name], db[name], name)


def both_continue(sim, copy, duration):
    ra, rb = sim.run(duration), copy.run(duration)
    channels_equal(ra, rb)
    same(ra.summary(), rb.summary(), "summary")
    assert np.array_equal(sim.state, copy.state)
    same(sim.controller, copy.controller, "controller")
    same(sim.evaluate(), copy.evaluate(), "evaluate")
    same(sim, copy, "simulation")


@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("robot", ["arm", "wrist"])
def test_a_contact_simulation_mid_run_continues_bit_for_bit(robot, protocol):
    sim = contact_sim(robot)
    sim.run(0.01)
    copy = roundtrip(sim, protocol)
    same(sim, copy, "simulation")
    assert copy.steps == 10 and copy.has_wrist == (robot == "wrist") and len(copy.record) == 11
    both_continue(sim, copy, 0.01)
    assert len(copy.record) == 21


def test_a_fresh_or_stepped_contact_simulation_continues_bit_for_bit():
    fresh = contact_sim("arm")
    both_continue(fresh, roundtrip(fresh), 0.005)  # records its initial state after the copy too
    wrist = contact_sim("wrist", integrator="euler")
    wrist.run(0.004)
    copy = roundtrip(wrist)
    assert copy.integrator == "euler"
    both_continue(wrist, copy, 0.006)


def _advance_contact(sim, duration):
    rec = sim.run(duration)
    return sim, rec.to_dict()


def test_a_spawned_worker_runs_a_contact_simulation_as_the_local_process():
    sim = contact_sim("wrist")
    sim.run(0.005)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        remote_sim, remote_rec = pool.apply(_advance_contact, (sim, 0.01))
    local_rec = sim.run(0.01).to_dict()
    same(local_rec, remote_rec, "record")
    same(sim, remote_sim, "simulation")


def test_bad_contact_simulation_states_are_refused():
    sim = contact_sim("arm")
    sim.run(0.003)
    refuses_bad_bytes(sim)
    f, state = state_of(sim)
    with pytest.raises(ValueError, match="^ContactSimulation: cannot unpickle: state: the bytes hold a ContactRecord, expected a ContactSimulation$"):
        f(state[:6] + (16).to_bytes(2, "little") + state[8:])
    # A damaged record in the state: its time channel one row short of the others.
    rec = sim.record
    k, t = len(rec), np.ascontiguousarray(rec.t)
    marker = bytes([7, rec.env_q.shape[1], rec.env_v.shape[1], rec.d, k]) + t[:2].tobytes()
    at = state.rfind(marker)
    assert at > 0
    bad = state[:at + 4] + bytes([k - 1]) + t[:k - 1].tobytes() + state[at + 5 + 8 * k:]
    with pytest.raises(ValueError, match=f"^ContactSimulation: cannot unpickle: ContactSimulation state: contact simulation state: record q has {7 * k} entries, expected {7 * (k - 1)}$"):
        f(bad)
    # The state still loads, and the copy continues bit for bit.
    copy = f(state)
    both_continue(sim, copy, 0.002)


def test_a_custom_contact_keeps_the_reference_the_simulation_took():
    # A custom contact made without a reference gets the initial relative pose from the
    # simulation; the copy has to project onto the same one.
    import test_contact_sim as cs
    arm = cs.panda()
    circle = chaindyn.Circle(cs.PLATE, 0.05, 4.0, rotation=cs.TOOL_DOWN)
    X0, v0, _ = circle.sample(0.0)
    q0 = cs.ik(arm, X0, cs.SEED)
    Sc = np.zeros((6, 3))
    Sc[2, 0] = Sc[3, 1] = Sc[4, 2] = 1.0  # normal force and the two tilting moments
    contact = chaindyn.Contact.custom(Sc, unilateral=0)
    ctrl = chaindyn.HybridController(circle, [cs.FORCE, 0.0, 0.0], kp=400.0, kd=40.0, ki_force=0.5)
    sim = chaindyn.ContactSimulation(arm, chaindyn.Environment.fixed(cs.homogeneous(p=cs.PLATE)), contact, ctrl, q0,
                                     np.linalg.pinv(arm.jacobian(q0)) @ v0, posture=(q0, 20.0, 5.0))
    sim.run(0.005)
    copy = roundtrip(sim)
    both_continue(sim, copy, 0.01)
    assert len(copy.record) == 16
