"""`RigidObject.box(mass, size, grasp_poses, contacts=None)`: the core's solid box. Its inertia is
m/12 · diag(b² + c², a² + c², a² + b²), the same object as the general constructor builds from
it (bit for bit), with the same grasps and contacts; it pickles; bad arguments are
ValueErrors naming the argument."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import chaindyn

from twopandas import grasps, system


@pytest.mark.parametrize("mass, size", [(2.0, (0.2, 0.3, 0.15)), (0.35, (1.0, 0.01, 0.5)), (40.0, (0.6, 0.6, 0.6))])
def test_the_inertia_of_a_solid_box(mass, size):
    a, b, c = size
    box = chaindyn.RigidObject.box(mass, size, grasps())
    want = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    assert box.mass == mass
    np.testing.assert_allclose(box.inertia, want, rtol=1e-15, atol=0.0)
    assert np.count_nonzero(box.inertia - np.diag(np.diag(box.inertia))) == 0
    general = chaindyn.RigidObject(mass, box.inertia, grasps())
    assert np.array_equal(general.inertia, box.inertia) and general.mass == box.mass
    for p, q in zip(box.grasp_poses, general.grasp_poses):
        assert np.array_equal(p, q)
    for p, q in zip(box.grasp_poses, grasps()):
        np.testing.assert_allclose(p, q, atol=1e-15)
    assert [c.kind for c in box.contacts] == ["rigid", "rigid"]


def test_a_box_simulates_as_the_general_constructors_object():
    # twopandas.box builds the same 2 kg, 0.2 × 0.3 × 0.15 m box by hand.
    ref = system().object
    box = chaindyn.RigidObject.box(ref.mass, (0.2, 0.3, 0.15), grasps())
    assert np.array_equal(box.inertia, ref.inertia)


def test_contacts_and_pickling():
    patch = chaindyn.GraspContact.patch([0.04, 0.04], 0.5)
    box = chaindyn.RigidObject.box(3.0, [0.4, 0.2, 0.2], grasps(), contacts=[patch, chaindyn.GraspContact.point(0.8)])
    assert [c.kind for c in box.contacts] == ["patch", "point"]
    back = pickle.loads(pickle.dumps(box))
    assert back.mass == box.mass and np.array_equal(back.inertia, box.inertia)
    assert all(np.array_equal(p, q) for p, q in zip(back.grasp_poses, box.grasp_poses))
    assert [c.kind for c in back.contacts] == ["patch", "point"]


@pytest.mark.parametrize(
    "mass, size, poses, match",
    [
        (0.0, (0.2, 0.3, 0.15), None, r"^mass\b"),
        (-1.0, (0.2, 0.3, 0.15), None, r"^mass\b"),
        (float("nan"), (0.2, 0.3, 0.15), None, r"^mass\b"),
        (float("inf"), (0.2, 0.3, 0.15), None, r"^mass\b"),
        (2.0, (0.2, 0.0, 0.15), None, r"^size\b"),
        (2.0, (0.2, -0.3, 0.15), None, r"^size\b"),
        (2.0, (0.2, float("nan"), 0.15), None, r"^size\b"),
        (2.0, (0.2, 0.3), None, r"^size\b"),
        (2.0, (0.2, 0.3, 0.15, 0.1), None, r"^size\b"),
        (2.0, [[0.2, 0.3, 0.15]], None, r"^size\b"),
        (2.0, (1e200, 0.3, 0.15), None, r"^size\b"),
        (2.0, (0.2, 0.3, 0.15), [np.eye(4)], "^grasp_poses: "),
        (2.0, (0.2, 0.3, 0.15), [np.eye(4), np.eye(3)], r"^grasp_poses\[1\]: "),
    ],
)
def test_bad_arguments_are_value_errors_naming_them(mass, size, poses, match):
    with pytest.raises(ValueError, match=match):
        chaindyn.RigidObject.box(mass, size, grasps() if poses is None else poses)


def test_a_grasp_pose_that_is_not_rigid_is_a_model_error():
    bad = grasps()
    bad[1] = bad[1].copy()
    bad[1][:3, :3] *= 2.0
    with pytest.raises(chaindyn.ModelError):
        chaindyn.RigidObject.box(2.0, (0.2, 0.3, 0.15), bad)
