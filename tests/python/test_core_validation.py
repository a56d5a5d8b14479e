"""Checks that live in the core constructors reach Python as ValueErrors naming the argument,
and every enum name accepted or reported by the bindings comes from the core's table."""
from __future__ import annotations

import numpy as np
import pytest

import chaindyn
from test_contact import MODELS

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])


def plate():
    return chaindyn.Arm.from_urdf(MODELS / "spring_plate.urdf", "plate_surface")


@pytest.mark.parametrize("radius, period, what", [(0.0, 4.0, "radius"), (-0.1, 4.0, "radius"), (np.nan, 4.0, "radius"),
                                                  (0.05, 0.0, "period"), (0.05, np.inf, "period")])
def test_circle_radius_and_period(radius, period, what):
    with pytest.raises(ValueError, match=rf"^{what}: expected a finite value > 0, got"):
        chaindyn.Circle(np.zeros(3), radius, period)


def test_circle_axes_and_rotation():
    with pytest.raises(ValueError, match="axis and u must be non-zero and perpendicular"):
        chaindyn.Circle(np.zeros(3), 0.05, 4.0, axis=[0.0, 0.0, 1.0], u=[0.0, 0.0, 2.0])
    with pytest.raises(ValueError, match="axis and u must be non-zero and perpendicular"):
        chaindyn.Circle(np.zeros(3), 0.05, 4.0, axis=np.zeros(3))
    with pytest.raises(ValueError, match="^rotation: expected a rotation matrix"):
        chaindyn.Circle(np.zeros(3), 0.05, 4.0, rotation=-np.eye(3))
    c = chaindyn.Circle(np.zeros(3), 0.05, 4.0, rotation=TOOL_DOWN, axis=[0.0, 0.0, 3.0], u=[2.0, 0.0, 0.0])
    pose, _, _ = c.sample(0.0)
    assert np.array_equal(pose[:3, 3], [0.05, 0.0, 0.0])


def test_wrist_matrices():
    args = (1.0, np.zeros(3), np.eye(3) * 1e-3)
    chaindyn.CompliantWrist(*args, np.eye(6) * 1e3, np.zeros((6, 6)))
    asym = np.eye(6)
    asym[0, 1] = 0.5
    for k, b, what in [(-np.eye(6), np.eye(6), "stiffness"), (asym, np.eye(6), "stiffness"),
                       (np.eye(6), -np.eye(6), "damping"), (np.eye(6), asym, "damping")]:
        with pytest.raises(ValueError, match=rf"compliant wrist {what}: expected a symmetric positive"):
            chaindyn.CompliantWrist(*args, k, b)


def test_passive_stiffness_and_damping():
    arm = plate()
    n = arm.dof
    with pytest.raises(ValueError, match=r"^stiffness\[1\]: expected a finite value ≥ 0, got -1"):
        chaindyn.Environment.passive(arm, [1.0, -1.0, 1.0][:n], np.zeros(n))
    with pytest.raises(ValueError, match=r"^damping\[0\]: expected a finite value ≥ 0"):
        chaindyn.Environment.passive(arm, np.ones(n), np.zeros(n), -np.ones(n))
    assert chaindyn.Environment.passive(arm, np.zeros(n), np.zeros(n), np.zeros(n)).kind == "passive"


def test_feedforward_needs_surface_frame():
    circle = chaindyn.Circle(np.zeros(3), 0.05, 4.0, rotation=TOOL_DOWN)
    with pytest.raises(ValueError, match=r'^constraint_feedforward: needs frame="surface"'):
        chaindyn.HybridController(circle, [10.0], kp=1.0, kd=1.0, frame="world", constraint_feedforward=True)
    assert chaindyn.HybridController(circle, [10.0], kp=1.0, kd=1.0, frame="surface", constraint_feedforward=True).constraint_feedforward


def test_unknown_names_list_the_core_names():
    circle = chaindyn.Circle(np.zeros(3), 0.05, 4.0, rotation=TOOL_DOWN)
    with pytest.raises(ValueError, match=r"^frame: expected 'world' or 'surface', got 'plate'$"):
        chaindyn.HybridController(circle, [10.0], kp=1.0, kd=1.0, frame="plate")
    assert chaindyn.Contact.point().kind == "point" and chaindyn.Contact.face().kind == "face"
    assert chaindyn.Contact.custom(np.eye(6)[:, :5]).kind == "custom"
    assert chaindyn.Environment.fixed(np.eye(4)).kind == "fixed"
    assert chaindyn.PoseReference.hold(np.eye(4)).kind == "hold"
    assert chaindyn.WrenchReference.constant(np.zeros(6)).kind == "constant"


GRASPS = [np.eye(4), np.eye(4)]


@pytest.mark.parametrize("args, message", [
    ((0.0, [0.1, 0.1, 0.1]), "mass: expected a finite value > 0, got 0"),
    ((np.nan, [0.1, 0.1, 0.1]), "mass: expected a finite value > 0, got NaN"),
    ((1.0, [0.1, -0.2, 0.0]), "size: expected three side lengths > 0 (m), got -0.2"),
    ((1e300, [1e10, 1.0, 1.0]), "size: a box of 1" + "0" * 300 + " kg with a side of 10000000000 m has an inertia beyond the floating-point range"),
    ((1e200, [1e60, 1.0, 1.0]), "size: a box of 1" + "0" * 200 + " kg with a side of 1" + "0" * 60 + " m has an inertia beyond the floating-point range"),
])
def test_a_box_takes_the_cores_mass_and_side_rules_with_the_bindings_texts(args, message):
    with pytest.raises(ValueError) as e:
        chaindyn.RigidObject.box(*args, GRASPS)
    assert str(e.value) == message
    chaindyn.RigidObject.box(1.0, [0.1, 0.2, 0.3], GRASPS)


@pytest.mark.parametrize("make, message", [
    (lambda: chaindyn.GraspContact.point(0.0), "friction: expected a finite value > 0, got 0"),
    (lambda: chaindyn.GraspContact.patch([0.04, -1.0], 0.5), "size[1]: expected a finite value > 0, got -1"),
    (lambda: chaindyn.GraspContact.suction(0.5, np.inf, 1.0, 1.0), "pull_off: expected a finite value > 0, got inf"),
    (lambda: chaindyn.GraspContact.point(1e-6), "grasp contact: friction 1e-6 is below 1e-3"),
])
def test_a_grasp_contacts_figures_take_the_cores_rule(make, message):
    with pytest.raises(ValueError) as e:
        make()
    assert str(e.value) == message
