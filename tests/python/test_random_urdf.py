"""chaindyn against Pinocchio on seeded random URDF arms (see urdfgen.py)."""

import re

import numpy as np
import pytest

import chaindyn
import checks
import counts
import pinref
import urdfgen

# Twelve arms cover every combination of the options below (seed mod 2, 3 and 4) and every
# feature the generator promises (test_generator_covers_the_rules); CHAINDYN_LONG=1 runs 100.
SEEDS = range(counts.cases(12, 100))
N_STATES = 12


def _options(seed):
    """Base pose, tool pose and gravity for a seed: identity / default for some seeds."""
    rng = np.random.default_rng(10_000 + seed)
    base = urdfgen.random_pose(rng, 1.0) if seed % 4 else None
    tool = urdfgen.random_pose(rng, 0.2) if seed % 3 else None
    gravity = tuple(rng.normal(scale=5.0, size=3)) if seed % 2 else (0.0, 0.0, -9.81)
    return base, tool, gravity


@pytest.mark.parametrize("seed", SEEDS)
def test_random_arm_against_pinocchio(seed, tmp_path):
    ra = urdfgen.random_arm(seed)
    base, tool, gravity = _options(seed)
    kwargs = dict(base_link=ra.base_link, base_pose=base, tool_pose=tool, locked=ra.locked,
                  gravity=gravity)
    if seed % 2:
        arm = chaindyn.Arm.from_urdf_string(ra.xml, ra.tip_link, **kwargs)
    else:
        path = tmp_path / f"random_arm_{seed}.urdf"
        path.write_text(ra.xml)
        arm = chaindyn.Arm.from_urdf(str(path), ra.tip_link, **kwargs)
    ref = pinref.PinArm(ra.xml, ra.tip_link, ra.base_link, base, tool, ra.locked, gravity)

    assert arm.dof == ra.dof == ref.dof
    assert list(arm.joint_names) == ra.joint_names == ref.joint_names
    for name in ra.ignored_joints:
        assert name not in arm.joint_names

    rng = np.random.default_rng(seed)
    states = checks.random_states(rng, ra.lower, ra.upper, N_STATES)
    failures = []
    for qty in checks.QUANTITIES:
        failures += checks.compare(qty, arm, ref, states, f"seed {seed}")
    assert not failures, (f"{len(failures)} mismatches on random arm {seed} "
                          f"({ra.dof} joints {ra.joint_types}); first:\n" + "\n".join(failures[:3]))


def test_generator_is_deterministic():
    assert urdfgen.random_arm(5).xml == urdfgen.random_arm(5).xml
    assert urdfgen.random_arm(5).xml != urdfgen.random_arm(6).xml


def test_generator_covers_the_rules():
    """Across the seeds used above, every feature the generator promises appears."""
    arms = [urdfgen.random_arm(s) for s in SEEDS]
    types = {t for a in arms for t in a.joint_types}
    assert types == {"revolute", "prismatic", "continuous"}
    assert any(re.search(r'<link name="link\d+"/>', a.xml) for a in arms)  # massless links
    assert any(a.base_link == "mount" for a in arms)
    assert any(a.ignored_joints for a in arms)
    assert any("tool_slider_joint" in a.locked for a in arms)
    assert all("branch_joint" in a.locked for a in arms)
    assert any("_ext\" type=\"fixed\"" in a.xml for a in arms)
    assert max(a.dof for a in arms) >= 7
