"""The decoupled controller's force policies from Python (docs/theory.md §10): the
``set_force_policy`` / ``force_policy`` API and its bad input, the diagnostics' force report,
the default policy leaving the law bit for bit as it was, the record's ``force_policy``
channel with ``to_dict``, ``run_batch`` and the summary's counts, a friction run whose
program is solved at every row, and an infeasible one (effort limits far too small for the
box) marked fallback; a plant with patch grasps whose solved plans are checked against the
wrenches it realises (violated without the damping compensation, solved beside a rigid grasp),
and contact figures beyond their bounds refused."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import chaindyn
import twopandas

FIXED = {"internal": "fixed", "margin": None, "objective": None, "reference_weight": None, "load": "schedule"}


def _controller(model=None):
    m = model if model is not None else twopandas.system(0.5)
    return chaindyn.DecoupledController(m, q0=twopandas.q0())


def _lift(ctrl):
    """Lift the box 5 cm in 0.5 s (the controller's own object pose at q0 to a raised one)."""
    start = ctrl.model.terms(twopandas.q0(), np.zeros(14)).object_pose
    end = start.copy()
    end[2, 3] += 0.05
    ctrl.pose = chaindyn.PoseReference.minimum_jerk(start, end, 0.0, 0.5)
    return ctrl


def test_the_policy_api_round_trips_and_defaults_to_fixed():
    ctrl = _controller()
    assert ctrl.force_policy == FIXED
    ctrl.set_force_policy("friction")
    assert ctrl.force_policy == {"internal": "friction", "margin": 0.1, "objective": "squeeze",
                                 "reference_weight": 0.0, "load": "schedule"}
    ctrl.set_force_policy("friction", margin=0.25, objective="torque", reference_weight=2.5, load="optimal")
    assert ctrl.force_policy == {"internal": "friction", "margin": 0.25, "objective": "torque",
                                 "reference_weight": 2.5, "load": "optimal"}
    ctrl.set_force_policy(load="capacity")
    assert ctrl.force_policy == dict(FIXED, load="capacity")
    # The policy is part of the controller's configuration: copies keep it.
    assert ctrl.copy().force_policy == ctrl.force_policy
    ctrl.set_force_policy()
    assert ctrl.force_policy == FIXED


@pytest.mark.parametrize("kwargs, match", [
    ({"internal": "sliding"}, r"internal: expected \"fixed\" or \"friction\", got \"sliding\""),
    ({"load": "even"}, r"load: expected \"schedule\", \"capacity\" or \"optimal\", got \"even\""),
    ({"internal": "friction", "margin": 1.0}, r"margin: expected a number in \[1e-4, 1\), got 1"),
    ({"internal": "friction", "margin": -0.1}, r"margin: expected a number in \[1e-4, 1\)"),
    ({"internal": "friction", "margin": 0.0}, r"margin: expected a number in \[1e-4, 1\), got 0"),
    ({"internal": "friction", "margin": 9e-5}, r"margin: expected a number in \[1e-4, 1\)"),
    ({"internal": "friction", "margin": math.nan}, r"margin: expected a number in \[1e-4, 1\)"),
    ({"internal": "friction", "objective": "grip"}, r"objective"),
    ({"internal": "friction", "reference_weight": -1.0}, r"reference_weight"),
    ({"internal": "friction", "reference_weight": math.inf}, r"reference_weight"),
    ({"margin": 0.1}, r"margin: only with internal=\"friction\""),
    ({"objective": "squeeze"}, r"objective: only with internal=\"friction\""),
    ({"reference_weight": 0.0}, r"reference_weight: only with internal=\"friction\""),
])
def test_bad_policies_raise_value_error_and_change_nothing(kwargs, match):
    ctrl = _controller()
    ctrl.set_force_policy("friction", margin=0.2, load="capacity")
    before = ctrl.force_policy
    with pytest.raises(ValueError, match=match):
        ctrl.set_force_policy(**kwargs)
    assert ctrl.force_policy == before
    with pytest.raises(TypeError):
        ctrl.set_force_policy("friction", 0.1)   # margin is keyword-only


def test_the_default_policy_leaves_the_law_bit_for_bit_and_reports_fixed():
    q, qd = twopandas.q0(), np.zeros(14)
    plain = _lift(_controller())
    explicit = _lift(_controller())
    explicit.set_force_policy("fixed", load="schedule")
    for t in (0.0, 0.1, 0.25):
        np.testing.assert_array_equal(explicit.torque(q, qd, t), plain.torque(q, qd, t))
    d = explicit.last
    assert d.force_status == "fixed" and d.force_violation == 0.0
    assert d.force_c1 == d.c1 == 0.5
    np.testing.assert_array_equal(d.force_eps, d.eps_desired)
    assert d.force_eps.shape == (6,) and d.force_y.shape == (6,)


def _panda_effort():
    """(14,) the effort limits of both arms' seven joints, read from the URDF text."""
    root = ET.parse(twopandas.PANDA_URDF).getroot()
    limits = {j.get("name"): float(j.find("limit").get("effort")) for j in root.iter("joint")
              if j.get("type") == "revolute" and j.find("limit") is not None}
    one = [limits[f"panda_joint{i}"] for i in range(1, 8)]
    return np.array(one * 2)


def test_friction_policy_with_rigid_grasps_keeps_the_reference_when_it_is_admissible():
    # Rigid grasps have no cone rows and no normal force to squeeze: the program's optimum is
    # the reference itself (its regularisation pulls ε_d to ε_ref) when the fixed law's torque
    # is inside the effort limits, and the nearest admissible ε_d when it is not.
    q, qd = twopandas.q0(), np.zeros(14)
    effort = _panda_effort()
    for eps, admissible in [(np.zeros(6), True), (np.array([0.0, 0.0, -20.0, 0.0, 0.0, 0.0]), False)]:
        fixed = _lift(chaindyn.DecoupledController(twopandas.system(0.5), q0=q, eps=eps))
        friction = _lift(chaindyn.DecoupledController(twopandas.system(0.5), q0=q, eps=eps))
        friction.set_force_policy("friction", margin=0.1)
        tau_fixed = fixed.torque(q, qd, 0.2)
        tau = friction.torque(q, qd, 0.2)
        d = friction.last
        assert d.force_status == "solved" and d.force_violation == 0.0
        # The motion channel's Y does not depend on the force policy (the default one does
        # not form it); it carries the box.
        np.testing.assert_array_equal(fixed.last.force_y, np.zeros(6))
        other = _lift(chaindyn.DecoupledController(twopandas.system(0.5), q0=q, eps=eps))
        other.set_force_policy("fixed", load="capacity")
        other.torque(q, qd, 0.2)
        np.testing.assert_allclose(d.force_y, other.last.force_y, rtol=0.0, atol=1e-12)
        assert d.force_y[2] > 0.9 * 2.0 * 9.81
        excess = np.max(np.abs(tau_fixed) - effort)
        if admissible:
            assert excess < -1.0
            np.testing.assert_allclose(tau, tau_fixed, rtol=0.0, atol=1e-9 * np.max(np.abs(tau_fixed)))
            np.testing.assert_allclose(d.force_eps, fixed.last.eps_desired, rtol=0.0, atol=1e-9)
        else:
            assert excess > 3.0                                    # the fixed law asks too much
            assert np.max(np.abs(tau) - effort) <= 1e-9 * np.max(effort)
            assert np.linalg.norm(d.force_eps - fixed.last.eps_desired) > 1.0


def test_a_friction_run_is_solved_at_every_row_and_summarised():
    plant = twopandas.system(0.5)
    ctrl = _lift(_controller())
    ctrl.set_force_policy("friction", margin=0.1, load="capacity")
    rec = chaindyn.Simulation(plant, ctrl, dt=1e-3).run(0.05)
    assert rec.force_policy.dtype == np.uint8 and rec.force_policy.shape == (len(rec),) == (51,)
    assert np.all(rec.force_policy == 1)
    assert rec.to_dict()["force_policy"] is rec.force_policy
    s = rec.summary()
    assert s["force_policy_solved_steps"] == 51 and s["force_policy_fallback_steps"] == 0
    # The fixed policy's rows say 0, and so do ZeroTorque's.
    fixed = chaindyn.Simulation(plant, _lift(_controller()), dt=1e-3).run(0.01)
    assert np.all(fixed.force_policy == 0)
    assert fixed.summary()["force_policy_solved_steps"] == 0
    free = chaindyn.Simulation(plant, chaindyn.ZeroTorque(14), dt=1e-3, q0=twopandas.q0()).run(0.005)
    assert np.all(free.force_policy == 0) and free.force_policy.shape == (6,)
    # run_batch stacks the channel like the others.
    sim = chaindyn.Simulation(plant, ctrl, dt=1e-3)
    out = sim.run_batch(np.stack([twopandas.q0()] * 2), 0.01)
    assert out["force_policy"].shape == (2, 11) and out["force_policy"].dtype == np.uint8
    np.testing.assert_array_equal(out["force_policy"], np.ones((2, 11), dtype=np.uint8))


def _weak_pandas(scale):
    """The two Pandas and the box with every joint's effort limit scaled by ``scale``."""
    text = twopandas.PANDA_URDF.read_text()
    weak = text.replace('effort="87.0"', f'effort="{87.0 * scale}"').replace('effort="12.0"', f'effort="{12.0 * scale}"')
    assert weak != text

    def arm(base_y, yaw):
        return chaindyn.Arm.from_urdf_string(weak, "panda_hand", locked=twopandas.LOCKED,
                                             base_pose=twopandas.homogeneous(twopandas.rot_z(yaw), (0.0, base_y, 0.0)),
                                             tool_pose=twopandas.homogeneous(p=(0.0, 0.0, 0.1)))
    return chaindyn.DualArm(arm(-0.75, math.pi / 2), arm(0.75, -math.pi / 2), twopandas.box(), c1=0.5)


def test_an_infeasible_program_falls_back_and_the_record_says_so():
    # With 1 % of the Panda's effort the arms cannot even hold themselves: no internal wrench
    # keeps every joint inside its limit.
    model = _weak_pandas(0.01)
    ctrl = chaindyn.DecoupledController(model, q0=twopandas.q0())
    ctrl.set_force_policy("friction", margin=0.1)
    ctrl.torque(twopandas.q0(), np.zeros(14), 0.0)
    d = ctrl.last
    assert d.force_status == "fallback"
    assert d.force_violation > 0.0 and math.isfinite(d.force_violation)
    rec = chaindyn.Simulation(model, ctrl, dt=1e-3, torque_limits=False).run(0.01)
    assert np.all(rec.force_policy == 2)
    s = rec.summary()
    assert s["force_policy_fallback_steps"] == len(rec) == 11 and s["force_policy_solved_steps"] == 0


# --- plans checked against the plant ------------------------------------------------------


def _patch_plant(contacts):
    a, b, c = twopandas.SIZE
    k = twopandas.MASS / 12.0
    inertia = np.diag([k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b)])
    obj = chaindyn.RigidObject(twopandas.MASS, inertia, twopandas.grasps(), contacts=contacts)
    a1, a2 = twopandas._arms((0.0, 0.0, -9.81))
    return chaindyn.DualArm(a1, a2, obj, c1=0.5)


def test_solved_plans_are_checked_against_the_wrenches_the_plant_realises():
    patch = chaindyn.GraspContact.patch((0.04, 0.04), 0.5)
    tol = 1e-4
    # Beside a rigid grasp the patch is kept pressed: every row solved, its margin held. The
    # plant without joint damping is the controller's model.
    plant = _patch_plant([chaindyn.GraspContact.rigid(), patch])
    ctrl = _lift(chaindyn.DecoupledController(plant, q0=twopandas.q0()))
    ctrl.set_force_policy("friction", margin=0.1)
    rec = chaindyn.Simulation(plant, ctrl, dt=1e-3, damping=np.zeros(14)).run(0.1)
    assert np.all(rec.force_policy == 1)
    assert np.all(np.isinf(rec.grasp_margin[:, 0]))
    assert rec.grasp_margin[:, 1].min() >= 0.1 - tol and np.all(rec.grasp_normal[:, 1] >= 1.0 - 1e-6)
    # With the URDF's damping, which this controller does not compensate, the realised wrenches
    # drift off the plan: those rows are "violated", and the summary counts them.
    plant = _patch_plant([patch, patch])
    ctrl = _lift(chaindyn.DecoupledController(plant, q0=twopandas.q0()))
    ctrl.set_force_policy("friction", margin=0.1)
    rec = chaindyn.Simulation(plant, ctrl, dt=1e-3).run(0.5)
    least = rec.grasp_margin.min(axis=1)
    violated = rec.force_policy == 3
    assert violated.any() and np.all(rec.force_policy[~violated] == 1)
    assert np.all(least[violated] < 0.1 - tol) and np.all(least[~violated] >= 0.1 - tol)
    s = rec.summary()
    assert s["force_policy_violated_steps"] == int(violated.sum())
    assert s["force_policy_solved_steps"] + s["force_policy_violated_steps"] == len(rec)


@pytest.mark.parametrize("make, match", [
    (lambda: chaindyn.GraspContact.patch((0.04, 0.04), 1e12), r"friction 1000000000000 is above 10"),
    (lambda: chaindyn.GraspContact.patch((1e-12, 0.04), 0.5), r"patch size a 1e-12 is below 2e-6"),
    (lambda: chaindyn.GraspContact.point(1e-4), r"friction 0.0001 is below 1e-3"),
    (lambda: chaindyn.GraspContact.suction(10.5, 30.0, 2.0, 1.0), r"friction 10.5 is above 10"),
    (lambda: chaindyn.GraspContact.suction(0.5, 1e13, 2.0, 1.0), r"pull-off force"),
    (lambda: chaindyn.GraspContact.suction(0.5, 30.0, 1e-12, 1.0), r"moment limit 1e-12 is below 1e-5"),
])
def test_contact_figures_beyond_their_bounds_raise_value_error(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_the_contact_bounds_themselves_are_accepted():
    assert chaindyn.GraspContact.patch((2e-6, 2e-6), 10.0).figures == {"size": (2e-6, 2e-6), "friction": 10.0}
    assert chaindyn.GraspContact.point(1e-3).figures == {"friction": 1e-3}
    assert chaindyn.GraspContact.suction(1e-3, 1e12, 1e12, 1e12).kind == "suction"
    assert chaindyn.GraspContact.suction(0.5, 1e-300, 1e-5, 1e-5).kind == "suction"


def test_absent_figures_take_the_cores_defaults_and_the_docstring_states_them():
    core = chaindyn._chaindyn._defaults()["force_policy"]
    ctrl = _controller()
    ctrl.set_force_policy("friction")
    p = ctrl.force_policy
    assert (p["margin"], p["objective"], p["reference_weight"]) == (core["margin"], core["objective"], core["reference_weight"])
    doc = chaindyn.DecoupledController.set_force_policy.__doc__
    assert f"default {core['margin']}" in doc and f"reference_weight ≥ 0 (default {core['reference_weight']:g})" in doc
    with pytest.raises(ValueError, match=r"^margin: expected a number in \[1e-4, 1\), got 0\.00005$"):
        ctrl.set_force_policy("friction", margin=core["min_margin"] / 2)
    ctrl.set_force_policy("friction", margin=core["min_margin"])
    assert ctrl.force_policy["margin"] == core["min_margin"]
