"""The compliant-wrist robot in the contact simulator from Python: face
tipping over, custom-contact position references and the semi-implicit Euler option: the same
scenarios as the core's tests/rust/contact_wrist.rs."""

from __future__ import annotations

import numpy as np
import pytest

import chaindyn
from test_contact import LOCKED, MODELS, PLATE, homogeneous
from test_contact_sim import FORCE, SEED, TOOL_DOWN, ik, panda, plate_env


def panda_flange():
    return chaindyn.Arm.from_urdf(MODELS / "panda.urdf", "panda_hand", locked=LOCKED, tool_pose=homogeneous(p=(0.0, 0.0, 0.05)))


def wrist():
    """0.8 kg end effector (a 6 × 6 × 4 cm box, centre 2 cm behind its face) on a wrist whose
    rest frame is 5 cm beyond the flange; each axis damped at ζ ≈ 0.7 (as the core's test)."""
    m, a, c = 0.8, 0.06, 0.04
    inertia = np.diag([m / 12 * (a * a + c * c), m / 12 * (a * a + c * c), m / 12 * 2 * a * a])
    K = np.diag([2e4, 2e4, 3e4, 100.0, 100.0, 80.0])
    B = np.diag([180.0, 180.0, 220.0, 0.36, 0.36, 0.3])
    return chaindyn.CompliantWrist(m, [0.0, 0.0, -0.02], inertia, K, B, rest=homogeneous(p=(0.0, 0.0, 0.05)))


def wrist_task(env_kind="plate", moving=True, integrator="rk4", **plate):
    arm = panda_flange()
    w = wrist()
    circle = chaindyn.Circle(PLATE, 0.05, 4.0, rotation=TOOL_DOWN)
    X0, v0, _ = circle.sample(0.0)
    ee_twist = v0 if moving else np.zeros(6)
    rest_inv = np.linalg.inv(homogeneous(p=(0.0, 0.0, 0.05)))
    q_guess = ik(arm, X0 @ rest_inv, SEED)
    env = chaindyn.Environment.fixed(homogeneous(p=PLATE)) if env_kind == "fixed" else plate_env(X0[:3, 3], **plate)
    ctrl = chaindyn.HybridController(circle, [FORCE, 0.0, 0.0], kp=400.0, kd=40.0, ki_force=0.5)
    sim = chaindyn.ContactSimulation.with_wrist(arm, w, env, chaindyn.Contact.face(), ctrl, q_guess, X0, ee_twist=ee_twist,
                                                posture=(q_guess, 20.0, 5.0), integrator=integrator)
    # Start the arm at the flange target of the initial commanded wrench, moving with the end effector.
    F, vF, _ = sim.flange_reference()
    q0 = ik(arm, F, q_guess)
    sim.set_arm_state(q0, np.linalg.pinv(arm.jacobian(q0)) @ vF)
    return sim


def errors(rec):
    tangential = np.hypot(rec.motion_error[:, 0], rec.motion_error[:, 1])
    force = rec.force_error[:, 0]
    transmission = np.linalg.norm(rec.applied - rec.f_r, axis=1)
    return tangential, force, transmission


def test_wrist_robot_slides_on_the_spring_plate():
    sim = wrist_task("plate")
    assert sim.has_wrist and sim.integrator == "rk4"
    rec = sim.run(1.0)
    K = 1001
    for name, shape in [("q", (K, 7)), ("ee_q", (K, 7)), ("ee_v", (K, 6)), ("env_q", (K, 3)), ("f_r", (K, 6)), ("applied", (K, 6)),
                        ("tipped", (K,))]:
        assert getattr(rec, name).shape == shape, name
    assert set(rec.to_dict()) >= {"ee_q", "ee_v", "f_r", "applied", "tipped"}
    tangential, force, transmission = errors(rec)
    print(f"wrist on the plate, 1 s: tangential error rms {np.sqrt(np.mean(tangential**2)):.3e} m (max {tangential.max():.3e}); "
          f"normal-force error max {np.abs(force).max():.3e} N; |f_w − fʳ| max {transmission.max():.3e} N")
    # The core's 4 s figures are 4.2e-6 m and 1.4e-3 N.
    assert 0 < tangential.max() < 1e-4 and np.abs(force).max() < 0.01 and transmission.max() < 0.05
    assert rec.drift.max() < 1e-8 and not rec.separated.any()
    # The end effector is the contacting body: its face stays on the plate (z of the tool).
    assert np.allclose(np.linalg.norm(rec.ee_q[:, 3:], axis=1), 1.0, atol=1e-12)
    # The rigid arm's record has empty end-effector channels.
    rigid = chaindyn.ContactSimulation(panda(), chaindyn.Environment.fixed(homogeneous(p=PLATE)), chaindyn.Contact.face(),
                                       chaindyn.HybridController(homogeneous(TOOL_DOWN, PLATE), [FORCE, 0, 0], kp=400.0, kd=40.0),
                                       ik(panda(), homogeneous(TOOL_DOWN, PLATE), SEED))
    assert rigid.flange_reference() is None and not rigid.has_wrist
    r = rigid.run(0.01)
    assert r.ee_q.shape == (11, 0) and np.array_equal(r.applied, r.f_r)


def test_wrist_robot_with_semi_implicit_euler():
    sim = wrist_task("plate", moving=False, integrator="euler")
    assert sim.integrator == "euler"
    tangential, force, transmission = errors(sim.run(0.5))
    assert tangential.max() < 2e-3 and np.abs(force).max() < 0.5 and transmission.max() < 0.5


def test_face_tipping_over_is_reported_at_the_right_step():
    """On a fixed table f₂ᶜ = u_f exactly: with m₂ = 2 t N·m and N = 10 N the centre of pressure
    r_x = 0.2 t leaves the 2 cm half-width at t = 0.1 s, first seen at step 34 (dt = 3 ms)."""
    arm = panda()
    X = homogeneous(TOOL_DOWN, PLATE)
    q0 = ik(arm, X, SEED)
    table = chaindyn.Environment.fixed(homogeneous(p=PLATE))
    face = chaindyn.Contact.face(half_extents=[0.02, 0.025])
    assert np.array_equal(face.half_extents, [0.02, 0.025]) and chaindyn.Contact.face().half_extents is None

    def sim(on_separation):
        ctrl = chaindyn.HybridController(X, [10.0, 0.0, 0.0], kp=400.0, kd=40.0, force_rate=[0.0, 0.0, 2.0])
        return chaindyn.ContactSimulation(arm, table, face, ctrl, q0, dt=3e-3, on_separation=on_separation, posture=(q0, 20.0, 5.0))

    with pytest.raises(chaindyn.SeparationError, match=r"tips over at t = 0\.102000 s \(step 34\)") as info:
        sim("stop").run(0.45)
    err = info.value
    assert err.tipping and err.step == 34 and err.force is None
    assert np.allclose(err.center_of_pressure, (0.0204, 0.0), atol=1e-9)
    assert len(err.record) == 35 and np.array_equal(err.record.tipped, np.arange(35) >= 34)
    rec = sim("bilateral").run(0.45)
    assert rec.tipped[34:].all() and not rec.tipped[:34].any() and np.array_equal(rec.separated, rec.tipped)
    with pytest.raises(chaindyn.ModelError):
        chaindyn.Contact.face(half_extents=[0.0, 0.1])
    with pytest.raises(ValueError, match="half_extents"):
        chaindyn.Contact.face(half_extents=[0.1])


def test_custom_reference_and_integrator_options():
    Sc = np.zeros((6, 3))
    Sc[0, 0] = Sc[1, 1] = Sc[5, 2] = 1.0
    ref = homogeneous(TOOL_DOWN)
    c = chaindyn.Contact.custom(Sc, unilateral=0, reference=ref)
    assert np.allclose(c.reference, ref) and chaindyn.Contact.custom(Sc).reference is None
    assert chaindyn.Contact.face().reference is None
    arm = panda()
    X = homogeneous(TOOL_DOWN, PLATE)
    q0 = ik(arm, X, SEED)
    table = chaindyn.Environment.fixed(homogeneous(p=PLATE))
    ctrl = chaindyn.HybridController(X, [10.0, 0.0, 0.0], kp=400.0, kd=40.0)
    # A custom face-like contact is projected on positions: 1 mm off the table, back on it.
    off = X @ homogeneous(p=(0.0, 0.0, -0.001))
    sim = chaindyn.ContactSimulation(arm, table, c, ctrl, ik(arm, off, SEED))
    tool = arm.fk(sim.state[:7])
    assert abs(tool[2, 3] - PLATE[2]) < 1e-12
    with pytest.raises(ValueError, match="integrator"):
        chaindyn.ContactSimulation(arm, table, chaindyn.Contact.face(), ctrl, q0, integrator="rk2")
    euler = chaindyn.ContactSimulation(arm, table, chaindyn.Contact.face(), ctrl, q0, integrator="euler", dt=1e-3)
    rec = euler.run(0.2)
    assert np.abs(rec.f2c[:, 0] - 10.0).max() < 1e-6
