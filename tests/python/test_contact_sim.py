"""Contact simulation from Python (docs/theory.md §6–§7): a Panda slides its flat tool along a 5 cm
circle on the spring-mounted plate pressing with 10 N; the fixed-table reference is exact;
a contact built to separate raises SeparationError at the right step with the partial record.
"""

from __future__ import annotations

import numpy as np
import pytest

import chaindyn
from test_contact import LOCKED, MODELS, PLATE, TOOL, homogeneous

SEED = np.array([0.0, 0.2, 0.0, -2.2, 0.0, 2.4, 0.785])
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])
STIFFNESS = np.array([2000.0, 50.0, 50.0])
FORCE = 10.0


def panda():
    return chaindyn.Arm.from_urdf(MODELS / "panda.urdf", "panda_hand", locked=LOCKED, tool_pose=TOOL)


def ik(arm, target, seed):
    """Damped-free least-squares IK of the tool pose with a null-space pull towards the seed."""
    q = np.array(seed, dtype=float)
    for _ in range(500):
        X = arm.fk(q)
        dR = target[:3, :3] @ X[:3, :3].T
        angle = np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))
        axis = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        w = axis * (angle / (2 * np.sin(angle))) if angle > 1e-12 else 0.5 * axis
        e = np.r_[target[:3, 3] - X[:3, 3], w]
        if np.linalg.norm(e) < 1e-12:
            return q
        J = arm.jacobian(q)
        Jp = np.linalg.pinv(J)
        q = q + Jp @ e + (np.eye(len(q)) - Jp @ J) @ (0.1 * (seed - q))
    raise AssertionError("IK did not converge")


def plate_env(p, mass_scale=1.0, stiffness_scale=1.0):
    """The shipped spring plate under the tool, its springs' rest positions making q = 0 an
    equilibrium under gravity and the nominal 10 N at p (as the core tests' `task::plate_env`)."""
    xml = (MODELS / "spring_plate.urdf").read_text()
    old = '<mass value="1.0"/><inertia ixx="0.007533" ixy="0" ixz="0" iyy="0.007533" iyz="0" izz="0.015"/>'
    assert old in xml
    s = mass_scale
    xml = xml.replace(old, f'<mass value="{s!r}"/><inertia ixx="{0.007533 * s!r}" ixy="0" ixz="0" iyy="{0.007533 * s!r}" iyz="0" izz="{0.015 * s!r}"/>')
    plate = chaindyn.Arm.from_urdf_string(xml, "plate_surface", base_pose=homogeneous(p=PLATE))
    q0 = np.zeros(3)
    g = plate.gravity_torques(q0)
    J = plate.jacobian(q0)
    E = plate.fk(q0)[:3, 3]
    f = np.array([0.0, 0.0, -FORCE])
    jtf = J.T @ np.r_[f, np.cross(p - E, f)]
    K = STIFFNESS * stiffness_scale
    return chaindyn.Environment.passive(plate, K, (g - jtf) / K)


def task(env_kind="plate", moving=True, dt=1e-3, on_plate=False, **plate):
    """on_plate: the circle drawn on the plate (frame="surface", relative to the contact frame,
    whose origin is the gimbal pivot at PLATE, level at t = 0) with the constraint-motion
    feedforward; otherwise the same circle fixed in the world."""
    arm = panda()
    circle = chaindyn.Circle(PLATE, 0.05, 4.0, rotation=TOOL_DOWN)
    X0, v0, _ = circle.sample(0.0)
    q0 = ik(arm, X0, SEED)
    qd0 = np.linalg.pinv(arm.jacobian(q0)) @ v0 if moving else np.zeros(7)
    env = chaindyn.Environment.fixed(homogeneous(p=PLATE)) if env_kind == "fixed" else plate_env(X0[:3, 3], **plate)
    if on_plate:
        ctrl = chaindyn.HybridController(chaindyn.Circle(np.zeros(3), 0.05, 4.0, rotation=TOOL_DOWN), [FORCE, 0.0, 0.0],
                                         kp=400.0, kd=40.0, ki_force=0.5, frame="surface", constraint_feedforward=True)
    else:
        ctrl = chaindyn.HybridController(circle, [FORCE, 0.0, 0.0], kp=400.0, kd=40.0, ki_force=0.5)
    return chaindyn.ContactSimulation(arm, env, chaindyn.Contact.face(), ctrl, q0, qd0, dt=dt, posture=(q0, 20.0, 5.0))


def test_panda_slides_on_the_spring_plate():
    # Reference: a fixed table, started on the circle: exact tracking (a₁ʳ = u_m exactly).
    rec = task("fixed").run(0.5)
    assert np.abs(rec.motion_error).max() < 1e-9 and np.abs(rec.force_error).max() < 1e-6
    sim = task("plate")
    rec = sim.run(0.5)
    K = 501
    assert len(rec) == K and sim.steps == 500 and abs(sim.time - 0.5) < 1e-12
    for name, shape in [("t", (K,)), ("q", (K, 7)), ("qd", (K, 7)), ("env_q", (K, 3)), ("env_v", (K, 3)), ("fc", (K, 6)),
                        ("f2c", (K, 3)), ("motion_error", (K, 3)), ("force_error", (K, 3)), ("drift", (K,)), ("separated", (K,))]:
        assert getattr(rec, name).shape == shape, name
    assert rec.separated.dtype == bool and not rec.separated.any()
    assert set(rec.to_dict()) >= {"t", "q", "fc", "f2c", "separated"}
    tangential = np.hypot(rec.motion_error[:, 0], rec.motion_error[:, 1])
    force = rec.force_error[:, 0]
    print(f"plate, 0.5 s: tangential error rms {np.sqrt(np.mean(tangential**2)):.3e} m (max {tangential.max():.3e}); "
          f"normal-force error mean {force.mean():.3e} N, std {force.std():.3e}, max {np.abs(force).max():.3e}; "
          f"plate tilt up to {np.hypot(rec.env_q[:, 1], rec.env_q[:, 2]).max():.3e} rad")
    assert 0 < tangential.max() < 2e-3
    assert np.abs(force).max() < 0.5
    assert rec.drift.max() < 1e-8
    # fᶜ = T2 f₂ᶜ for the face: the normal force is −n·fᶜ = f₂ᶜ[0], so fᶜ_z ≈ −10 N.
    assert np.allclose(rec.fc[:, 2], -rec.f2c[:, 0], atol=0.05 * FORCE)
    # The controller's copy carries the outer loop's integral; evaluate() agrees with the last
    # record up to that integral's update after the step (ki_force dt (f2_d − f₂ᶜ) ~ 1e-5 N).
    assert sim.controller.integral.shape == (3,) and np.abs(sim.controller.integral).max() > 0
    now = sim.evaluate()
    assert np.allclose(now["f2c"], rec.f2c[-1], atol=1e-4)
    assert now["u_m"].shape == (3,) and now["f_r"].shape == (6,)


def test_circle_on_the_plate_is_tracked_independently_of_the_plate():
    """The issue's check: plate mass ×10 and stiffness ×0.1 change the tracking error by < 5 %
    (from rest, 4 s: rms and peak), with the circle drawn on the plate and the constraint-motion
    feedforward; started on the circle (all error made by the plate's motion) it stays far below
    the world-fixed circle's."""
    def tangential(**kw):
        rec = task(dt=1e-3, **kw).run(4.0)
        e = np.hypot(rec.motion_error[:, 0], rec.motion_error[:, 1])
        return np.sqrt(np.mean(e**2)), e.max()
    nominal = tangential(moving=False, on_plate=True)
    heavy = tangential(moving=False, on_plate=True, mass_scale=10.0, stiffness_scale=0.1)
    change = [abs(h - n) / n for n, h in zip(nominal, heavy)]
    print(f"circle on the plate, from rest: rms {nominal[0]:.3e} -> {heavy[0]:.3e} m ({100 * change[0]:.2f} %), "
          f"max {nominal[1]:.3e} -> {heavy[1]:.3e} m ({100 * change[1]:.2f} %)")
    assert max(change) < 0.05
    on_plate = tangential(on_plate=True, mass_scale=10.0, stiffness_scale=0.1)
    in_world = tangential(mass_scale=10.0, stiffness_scale=0.1)
    print(f"heavy plate, started on the circle: rms {on_plate[0]:.3e} m on the plate vs {in_world[0]:.3e} m in the world")
    assert on_plate[0] < 0.1 * in_world[0]


def test_hybrid_controller_frame_arguments():
    circle = chaindyn.Circle(np.zeros(3), 0.05, 4.0, rotation=TOOL_DOWN)
    c = chaindyn.HybridController(circle, [FORCE, 0.0, 0.0], kp=400.0, kd=40.0, frame="surface", constraint_feedforward=True)
    assert c.frame == "surface" and c.constraint_feedforward and c.measured_f2c is None
    c.update_integral(0.0, 1e-3, [9.0, 0.1, 0.2])
    assert np.allclose(c.measured_f2c, [9.0, 0.1, 0.2])
    c.measured_transmission = np.arange(6.0)
    assert np.allclose(c.measured_transmission, np.arange(6.0))
    with pytest.raises(ValueError, match="frame"):
        chaindyn.HybridController(circle, [FORCE], kp=1.0, kd=1.0, frame="plate")
    with pytest.raises(ValueError, match="constraint_feedforward"):
        chaindyn.HybridController(circle, [FORCE], kp=1.0, kd=1.0, constraint_feedforward=True)
    assert chaindyn.HybridController(circle, [FORCE], kp=1.0, kd=1.0).frame == "world"


def test_separation_is_reported_at_the_right_step():
    """A Panda pressing on a fixed table while the commanded force ramps down through zero:
    f₂ᶜ = 10 − 20 t exactly, so the contact separates at t = 0.5 s, first seen at step 167
    with dt = 3 ms (t = 0.501 s)."""
    arm = panda()
    X = homogeneous(TOOL_DOWN, PLATE)
    q0 = ik(arm, X, SEED)
    table = chaindyn.Environment.fixed(homogeneous(p=PLATE))

    def sim(on_separation):
        ctrl = chaindyn.HybridController(X, [10.0, 0.0, 0.0], kp=400.0, kd=40.0, force_rate=[-20.0, 0.0, 0.0])
        return chaindyn.ContactSimulation(arm, table, chaindyn.Contact.face(), ctrl, q0, dt=3e-3,
                                          on_separation=on_separation, posture=(q0, 20.0, 5.0))

    with pytest.raises(chaindyn.SeparationError, match=r"t = 0\.501000 s \(step 167\)") as info:
        sim("stop").run(0.9)
    err = info.value
    assert isinstance(err, chaindyn.SimulationError)
    assert err.step == 167 and abs(err.time - 0.501) < 1e-12 and err.force < 0
    assert err.tipping is False and err.center_of_pressure is None
    rec = err.record
    assert isinstance(rec, chaindyn.ContactRecord) and len(rec) == 168
    assert np.abs(rec.f2c[:, 0] - (10 - 20 * rec.t)).max() < 1e-9
    assert np.array_equal(rec.separated, np.arange(168) >= 167)
    print(f"separation: {err}")
    rec = sim("bilateral").run(0.9)
    assert len(rec) == 301 and rec.separated[167:].all() and not rec.separated[:167].any()
    assert rec.f2c[-1, 0] < -7.9


def test_simulation_bad_input():
    arm = panda()
    X = homogeneous(TOOL_DOWN, PLATE)
    table = chaindyn.Environment.fixed(homogeneous(p=PLATE))
    ctrl = chaindyn.HybridController(X, [10.0, 0.0, 0.0], kp=400.0, kd=40.0)
    face = chaindyn.Contact.face()
    q0 = ik(arm, X, SEED)
    with pytest.raises(ValueError, match="q0"):
        chaindyn.ContactSimulation(arm, table, face, ctrl, q0[:6])
    with pytest.raises(ValueError, match="on_separation"):
        chaindyn.ContactSimulation(arm, table, face, ctrl, q0, on_separation="ignore")
    with pytest.raises(ValueError, match="dt"):
        chaindyn.ContactSimulation(arm, table, face, ctrl, q0, dt=0.0)
    with pytest.raises(ValueError, match="controller"):
        chaindyn.ContactSimulation(arm, table, chaindyn.Contact.point(), ctrl, q0)
    with pytest.raises(TypeError, match="posture"):
        chaindyn.ContactSimulation(arm, table, face, ctrl, q0, posture=q0)
    free = chaindyn.Environment.free_body(1.0, np.zeros(3), np.eye(3) * 1e-2)
    with pytest.raises(ValueError, match="env_q0"):
        chaindyn.ContactSimulation(arm, free, face, ctrl, q0)
    with pytest.raises(ValueError, match="duration"):
        chaindyn.ContactSimulation(arm, table, face, ctrl, q0).run(-1.0)
