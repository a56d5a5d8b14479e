"""chaindyn against Pinocchio on arms from example-robot-data (≥100 random states each)."""

import functools

import numpy as np
import pytest

import chaindyn
import checks
import pinref
import robots

N_STATES = 100
CASE_BY_ID = {c.id: c for c in robots.CASES}


@functools.lru_cache(maxsize=None)
def _setup(case_id):
    case = CASE_BY_ID[case_id]
    arm, ref = pinref.arm_and_reference(case)
    rng = np.random.default_rng(sum(map(ord, case_id)))
    states = checks.random_states(rng, ref.lower, ref.upper, N_STATES)
    return arm, ref, states


@pytest.mark.parametrize("case_id", list(CASE_BY_ID))
def test_model_matches(case_id):
    case = CASE_BY_ID[case_id]
    arm, ref, _ = _setup(case_id)
    assert arm.dof == case.dof == ref.dof
    assert list(arm.joint_names) == ref.joint_names
    assert case.tip_link in arm.link_names
    np.testing.assert_array_equal(arm.base_pose, case.base_pose)
    np.testing.assert_array_equal(arm.tool_pose, case.tool_pose)
    np.testing.assert_array_equal(arm.gravity, np.asarray(case.gravity))


@pytest.mark.parametrize("qty", checks.QUANTITIES)
@pytest.mark.parametrize("case_id", list(CASE_BY_ID))
def test_against_pinocchio(case_id, qty):
    arm, ref, states = _setup(case_id)
    failures = checks.compare(qty, arm, ref, states, case_id)
    assert not failures, f"{len(failures)} mismatches; first:\n" + "\n".join(failures[:3])


def test_from_file_equals_from_string():
    case = CASE_BY_ID["panda"]
    a = chaindyn.Arm.from_urdf(case.path, case.tip_link, locked=case.locked_dict)  # os.PathLike
    b = chaindyn.Arm.from_urdf_string(case.path.read_text(), case.tip_link, locked=case.locked_dict)
    rng = np.random.default_rng(7)
    q, qd = rng.normal(size=7), rng.normal(size=7)
    np.testing.assert_array_equal(a.fk(q), b.fk(q))
    np.testing.assert_array_equal(a.mass_matrix(q), b.mass_matrix(q))
    np.testing.assert_array_equal(a.nonlinear_effects(q, qd), b.nonlinear_effects(q, qd))
