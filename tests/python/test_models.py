"""The shipped robot descriptions from Python (``chaindyn.models``): the same text as the
repository's ``models/`` files, the same arms as loading those files, options passed through,
and clear errors."""

from __future__ import annotations

import doctest
from pathlib import Path

import numpy as np
import pytest

import chaindyn
from chaindyn import models

ROOT = Path(__file__).resolve().parents[2]
FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


@pytest.mark.parametrize("name", ["panda", "ur5", "spring_plate"])
def test_the_embedded_text_is_the_repository_file(name):
    assert models.urdf(name) == (ROOT / "models" / f"{name}.urdf").read_text(encoding="utf-8")
    assert chaindyn._chaindyn.shipped_urdf(name) == models.urdf(name)


def test_names():
    assert models.names() == ["panda", "ur5", "spring_plate"]
    assert chaindyn._chaindyn.SHIPPED_ARMS == ["panda", "ur5"]
    assert chaindyn._chaindyn.SHIPPED_ENVIRONMENTS == ["spring_plate"]
    assert set(models.DEFAULTS) == set(models.names())


@pytest.mark.parametrize("name, tip, locked, dof", [
    ("panda", "panda_hand", FINGERS, 7),
    ("ur5", "tool0", {}, 6),
    ("spring_plate", "plate_surface", {}, 3),
])
def test_a_shipped_arm_is_the_file_loaded_with_the_default_options(name, tip, locked, dof):
    shipped = getattr(models, name)()
    from_file = chaindyn.Arm.from_urdf(ROOT / "models" / f"{name}.urdf", tip, locked=locked)
    assert shipped.dof == from_file.dof == dof
    assert shipped.tip_link == tip
    assert shipped.joint_names == from_file.joint_names
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1, 1, (3, dof))
        np.testing.assert_array_equal(shipped.rnea(q, qd, qdd), from_file.rnea(q, qd, qdd))
        np.testing.assert_array_equal(shipped.mass_matrix(q), from_file.mass_matrix(q))


def test_options_pass_through():
    base = models.translation(0.1, -0.2, 0.3)
    tool = models.translation(0.0, 0.0, 0.1)
    arm = models.panda(base_pose=base, tool_pose=tool, gravity=[0.0, 0.0, -1.62])
    ref = chaindyn.Arm.from_urdf_string(models.urdf("panda"), "panda_hand", base_pose=base,
                                        tool_pose=tool, locked=FINGERS, gravity=[0.0, 0.0, -1.62])
    np.testing.assert_array_equal(arm.base_pose, base)
    np.testing.assert_array_equal(arm.tool_pose, ref.tool_pose)
    q = np.linspace(-0.5, 0.5, 7)
    np.testing.assert_array_equal(arm.gravity_torques(q), ref.gravity_torques(q))
    np.testing.assert_array_equal(arm.fk(q), ref.fk(q))
    # Fingers locked elsewhere, or a different tip.
    closed = models.panda(locked={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0})
    assert closed.dof == 7
    # Closed fingers move their mass towards the hand axis: the inertia seen by the wrist changes.
    assert not np.array_equal(closed.mass_matrix(q), models.panda().mass_matrix(q))
    wrist = models.ur5(tip_link="wrist_3_link")
    assert wrist.tip_link == "wrist_3_link" and wrist.dof == 6


def test_errors():
    with pytest.raises(chaindyn.ModelError, match=r'unknown shipped model "kuka", expected one of "panda", "ur5", "spring_plate"'):
        models.load("kuka")
    with pytest.raises(chaindyn.ModelError, match="unknown shipped model"):
        models.urdf("")
    with pytest.raises(chaindyn.ModelError, match="unknown tip link 'nowhere'"):
        models.ur5(tip_link="nowhere")
    # The Panda cut at its hand needs its fingers locked.
    with pytest.raises(chaindyn.ModelError, match="panda_finger_joint1"):
        models.panda(locked={})
    with pytest.raises(ValueError):
        models.panda(base_pose=np.ones((4, 4)))


def test_the_module_examples_run():
    failed, attempted = doctest.testmod(models, verbose=False)
    assert attempted >= 5 and failed == 0
