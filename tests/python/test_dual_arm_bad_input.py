"""Bad input to the closed chain: argument checks (ValueError naming the argument), the core's
input errors (chaindyn.ModelError, also a ValueError, with the core's message) and numerical
failures at a state (chaindyn.DynamicsError): a rank-deficient A* names the rank and never
gives NaN. Nothing panics (pyo3's PanicException is a BaseException and fails these tests)."""

import dataclasses
import functools
import math

import numpy as np
import pytest

import chaindyn
import dualcase
import test_bad_input

INERTIA = np.diag([0.01, 0.02, 0.025])


def _rot(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _grasp(x):
    G = np.eye(4)
    G[:3, :3] = _rot([0.2, 1.0, -0.3], 0.7)
    G[:3, 3] = [x, 0.01, -0.02]
    return G


GRASPS = [_grasp(0.15), _grasp(-0.15)]


@functools.lru_cache(maxsize=None)
def _panda_pair():
    s = dualcase.setup("panda+panda")
    return s


def _sys(c1=0.5):
    return _panda_pair().system(c1)


def _state():
    s = _panda_pair()
    sys = s.system()
    q = s.q0.copy()
    qd = sys.project_velocity(q, np.linspace(-1, 1, sys.dof))
    return q, qd, np.linspace(-5, 5, sys.dof)


# --- the object -----------------------------------------------------------------------

def test_good_object():
    obj = chaindyn.RigidObject(1.5, INERTIA, GRASPS)
    assert obj.mass == 1.5
    np.testing.assert_array_equal(obj.inertia, INERTIA)
    assert len(obj.grasp_poses) == 2
    for a, b in zip(obj.grasp_poses, GRASPS):
        np.testing.assert_allclose(a, b, atol=1e-15)
    # Array-likes: lists, float32, a (2, 4, 4) array.
    chaindyn.RigidObject(1, INERTIA.tolist(), np.stack(GRASPS))
    chaindyn.RigidObject(1.0, INERTIA.astype(np.float32), tuple(g.tolist() for g in GRASPS))


@pytest.mark.parametrize("mass", [0.0, -1.0, math.nan, math.inf, -math.inf])
def test_bad_mass(mass):
    with pytest.raises(chaindyn.ModelError, match="mass") as info:
        chaindyn.RigidObject(mass, INERTIA, GRASPS)
    assert isinstance(info.value, ValueError)


def test_mass_must_be_a_number():
    with pytest.raises(TypeError):
        chaindyn.RigidObject("heavy", INERTIA, GRASPS)


BAD_INERTIAS = {
    "negative_eigenvalue": np.array([[0.1, 0.2, 0.0], [0.2, 0.1, 0.0], [0.0, 0.0, 0.1]]),  # 0.3, -0.1, 0.1
    "zero": np.zeros((3, 3)),
    "negative_definite": -INERTIA,
    "singular": np.diag([0.0, 0.01, 0.01]),
    "triangle_inequality": np.diag([0.01, 0.01, 0.05]),
    "asymmetric": INERTIA + np.array([[0, 1e-3, 0], [0, 0, 0], [0, 0, 0]]),
}


@pytest.mark.parametrize("which", list(BAD_INERTIAS))
def test_bad_inertia(which):
    with pytest.raises(chaindyn.ModelError, match="inertia|moments") as info:
        chaindyn.RigidObject(1.0, BAD_INERTIAS[which], GRASPS)
    assert isinstance(info.value, ValueError)
    if which == "asymmetric":
        assert "symmetric" in str(info.value)


@pytest.mark.parametrize("bad", [np.eye(2), np.ones(3), np.eye(4)[:3], [[1, 2, 3]]])
def test_inertia_shape(bad):
    with pytest.raises(ValueError, match=r"^inertia: expected shape \(3, 3\)"):
        chaindyn.RigidObject(1.0, bad, GRASPS)


def test_inertia_non_finite():
    K = INERTIA.copy()
    K[1, 1] = math.nan
    with pytest.raises(ValueError, match=r"^inertia contains a non-finite value"):
        chaindyn.RigidObject(1.0, K, GRASPS)


def _scaled():
    G = _grasp(0.1)
    G[:3, :3] *= 1.01
    return G


def _reflected():
    G = _grasp(0.1)
    G[:3, 0] *= -1
    return G


def _last_row():
    G = _grasp(0.1)
    G[3, 0] = 0.1
    return G


@pytest.mark.parametrize("bad", [_scaled(), _reflected(), _last_row()], ids=["scaled", "reflected", "last_row"])
@pytest.mark.parametrize("index", [0, 1])
def test_grasp_not_rigid(bad, index):
    grasps = list(GRASPS)
    grasps[index] = bad
    with pytest.raises(chaindyn.ModelError, match=rf"grasp pose {index + 1} is not a rigid transform") as info:
        chaindyn.RigidObject(1.0, INERTIA, grasps)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("grasps,match", [
    ([GRASPS[0]], r"^grasp_poses: expected 2 poses, got 1$"),
    (GRASPS * 2, r"^grasp_poses: expected 2 poses, got 4$"),
    ([GRASPS[0], np.eye(3)], r"^grasp_poses\[1\]: expected shape \(4, 4\)"),
    ([np.eye(4).ravel(), GRASPS[1]], r"^grasp_poses\[0\]: expected shape \(4, 4\)"),
    ([GRASPS[0], np.full((4, 4), math.nan)], r"^grasp_poses\[1\] contains a non-finite value"),
])
def test_grasp_poses_shape(grasps, match):
    with pytest.raises(ValueError, match=match):
        chaindyn.RigidObject(1.0, INERTIA, grasps)


def test_grasp_poses_not_a_sequence():
    with pytest.raises(TypeError, match="^grasp_poses"):
        chaindyn.RigidObject(1.0, INERTIA, 3.0)


# --- the system ------------------------------------------------------------------------

@pytest.mark.parametrize("c1", [-0.1, 1.0 + 1e-12, 2.0, math.nan, math.inf])
def test_bad_c1(c1):
    s = _panda_pair()
    with pytest.raises(chaindyn.ModelError, match="c1 must lie in") as info:
        chaindyn.DualArm(s.arms[0], s.arms[1], s.obj, c1=c1)
    assert isinstance(info.value, ValueError)
    sys = _sys(0.25)
    with pytest.raises(chaindyn.ModelError, match="c1 must lie in"):
        sys.c1 = c1
    assert sys.c1 == 0.25  # unchanged


@pytest.mark.parametrize("c1", [0.0, 1.0, 0.5])
def test_c1_bounds_accepted(c1):
    sys = _sys()
    sys.c1 = c1
    assert sys.c1 == c1 and sys.c2 == 1.0 - c1
    assert _sys(c1).c1 == c1


def test_c1_cannot_be_deleted():
    sys = _sys()
    with pytest.raises((AttributeError, TypeError)):
        del sys.c1


def test_wrong_argument_types():
    s = _panda_pair()
    with pytest.raises(TypeError):
        chaindyn.DualArm("panda", s.arms[1], s.obj)
    with pytest.raises(TypeError):
        chaindyn.DualArm(s.arms[0], s.arms[1], {"mass": 1.0})
    with pytest.raises(TypeError):
        _sys().reduced_forward_dynamics(*_state(), "joints")


def test_different_gravity():
    case = dualcase.CASE_BY_ID["panda+panda"].arms[0]
    arm = chaindyn.Arm.from_urdf(str(case.path), case.tip_link, base_pose=case.base_pose,
                                 tool_pose=case.tool_pose, locked=case.locked_dict,
                                 gravity=(0.0, 0.0, -9.80))
    s = _panda_pair()
    with pytest.raises(chaindyn.ModelError, match="gravity"):
        chaindyn.DualArm(arm, s.arms[1], s.obj)


def test_same_arm_object_twice():
    """The same Arm may serve as both arms (each DualArm holds copies of the models)."""
    s = _panda_pair()
    sys = chaindyn.DualArm(s.arms[0], s.arms[0], s.obj)
    assert sys.dof == 14


def test_fewer_than_six_joints_rejected():
    """Regression (core): two 2-joint arms (N12 = 4 < 6) make an over-constrained chain; the
    core must reject it as a model error instead of panicking (``Reduction::new`` computes
    N12 − 6 in usize: capacity overflow)."""
    arm = chaindyn.Arm.from_urdf_string(test_bad_input.arm_urdf(), "tool")
    obj = chaindyn.RigidObject(1.0, INERTIA, GRASPS)
    with pytest.raises(chaindyn.ModelError):
        chaindyn.DualArm(arm, arm, obj)


# --- array arguments --------------------------------------------------------------------

METHODS = {
    "terms": ["q", "qd"],
    "inertia_matrix": ["q", "qd"],
    "forward_dynamics": ["q", "qd", "tau"],
    "forward_dynamics_derivatives": ["q", "qd", "tau"],
    "reduction": ["q", "qd"],
    "closure_error": ["q"],
    "project": ["q"],
    "project_velocity": ["q", "qd"],
    "reduced_forward_dynamics": ["q", "qd", "tau"],
    "reduced_forward_dynamics_derivatives": ["q", "qd", "tau"],
}
CALLS = [(m, i) for m, args in METHODS.items() for i in range(len(args))]


def _call(sys, method, args):
    if method in ("reduced_forward_dynamics", "reduced_forward_dynamics_derivatives"):
        q, qd, tau = _state()
        return getattr(sys, method)(*args, sys.reduction(q, qd))
    return getattr(sys, method)(*args)


def _args(method):
    q, qd, tau = _state()
    return [x.copy() for x in (q, qd, tau)[:len(METHODS[method])]]


@pytest.mark.parametrize("method,i", CALLS)
@pytest.mark.parametrize("bad_len", [13, 15, 7, 0])
def test_wrong_length(method, i, bad_len):
    args = _args(method)
    args[i] = np.zeros(bad_len)
    name = METHODS[method][i]
    with pytest.raises(ValueError, match=rf"^{name}: expected length 14, got {bad_len}$"):
        _call(_sys(), method, args)


@pytest.mark.parametrize("method,i", CALLS)
def test_wrong_ndim(method, i):
    args = _args(method)
    args[i] = np.zeros((14, 1))
    name = METHODS[method][i]
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        _call(_sys(), method, args)


@pytest.mark.parametrize("method,i", CALLS)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite(method, i, bad):
    args = _args(method)
    args[i][3] = bad
    name = METHODS[method][i]
    with pytest.raises(ValueError, match=rf"^{name} contains a non-finite value"):
        _call(_sys(), method, args)


@pytest.mark.parametrize("method", list(METHODS))
def test_array_likes_accepted(method):
    args = [a.astype(np.float32).tolist() for a in _args(method)]
    _call(_sys(), method, args)


@pytest.mark.parametrize("d", [(1.0,), (1.0, 0.0, 0.0), [[1.0, 0.0]], (math.nan, 1.0)])
def test_bad_weights(d):
    q, qd, _ = _state()
    with pytest.raises(ValueError, match=r"^d\b"):
        _sys().inertia_matrix(q, qd, d=d)


@pytest.mark.parametrize("kwargs,match", [
    (dict(tol=-1.0), r"^tol\b"),
    (dict(tol=math.nan), r"^tol\b"),
    (dict(max_iterations=-1), r"^max_iterations\b"),
])
def test_bad_projection_settings(kwargs, match):
    q, _, _ = _state()
    with pytest.raises(ValueError, match=match):
        _sys().project(q, **kwargs)


def test_projection_that_does_not_converge():
    s = _panda_pair()
    sys = s.system()
    q = s.q0 + 0.2
    keep = q.copy()
    with pytest.raises(chaindyn.DynamicsError, match=r"did not converge.*after 0 iterations"):
        sys.project(q, max_iterations=0)
    with pytest.raises(chaindyn.DynamicsError, match=r"did not converge.*after 1 iterations"):
        sys.project(q, tol=0.0, max_iterations=1)
    np.testing.assert_array_equal(q, keep)


# --- reduction arguments ----------------------------------------------------------------

def test_bad_reduction_arguments():
    sys = _sys()
    q, qd, _ = _state()
    n, k = sys.dof, sys.chain_dof
    B = np.random.default_rng(0).normal(size=(k, n))
    cases = [
        (dict(kind="pseudo"), r"^kind: expected 'joints', 'object' or 'given', got 'pseudo'$"),
        (dict(kind="given"), r"^B\b"),
        (dict(kind="joints", B=B), r"^B\b"),
        (dict(B_dot_qd=np.zeros(k)), r"^B_dot_qd: given without B$"),
        (dict(kind="object", B_dot_qd=np.zeros(k)), r"^B_dot_qd: given without B$"),
        (dict(B=B[:-1]), rf"^B: expected shape \({k}, {n}\), got \({k - 1}, {n}\)$"),
        (dict(B=B.T), rf"^B: expected shape \({k}, {n}\)"),
        (dict(B=B[0]), rf"^B: expected shape \({k}, {n}\)"),
        (dict(B=np.where(B > 1, math.nan, B)), r"^B contains a non-finite value"),
        (dict(B=B, B_dot_qd=np.zeros(k + 1)), rf"^B_dot_qd: expected length {k}, got {k + 1}$"),
        (dict(B=B, selection=[0]), r"^selection\b"),
        (dict(kind="joints", selection=[-1] + list(range(k - 1))), r"^selection: joint index -1 is negative$"),
    ]
    for kwargs, match in cases:
        with pytest.raises(ValueError, match=match):
            sys.reduction(q, qd, **kwargs)
    with pytest.raises(TypeError, match="^selection"):
        sys.reduction(q, qd, kind="joints", selection=3)
    with pytest.raises(TypeError, match="^selection"):
        sys.reduction(q, qd, kind="joints", selection=[0.5] * k)


@pytest.mark.parametrize("kind,selection,match", [
    ("joints", [0, 1, 2], r"expected 8 joint indices, got 3"),
    ("joints", [0, 1, 2, 3, 4, 5, 6, 14], r"joint index 14 out of range"),
    ("joints", [0, 1, 2, 3, 4, 5, 6, 6], r"joint index 6 repeated"),
    ("object", [0], r"expected 2 joint indices, got 1"),
    ("object", [3, 3], r"joint index 3 repeated"),
])
def test_bad_selection(kind, selection, match):
    sys = _sys()
    q, qd, _ = _state()
    with pytest.raises(chaindyn.ModelError, match=match) as info:
        sys.reduction(q, qd, kind=kind, selection=selection)
    assert isinstance(info.value, ValueError)


def test_b_that_does_not_complement_a_star():
    """T = [A*; B] singular (B with a repeated row, B containing the rows of A*, B = 0) is a
    ModelError naming T; so is a B of another system's size."""
    sys = _sys()
    q, qd, tau = _state()
    n, k = sys.dof, sys.chain_dof
    A = sys.terms(q, qd).A_star
    rng = np.random.default_rng(1)
    B_rep = rng.normal(size=(k, n))
    B_rep[1] = B_rep[0]
    B_in_a = np.vstack([A, rng.normal(size=(k - 6, n))])
    for B in (B_rep, B_in_a, np.zeros((k, n))):
        with pytest.raises(chaindyn.ModelError, match=r"T = \[A\*; B\] is singular") as info:
            sys.reduction(q, qd, B=B)
        assert isinstance(info.value, ValueError)
    # A reduction from another system's B (wrong size) is refused by the core, not a panic.
    red = sys.reduction(q, qd, B=B_rep + np.eye(k, n))
    s2 = dualcase.setup("panda+ur5")
    sys2 = s2.system()
    q2, qd2, tau2 = dualcase.consistent_states(sys2, s2.q0, np.random.default_rng(2), 1)[0]
    with pytest.raises(chaindyn.ModelError, match="B must be"):
        sys2.reduced_forward_dynamics(q2, qd2, tau2, red)


# --- a rank-deficient A* ----------------------------------------------------------------

def _singular_system(case_id):
    """Both arms stretched out at q = 0 (Panda: joints 1, 3, 5 in line; UR5: shoulder, elbow
    and wrist in line), bases exactly facing each other 1 m apart (yaw ±π/2, no tilt): each
    arm loses the rotation about its base's x axis, i.e. world ±y for both, so
    A* = [−J'1, J'2] has rank 5. The grasps close the chain at q = 0."""
    base = dualcase.CASE_BY_ID[case_id]
    yaws = (math.pi / 2, -math.pi / 2)
    cases = tuple(dataclasses.replace(a, base_xyz_rpy=(a.base_xyz_rpy[0], (0.0, 0.0, yaw)))
                  for a, yaw in zip(base.arms, yaws))
    arms = tuple(dualcase.make_arm(a) for a in cases)
    case = dualcase.DualCase(case_id + " singular", cases,
                             tuple(tuple(0.0 for _ in range(a.dof)) for a in arms))
    obj = chaindyn.RigidObject(1.0, dualcase.object_inertia(case), dualcase.grasp_poses(case, arms))
    return chaindyn.DualArm(arms[0], arms[1], obj), np.zeros(sum(a.dof for a in arms))


@pytest.mark.parametrize("case_id", ["panda+panda", "panda+ur5"])
def test_rank_deficient_a_star(case_id):
    sys, q = _singular_system(case_id)
    n = sys.dof
    assert np.linalg.norm(sys.closure_error(q)) < 1e-12
    t = sys.terms(q, np.zeros(n))
    for name in ["D_star", "A_star", "C", "H_A", "G"]:
        assert np.all(np.isfinite(getattr(t, name))), name
    sv = np.linalg.svd(t.A_star, compute_uv=False)
    # (UR5's URDF gives π/2 to 11 digits: σ6 ≈ 3e-12 σ1 there; exactly 0 for two Pandas.)
    assert sv[5] < 1e-10 * sv[0] and sv[4] > 1e-3 * sv[0], f"A* is not of rank 5: {sv}"
    # A* q̇ = 0 with q̇ = 0 is consistent; the dynamics still cannot be solved.
    qd = np.zeros(n)
    tau = np.linspace(-1, 1, n)
    rank5 = r"A\* has rank 5 < 6"
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.forward_dynamics(q, qd, tau)
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.forward_dynamics_derivatives(q, qd, tau)
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.project_velocity(q, np.linspace(-1, 1, n))
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.reduction(q, qd, kind="joints")
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.reduction(q, qd, B=np.eye(n)[6:])
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.reduction(q, qd, kind="joints", selection=list(range(6, n)))
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.reduction(q, qd, kind="object", selection=list(range(n - 12)))
    # A reduction made at a regular state, evaluated at the singular one.
    q_ok = sys.project(q + 0.3)
    red = sys.reduction(q_ok, np.zeros(n), kind="joints")
    with pytest.raises(chaindyn.DynamicsError, match=rank5):
        sys.reduced_forward_dynamics(q, qd, tau, red)
    assert not issubclass(chaindyn.DynamicsError, ValueError)


@pytest.mark.parametrize("case_id", ["panda+panda", "panda+ur5"])
def test_rank_deficient_a_star_object_kind(case_id):
    """Regression (core): the object-twist pseudovelocities with an automatic selection at a
    rank-deficient A* must report A*'s rank (DynamicsError, "rank 5"), like every other
    call; the core reports the QR rank of [A*; G] (10) as a reduction input error instead."""
    sys, q = _singular_system(case_id)
    with pytest.raises(chaindyn.DynamicsError, match=r"A\* has rank 5 < 6"):
        sys.reduction(q, np.zeros(sys.dof), kind="object")


@pytest.mark.parametrize("value", [1e200, -1e300, 1e-320])
def test_extreme_values_never_panic(value):
    """Finite but absurd inputs give a result or a chaindyn error, never a panic."""
    sys = _sys()
    n = sys.dof
    red = sys.reduction(*_state()[:2])
    for method, names in METHODS.items():
        args = [np.full(n, value) for _ in names]
        try:
            if method in ("reduced_forward_dynamics", "reduced_forward_dynamics_derivatives"):
                getattr(sys, method)(*args, red)
            else:
                getattr(sys, method)(*args)
        except chaindyn.ChaindynError as e:
            assert "internal error" not in str(e), f"{method}: {e}"
