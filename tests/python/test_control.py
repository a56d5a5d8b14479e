"""The decoupled controller from Python (docs/theory.md §5, Unseren Part 2 eqs. (22)–(25)): exact
decoupling on random consistent states with a perfect model, τᵖ and τˢ against their
definitions from the closed-chain terms, the full law's references, integral and load
distribution, its references and settable properties, and bad input (ValueError naming the
argument; c1 outside [0, 1] is the core's ModelError, also a ValueError)."""

import copy
import functools
import math

import numpy as np
import pytest

import chaindyn
import dualcase
import twopandas

N_STATES = 10


@functools.lru_cache(maxsize=None)
def _case(case_id):
    """(DualArm factory, closed q0) for the two Pandas of the lift and the dualcase systems."""
    if case_id == "two_pandas_box":
        return (lambda c1: twopandas.system(c1)), twopandas.q0()
    s = dualcase.setup(case_id)
    return s.system, s.q0


CASE_IDS = ["two_pandas_box"] + [c.id for c in dualcase.CASES]


def assert_close(what, got, ref, tol):
    """max |got − ref| ≤ tol · max(1, max |ref|) (the Rust tests' assert_close)."""
    got, ref = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    assert got.shape == ref.shape, f"{what}: shape {got.shape}, expected {ref.shape}"
    scale = max(1.0, float(np.max(np.abs(ref)))) if ref.size else 1.0
    err = float(np.max(np.abs(got - ref))) if ref.size else 0.0
    assert err <= tol * scale, f"{what}: error {err:.3e} exceeds {tol:.1e} × {scale:.3e}"


def _states(sys, q0, seed, n=N_STATES):
    rng = np.random.default_rng(seed)
    return dualcase.consistent_states(sys, q0, rng, n, spread=0.15), rng


# --- eqs. (24)-(25): exact decoupling with a perfect model ------------------------------

@pytest.mark.parametrize("reduction", ["object", "joints"])
@pytest.mark.parametrize("case_id", CASE_IDS)
def test_perfect_model_decouples_the_channels(case_id, reduction):
    make, q0 = _case(case_id)
    plant = make(0.4)
    ctrl = chaindyn.DecoupledController(make(0.4), reduction, q0=q0)
    assert ctrl.kind == reduction
    k = plant.chain_dof
    expected_selection = plant.dof - 12 if reduction == "object" else k
    assert len(ctrl.selection) == expected_selection
    states, rng = _states(plant, q0, 31 + len(case_id))
    for q, qd, _ in states:
        tau1s = rng.uniform(-20.0, 20.0, 6)
        tau2s = rng.uniform(-3.0, 3.0, k)
        tau = ctrl.tau_p(q, qd) + ctrl.tau_s(q, qd, tau1s, tau2s)
        red = plant.reduction(q, qd, kind=ctrl.kind, selection=ctrl.selection)
        nu_dot, eps = plant.reduced_forward_dynamics(q, qd, tau, red)
        assert_close("ν̇ = τ₂ˢ (24)", nu_dot, tau2s, 1e-9)
        assert_close("ε = τ₁ˢ (25)", eps, tau1s, 1e-9)
        # The independent KKT solve agrees.
        assert_close("ε from the KKT solve", plant.forward_dynamics(q, qd, tau).eps, tau1s, 1e-9)


@pytest.mark.parametrize("reduction", ["object", "joints"])
@pytest.mark.parametrize("case_id", CASE_IDS)
def test_tau_p_and_tau_s_match_their_definitions(case_id, reduction):
    # τᵖ = −D* (Π Ȧ*q̇ + Σ Ḃq̇) + H_B*q̇ + C + H_A* (22); τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ (23), from the
    # closed chain's own terms and reduction.
    make, q0 = _case(case_id)
    sys = make(0.3)
    ctrl = chaindyn.DecoupledController(make(0.3), reduction, q0=q0)
    states, rng = _states(sys, q0, 7 + len(case_id), n=5)
    for q, qd, _ in states:
        t = sys.terms(q, qd)
        r = sys.reduction(q, qd, kind=reduction, selection=ctrl.selection)
        tau_p = -t.D_star @ (r.Pi @ t.A_star_dot_qd + r.Sigma @ r.B_dot_qd) + t.H_B_qd + t.C + t.H_A
        assert_close("τᵖ (22)", ctrl.tau_p(q, qd), tau_p, 1e-10)
        tau1s, tau2s = rng.normal(size=6), rng.normal(size=sys.chain_dof)
        tau_s = t.A_star.T @ tau1s + t.D_star @ (r.Sigma @ tau2s)
        assert_close("τˢ (23)", ctrl.tau_s(q, qd, tau1s, tau2s), tau_s, 1e-10)


# --- the full law -----------------------------------------------------------------------

def _block_rotation(R):
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    return out


def test_torque_at_rest_on_the_reference_is_the_feedforward_of_the_squeeze():
    # At q0 at rest with the default hold reference there is no pose, velocity or posture
    # error: τ₂ˢ = 0 and τ₁ˢ = ε_d, the object-frame reference turned into the world.
    s = dualcase.setup("panda+panda")   # its object frame is tilted (object_rpy ≠ 0)
    sys = s.system(0.3)
    eps_obj = np.array([3.0, -20.0, 5.0, 0.4, -0.2, 0.7])
    ctrl = chaindyn.DecoupledController(sys, q0=s.q0, eps=eps_obj)
    qd = np.zeros(sys.dof)
    R = sys.terms(s.q0, qd).object_pose[:3, :3]
    assert abs(R[0, 0] - 1.0) > 1e-3
    eps_world = _block_rotation(R) @ eps_obj
    expected = ctrl.tau_p(s.q0, qd) + ctrl.tau_s(s.q0, qd, eps_world, np.zeros(sys.chain_dof))
    assert_close("τ at rest", ctrl.torque(s.q0, qd, 0.0), expected, 1e-12)
    d = ctrl.last
    assert d.time == 0.0 and d.c1 == 0.3
    assert_close("ε_d (world)", d.eps_desired, eps_world, 1e-14)
    assert_close("pose error", d.pose_error, np.zeros(6), 1e-12)
    np.testing.assert_array_equal(d.reference_pose, d.object_pose)
    assert d.eps_measured is None
    assert d.reference_twist.shape == d.reference_accel.shape == d.integral.shape == (6,)


def test_the_integral_follows_the_measured_internal_wrench():
    sys = twopandas.system(0.5)
    q0 = twopandas.q0()
    squeeze = chaindyn.WrenchReference.squeeze([0.0, -0.15, 0.0], [0.0, 0.15, 0.0], 20.0)
    ctrl = chaindyn.DecoupledController(sys, q0=q0, eps=squeeze, ki=[1, 2, 3, 4, 5, 6], c1=0.3)
    qd = np.zeros(14)
    rng = np.random.default_rng(5)
    f = (rng.normal(size=6), rng.normal(size=6))
    # Without measurements the integral does not move.
    ctrl.torque(q0, qd, 0.0)
    ctrl.torque(q0, qd, 0.1)
    np.testing.assert_array_equal(ctrl.last.integral, np.zeros(6))
    # ε_m = c1 L2 f2 − c2 L1 f1 (docs/theory.md §2); the integral of ε_d − ε_m starts at the first
    # measured call.
    L = sys.terms(q0, qd).L
    eps_m = 0.3 * L[1] @ f[1] - 0.7 * L[0] @ f[0]
    ctrl.torque(q0, qd, 0.2, f=f)
    assert_close("ε_m", ctrl.last.eps_measured, eps_m, 1e-12)
    np.testing.assert_array_equal(ctrl.last.integral, np.zeros(6))
    tau = ctrl.torque(q0, qd, 0.25, f=np.array(f))   # a (2, 6) array works too
    integral = (ctrl.last.eps_desired - eps_m) * 0.05
    assert_close("∫ (ε_d − ε_m)", ctrl.last.integral, integral, 1e-12)
    tau1s = ctrl.last.eps_desired + np.arange(1, 7) * integral
    expected = ctrl.tau_p(q0, qd) + ctrl.tau_s(q0, qd, tau1s, np.zeros(8))
    assert_close("τ with the integral", tau, expected, 1e-12)
    ctrl.reset()
    assert ctrl.last is None
    ctrl.torque(q0, qd, 0.3, f=f)
    np.testing.assert_array_equal(ctrl.last.integral, np.zeros(6))


def test_the_load_distribution_schedule_is_applied():
    sys = twopandas.system(0.5)
    q0 = twopandas.q0()
    ctrl = chaindyn.DecoupledController(sys, q0=q0, c1=chaindyn.Schedule.ramp(0.2, 0.8, 1.0, 2.0))
    qd = np.zeros(14)
    for t, c1 in [(0.0, 0.2), (2.0, 0.5), (5.0, 0.8)]:
        tau = ctrl.torque(q0, qd, t)
        assert ctrl.last.c1 == pytest.approx(c1, abs=1e-15)
        # τ equals the perfect-model law of a closed chain with that load distribution.
        ref = chaindyn.DecoupledController(twopandas.system(c1), q0=q0)
        assert_close(f"τ at c1 = {c1}", tau, ref.torque(q0, qd, t), 1e-12)


# --- references and properties ----------------------------------------------------------

def _pose(R, p):
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


def _log3(R):
    """Rotation vector of R (accurate for small angles: atan2, not acos)."""
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * np.linalg.norm(w)
    if s == 0.0:
        return np.zeros(3)
    return w * math.atan2(s, 0.5 * (np.trace(R) - 1.0)) / (2.0 * s)


def _finite_difference_check(ref, t, h=1e-6):
    (Xa, va, _), (Xb, vb, ab), (Xc, vc, _) = ref.sample(t - h), ref.sample(t), ref.sample(t + h)
    v = (Xc[:3, 3] - Xa[:3, 3]) / (2 * h)
    w = (_log3(Xc[:3, :3] @ Xb[:3, :3].T) - _log3(Xa[:3, :3] @ Xb[:3, :3].T)) / (2 * h)
    assert_close(f"{ref.kind} twist at {t}", vb, np.concatenate([v, w]), 1e-7)
    assert_close(f"{ref.kind} accel at {t}", ab, (vc - va) / (2 * h), 1e-6)


def test_pose_references():
    X0 = _pose(twopandas.rot_z(0.3), [0.5, 0.0, 0.4])
    X1 = _pose(twopandas.rot_z(0.8), [0.5, 0.1, 0.6])
    hold = chaindyn.PoseReference.hold(X0)
    X, v, a = hold.sample(12.0)
    assert hold.kind == "hold"
    np.testing.assert_array_equal(X, X0)
    assert v.shape == a.shape == (6,) and not v.any() and not a.any()

    mj = chaindyn.PoseReference.minimum_jerk(X0, X1, 0.5, 2.0)
    assert mj.kind == "minimum_jerk"
    np.testing.assert_allclose(mj.sample(0.0)[0], X0, atol=1e-15)
    np.testing.assert_allclose(mj.sample(3.0)[0], X1, atol=1e-14)
    X, v, _ = mj.sample(1.5)   # halfway: s = 1/2, peak speed 15/8 · Δ / T
    assert_close("halfway position", X[:3, 3], [0.5, 0.05, 0.5], 1e-14)
    assert_close("halfway speed", v[:3], np.array([0.0, 0.1, 0.2]) * 15 / 16, 1e-14)
    for t in [0.7, 1.5, 2.2]:
        _finite_difference_check(mj, t)

    sin = chaindyn.PoseReference.sinusoid(X0, [0.05, 0.0, 0.02, 0.0, 0.1, 0.05], 0.5, phase=0.3)
    assert sin.kind == "sinusoid"
    for t in [0.0, 0.4, 1.3]:
        _finite_difference_check(sin, t)
    assert "minimum_jerk" in repr(mj) and "sinusoid" in repr(sin)


def test_wrench_references_and_schedules():
    squeeze = chaindyn.WrenchReference.squeeze([0.0, -0.15, 0.0], [0.0, 0.15, 0.0], 20.0)
    assert squeeze.shape == (6,) and squeeze.dtype == np.float64
    np.testing.assert_array_equal(squeeze, [0.0, -20.0, 0.0, 0.0, 0.0, 0.0])
    c = chaindyn.WrenchReference.constant(squeeze)
    np.testing.assert_array_equal(c.sample(3.0), squeeze)
    s = chaindyn.WrenchReference.step(squeeze, 2.5 * squeeze, 0.5)
    assert (c.kind, s.kind) == ("constant", "step")
    np.testing.assert_array_equal(s.sample(0.49), squeeze)
    np.testing.assert_array_equal(s.sample(0.5), 2.5 * squeeze)

    assert chaindyn.Schedule.constant(0.3).sample(7.0) == 0.3
    st = chaindyn.Schedule.step(0.5, 0.8, 1.0)
    assert (st.sample(0.999), st.sample(1.0)) == (0.5, 0.8)
    r = chaindyn.Schedule.ramp(0.2, 0.8, 1.0, 2.0)
    assert [r.sample(t) for t in (0.0, 2.0, 9.0)] == pytest.approx([0.2, 0.5, 0.8], abs=1e-15)
    assert r.kind == "ramp" and "ramp" in repr(r)


def test_settable_properties_and_copies():
    sys = twopandas.system()
    q0 = twopandas.q0()
    ctrl = chaindyn.DecoupledController(sys, q0=q0, kp=[1, 2, 3, 4, 5, 6], kd=7.0, posture_kp=3.0, c1=0.25)
    # Defaults of the core's Gains::default().
    np.testing.assert_array_equal(ctrl.ki, np.full(6, 5.0))
    assert ctrl.posture_kd == 10.0
    np.testing.assert_array_equal(ctrl.kp, [1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(ctrl.kd, np.full(6, 7.0))
    assert ctrl.posture_kp == 3.0
    assert ctrl.c1.kind == "constant" and ctrl.c1.sample(0.0) == 0.25
    assert ctrl.model.c1 == 0.5 and ctrl.model.dof == ctrl.dof == 14
    np.testing.assert_array_equal(ctrl.q0, q0)
    np.testing.assert_array_equal(ctrl.posture, q0[ctrl.selection])
    # The default pose reference holds the object where it is at q0.
    X0 = sys.terms(q0, np.zeros(14)).object_pose
    assert ctrl.pose.kind == "hold"
    np.testing.assert_allclose(ctrl.pose.sample(0.0)[0], X0, atol=1e-15)
    assert ctrl.eps.kind == "constant" and not ctrl.eps.sample(0.0).any()

    ctrl.kp = 50.0
    ctrl.ki = np.arange(6.0)
    ctrl.posture = [0.1, 0.2]
    ctrl.eps = chaindyn.WrenchReference.step(np.zeros(6), np.ones(6), 1.0)
    ctrl.c1 = chaindyn.Schedule.step(0.5, 0.8, 1.0)
    ctrl.pose = chaindyn.PoseReference.hold(np.eye(4))
    np.testing.assert_array_equal(ctrl.kp, np.full(6, 50.0))
    np.testing.assert_array_equal(ctrl.ki, np.arange(6.0))
    np.testing.assert_array_equal(ctrl.posture, [0.1, 0.2])
    assert (ctrl.eps.kind, ctrl.c1.kind) == ("step", "step")
    np.testing.assert_array_equal(ctrl.pose.sample(0.0)[0], np.eye(4))

    # Copies are independent (the core controller's Clone).
    ctrl.torque(q0, np.zeros(14), 0.0)
    for other in (ctrl.copy(), copy.copy(ctrl), copy.deepcopy(ctrl)):
        assert other.last is not None
        other.kp = 1.0
        other.reset()
        np.testing.assert_array_equal(ctrl.kp, np.full(6, 50.0))
        assert ctrl.last is not None
    assert "DecoupledController(kind='object'" in repr(ctrl)


# --- bad input --------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _ctrl():
    return chaindyn.DecoupledController(twopandas.system(), q0=twopandas.q0())


def test_bad_state_and_channel_lengths():
    ctrl = _ctrl()
    q, qd = twopandas.q0(), np.zeros(14)
    for call, match in [
        (lambda: ctrl.tau_p(q[:13], qd), "q: expected length 14, got 13"),
        (lambda: ctrl.tau_p(q, np.zeros(15)), "qd: expected length 14, got 15"),
        (lambda: ctrl.tau_s(q, qd, np.zeros(5), np.zeros(8)), "tau1s: expected length 6, got 5"),
        (lambda: ctrl.tau_s(q, qd, np.zeros(6), np.zeros(7)), "tau2s: expected length 8, got 7"),
        (lambda: ctrl.tau_s(q, qd, np.zeros((6, 1)), np.zeros(8)), "tau1s: expected a 1-D array"),
        (lambda: ctrl.tau_s(q, qd, np.zeros(6), [0.0] * 7 + [math.nan]), "tau2s contains a non-finite"),
        (lambda: ctrl.torque(q[:12], qd, 0.0), "q: expected length 14, got 12"),
        (lambda: ctrl.torque(q, qd, math.inf), "t: expected a finite value"),
        (lambda: ctrl.torque(q, qd, 0.0, f=np.zeros(6)), "f: expected a pair"),
        (lambda: ctrl.torque(q, qd, 0.0, f=(np.zeros(6), np.zeros(5))), "f2: expected length 6, got 5"),
    ]:
        with pytest.raises(ValueError, match=match):
            call()
    with pytest.raises(TypeError, match="f: expected a pair"):
        ctrl.torque(q, qd, 0.0, f=3.0)


def test_bad_construction():
    sys, q0 = twopandas.system(), twopandas.q0()
    with pytest.raises(TypeError, match="q0"):
        chaindyn.DecoupledController(sys)   # q0 is required (keyword-only)
    for kwargs, match in [
        (dict(q0=q0[:7]), "q0: expected length 14, got 7"),
        (dict(q0=q0, reduction="twist"), "reduction: expected 'object' or 'joints', got 'twist'"),
        (dict(q0=q0, kp=[1.0] * 5), "kp: expected length 6, got 5"),
        (dict(q0=q0, kd=-1.0), "kd: gains must be finite and ≥ 0"),
        (dict(q0=q0, ki=[0, 0, 0, math.nan, 0, 0]), "ki contains a non-finite"),
        (dict(q0=q0, posture_kp=-2.0), "posture_kp: expected a finite value ≥ 0"),
        (dict(q0=q0, eps=np.zeros(3)), "eps: expected length 6, got 3"),
    ]:
        with pytest.raises(ValueError, match=match):
            chaindyn.DecoupledController(sys, **kwargs)
    with pytest.raises(TypeError, match="pose: expected a chaindyn.PoseReference"):
        chaindyn.DecoupledController(sys, q0=q0, pose=np.eye(4))
    with pytest.raises(TypeError, match="c1: expected a float or a chaindyn.Schedule"):
        chaindyn.DecoupledController(sys, q0=q0, c1="half")


@pytest.mark.parametrize("c1", [1.5, -0.1, chaindyn.Schedule.ramp(0.5, 1.2, 0.0, 1.0),
                                chaindyn.Schedule.step(-0.5, 0.5, 1.0)])
def test_c1_outside_the_unit_interval(c1):
    sys, q0 = twopandas.system(), twopandas.q0()
    with pytest.raises(chaindyn.ModelError, match=r"c1 must lie in \[0, 1\]"):
        chaindyn.DecoupledController(sys, q0=q0, c1=c1)
    ctrl = chaindyn.DecoupledController(sys, q0=q0)
    with pytest.raises(ValueError, match=r"c1 must lie in \[0, 1\]"):
        ctrl.c1 = c1
    assert ctrl.c1.sample(0.0) == 0.5   # unchanged


def test_bad_setters():
    ctrl = chaindyn.DecoupledController(twopandas.system(), q0=twopandas.q0())
    with pytest.raises(ValueError, match="kp: expected length 6, got 2"):
        ctrl.kp = [1.0, 2.0]
    with pytest.raises(ValueError, match="posture: expected length 2, got 3"):
        ctrl.posture = [0.0, 0.0, 0.0]
    with pytest.raises(TypeError, match="pose: expected a chaindyn.PoseReference"):
        ctrl.pose = chaindyn.WrenchReference.constant(np.zeros(6))
    with pytest.raises(ValueError, match="posture_kd: expected a finite value ≥ 0"):
        ctrl.posture_kd = math.nan


def _scaled(s):
    X = np.eye(4)
    X[:3, :3] *= s
    return X


def test_bad_references():
    X = np.eye(4)
    sheared = np.eye(4)
    sheared[0, 1] = 0.1
    bad_last_row = np.eye(4)
    bad_last_row[3, 0] = 1.0
    for call, match in [
        (lambda: chaindyn.PoseReference.hold(_scaled(1.1)), "pose: not a rigid transform"),
        (lambda: chaindyn.PoseReference.hold(np.eye(3)), "pose: expected a 4x4 homogeneous matrix"),
        (lambda: chaindyn.PoseReference.minimum_jerk(X, sheared, 0.0, 1.0), "to_pose: not a rigid transform"),
        (lambda: chaindyn.PoseReference.minimum_jerk(bad_last_row, X, 0.0, 1.0), "from_pose: not a rigid transform"),
        (lambda: chaindyn.PoseReference.minimum_jerk(X, X, 0.0, 0.0), "duration: expected a finite value > 0"),
        (lambda: chaindyn.PoseReference.minimum_jerk(X, X, math.nan, 1.0), "start: expected a finite value"),
        (lambda: chaindyn.PoseReference.sinusoid(_scaled(-1.0), np.zeros(6), 1.0), "center: not a rigid transform"),
        (lambda: chaindyn.PoseReference.sinusoid(X, np.zeros(5), 1.0), "amplitude: expected length 6, got 5"),
        (lambda: chaindyn.PoseReference.hold(X).sample(math.nan), "t: expected a finite value"),
        (lambda: chaindyn.WrenchReference.constant(np.zeros(7)), "wrench: expected length 6, got 7"),
        (lambda: chaindyn.WrenchReference.step(np.zeros(6), np.zeros(6), math.inf), "at: expected a finite value"),
        (lambda: chaindyn.WrenchReference.squeeze([0, 0, 0], [0, 0, 0], 10.0), "grasp points coincide"),
        (lambda: chaindyn.WrenchReference.squeeze([0, 0], [0, 0, 1], 10.0), "grasp1: expected length 3, got 2"),
        (lambda: chaindyn.Schedule.ramp(0.0, 1.0, 0.0, -1.0), "duration: expected a finite value > 0"),
        (lambda: chaindyn.Schedule.constant(math.nan), "value: expected a finite value"),
    ]:
        with pytest.raises(ValueError, match=match):
            call()
    with pytest.raises(TypeError):
        chaindyn.PoseReference()   # made by the static constructors only
