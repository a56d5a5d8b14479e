"""The closed-chain model on random consistent states (docs/theory.md §2–§4): the terms against
their definitions from each arm's own quantities, D* symmetric positive definite and eq. (4)'s
matrix asymmetric, the KKT equations, β_i and Ȧ* q̇ against finite differences, and the
reduced-order model (eqs. (14)–(21)) for every choice of B against the KKT solution."""

import functools

import numpy as np
import pytest

import dualcase
from dualcase import assert_all_close

N_STATES = 20
CASE_IDS = [c.id for c in dualcase.CASES]


@functools.lru_cache(maxsize=None)
def _states(case_id):
    s = dualcase.setup(case_id)
    rng = np.random.default_rng(1000 + sum(map(ord, case_id)))
    return dualcase.consistent_states(s.system(), s.q0, rng, N_STATES)


def skew(r):
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def _split(s, x):
    n1 = s.arms[0].dof
    return x[:n1], x[n1:]


# --- terms ------------------------------------------------------------------------------

@pytest.mark.parametrize("case_id", CASE_IDS)
def test_terms_match_their_definitions(case_id):
    s = dualcase.setup(case_id)
    c1 = 0.3
    c = (c1, 1.0 - c1)
    sys = s.system(c1)
    g = s.arms[0].gravity
    checks = []
    for k, (q, qd, _) in enumerate(_states(case_id)):
        t = sys.terms(q, qd)
        qs, qds = _split(s, q), _split(s, qd)
        Xc = t.object_pose
        R = Xc[:3, :3]
        K = R @ s.obj.inertia @ R.T
        Jp = []
        for i in range(2):
            arm = s.arms[i]
            X = arm.fk(qs[i])
            r = X[:3, 3] - Xc[:3, 3]
            L = np.block([[np.eye(3), np.zeros((3, 3))], [skew(r), np.eye(3)]])
            Jp.append(np.linalg.solve(L.T, arm.jacobian(qs[i])))
            w = f"state {k} arm {i + 1}"
            checks += [
                (f"{w} tool = object · grasp", X, Xc @ s.obj.grasp_poses[i]),
                (f"{w} r", t.r[i], r),
                (f"{w} L", t.L[i], L),
                (f"{w} J'", t.J_prime[i], Jp[i]),
                (f"{w} object twist", Jp[i] @ qds[i], t.object_twist),
            ]
        Jb = [t.J_prime[0], t.J_prime[1]]
        beta = c[0] * t.beta[0] + c[1] * t.beta[1]
        w_c = t.object_twist[3:]
        Lam = np.block([[s.obj.mass * np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), K]])
        D = np.block([[s.arms[0].mass_matrix(qs[0]), np.zeros((len(qs[0]), len(qs[1])))],
                      [np.zeros((len(qs[1]), len(qs[0]))), s.arms[1].mass_matrix(qs[1])]])
        G = np.hstack([c[0] * Jb[0], c[1] * Jb[1]])
        w = f"state {k}"
        checks += [
            (f"{w} A*", t.A_star, np.hstack([-Jb[0], Jb[1]])),
            (f"{w} A* q̇ = 0", t.A_star @ qd, np.zeros(6)),
            (f"{w} G", t.G, G),
            (f"{w} Λ", t.Lambda, Lam),
            (f"{w} h_c", t.h_c, np.concatenate([-s.obj.mass * g, np.cross(w_c, K @ w_c)])),
            (f"{w} C", t.C, np.concatenate([a.nonlinear_effects(x, v) for a, x, v in zip(s.arms, qs, qds)])),
            (f"{w} D*", t.D_star, D + G.T @ Lam @ G),
            (f"{w} H_A", t.H_A, G.T @ t.h_c),
            (f"{w} H_B q̇", t.H_B_qd, G.T @ Lam @ beta),
            (f"{w} Ȧ* q̇", t.A_star_dot_qd, t.beta[1] - t.beta[0]),
        ]
        assert t.object_pose.shape == (4, 4) and t.object_twist.shape == (6,)
    assert_all_close(checks, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_beta_and_a_star_dot_qd_against_finite_differences(case_id):
    """β_i = d/dt (J'_i) q̇_i and Ȧ* q̇ = d/dt (A*) q̇ along q(t) = q + t q̇ (central
    differences, h = 1e-6)."""
    s = dualcase.setup(case_id)
    sys = s.system(0.5)
    h = 1e-6
    checks = []
    for k, (q, qd, _) in enumerate(_states(case_id)[:8]):
        t = sys.terms(q, qd)
        tp, tm = sys.terms(q + h * qd, qd), sys.terms(q - h * qd, qd)
        qds = _split(s, qd)
        for i in range(2):
            fd = (tp.J_prime[i] - tm.J_prime[i]) @ qds[i] / (2 * h)
            checks.append((f"state {k} β{i + 1}", t.beta[i], fd))
        checks.append((f"state {k} Ȧ* q̇", t.A_star_dot_qd, (tp.A_star - tm.A_star) @ qd / (2 * h)))
    assert_all_close(checks, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("c1", [0.0, 0.3, 0.5, 1.0])
@pytest.mark.parametrize("case_id", CASE_IDS)
def test_d_star_symmetric_positive_definite(case_id, c1):
    s = dualcase.setup(case_id)
    sys = s.system(c1)
    for q, qd, _ in _states(case_id):
        D = sys.terms(q, qd).D_star
        scale = np.linalg.norm(D)
        assert np.linalg.norm(D - D.T) <= 1e-14 * scale
        assert np.min(np.linalg.eigvalsh(0.5 * (D + D.T))) > 0.0
        np.linalg.cholesky(D)
        # Eq. (8) with d = c is D*.
        D_c = sys.inertia_matrix(q, qd, d=(c1, 1.0 - c1))
        np.testing.assert_allclose(D_c, D, rtol=0, atol=1e-14 * scale)


@pytest.mark.parametrize("c1", [0.0, 0.3, 0.5, 0.8])
@pytest.mark.parametrize("case_id", CASE_IDS)
def test_eq4_inertia_matrix_is_asymmetric(case_id, c1):
    """d = (1, 0) (the default, eq. (4)) gives block (i, j) = D_i δ_ij + c_i d_j J'_iᵀ Λ J'_j,
    asymmetric unless c = d."""
    s = dualcase.setup(case_id)
    sys = s.system(c1)
    n1 = s.arms[0].dof
    checks = []
    for k, (q, qd, _) in enumerate(_states(case_id)):
        t = sys.terms(q, qd)
        D4 = sys.inertia_matrix(q, qd)
        np.testing.assert_array_equal(D4, sys.inertia_matrix(q, qd, d=(1.0, 0.0)))
        asym = np.linalg.norm(D4 - D4.T)
        assert asym > 1e-3 * np.linalg.norm(D4), f"state {k}: ‖D − Dᵀ‖ = {asym:.2e}"
        c = (c1, 1.0 - c1)
        for d in [(1.0, 0.0), (0.2, 0.8), (c1, 1.0 - c1)]:
            Dd = sys.inertia_matrix(q, qd, d=d)
            ref = t.D_star - t.G.T @ t.Lambda @ t.G
            blocks = [slice(0, n1), slice(n1, None)]
            for i in range(2):
                for j in range(2):
                    ref[blocks[i], blocks[j]] += (c[i] * d[j]) * (t.J_prime[i].T @ t.Lambda @ t.J_prime[j])
            checks.append((f"state {k} d={d}", Dd, ref))
    assert_all_close(checks, rtol=1e-12)


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_forward_dynamics_solves_the_kkt_system(case_id):
    """Eq. (7) τ = D* q̈ + C + H_A* + H_B* q̇ + A*ᵀ ε and eq. (13) A* q̈ + Ȧ* q̇ = 0."""
    s = dualcase.setup(case_id)
    sys = s.system(0.3)
    checks = []
    for k, (q, qd, tau) in enumerate(_states(case_id)):
        t = sys.terms(q, qd)
        r = sys.forward_dynamics(q, qd, tau)
        lhs = t.D_star @ r.qdd + t.C + t.H_A + t.H_B_qd + t.A_star.T @ r.eps
        checks.append((f"state {k} eq. (7)", lhs, tau))
        checks.append((f"state {k} eq. (13)", t.A_star @ r.qdd + t.A_star_dot_qd, np.zeros(6)))
        # Dense KKT solve as an independent reference.
        n = sys.dof
        K = np.block([[t.D_star, t.A_star.T], [t.A_star, np.zeros((6, 6))]])
        sol = np.linalg.solve(K, np.concatenate([tau - t.C - t.H_A - t.H_B_qd, -t.A_star_dot_qd]))
        checks.append((f"state {k} dense KKT q̈", r.qdd, sol[:n]))
        checks.append((f"state {k} dense KKT ε", r.eps, sol[n:]))
    assert_all_close(checks, rtol=1e-9, atol=1e-10)


# --- projection -------------------------------------------------------------------------

@pytest.mark.parametrize("case_id", CASE_IDS)
def test_projection(case_id):
    s = dualcase.setup(case_id)
    sys = s.system()
    rng = np.random.default_rng(5)
    for _ in range(10):
        q_start = s.q0 + rng.uniform(-0.2, 0.2, size=sys.dof)
        keep = q_start.copy()
        assert np.linalg.norm(sys.closure_error(q_start)) > 1e-3
        q = sys.project(q_start)
        np.testing.assert_array_equal(q_start, keep)  # the input is not modified
        assert np.linalg.norm(sys.closure_error(q)) <= 1e-12
        qd_start = rng.normal(size=sys.dof)
        keep = qd_start.copy()
        qd = sys.project_velocity(q, qd_start)
        np.testing.assert_array_equal(qd_start, keep)
        A = sys.terms(q, qd).A_star
        assert np.linalg.norm(A @ qd) <= 1e-12 * np.linalg.norm(qd_start)
        # Minimum norm: the removed part lies in the row space of A*.
        removed = qd_start - qd
        coef = np.linalg.lstsq(A.T, removed, rcond=None)[0]
        np.testing.assert_allclose(A.T @ coef, removed, atol=1e-12)
        # Idempotent.
        np.testing.assert_allclose(sys.project_velocity(q, qd), qd, atol=1e-14)
        np.testing.assert_array_equal(sys.project(q), q)


# --- reduced-order model ------------------------------------------------------------------

def _choices(sys, q, qd, rng):
    """(label, reduction) for every choice of B at (q, q̇)."""
    n, k = sys.dof, sys.chain_dof
    obj = sys.reduction(q, qd, kind="object")
    return [
        ("joints", sys.reduction(q, qd, kind="joints")),
        ("object", obj),
        ("default", sys.reduction(q, qd)),
        ("given B (random, Ḃq̇ = 0)", sys.reduction(q, qd, B=rng.normal(size=(k, n)))),
        ("given B (random, random Ḃq̇)",
         sys.reduction(q, qd, B=rng.normal(size=(k, n)), B_dot_qd=rng.normal(size=k))),
        ("given B (from the object kind)", sys.reduction(q, qd, B=obj.B, B_dot_qd=obj.B_dot_qd)),
    ]


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_reduction_identities(case_id):
    """T = [A*; B], T⁻¹ = [Π, Σ]: A*Σ = 0, BΣ = I, A*Π = I, BΠ = 0; ν = B q̇ and q̇ = Σ ν."""
    s = dualcase.setup(case_id)
    sys = s.system(0.4)
    n, k = sys.dof, sys.chain_dof
    assert k == n - 6
    rng = np.random.default_rng(11)
    checks = []
    for i, (q, qd, _) in enumerate(_states(case_id)):
        t = sys.terms(q, qd)
        for label, red in _choices(sys, q, qd, rng):
            w = f"state {i} {label}"
            A, B, Pi, Sig = t.A_star, red.B, red.Pi, red.Sigma
            assert B.shape == (k, n) and Pi.shape == (n, 6) and Sig.shape == (n, k)
            assert red.T.shape == (n, n) and red.nu.shape == (k,) and red.B_dot_qd.shape == (k,)
            checks += [
                (f"{w} T", red.T, np.vstack([A, B])),
                (f"{w} A*Σ", A @ Sig, np.zeros((6, k))),
                (f"{w} BΣ", B @ Sig, np.eye(k)),
                (f"{w} A*Π", A @ Pi, np.eye(6)),
                (f"{w} BΠ", B @ Pi, np.zeros((k, 6))),
                (f"{w} ν = B q̇", red.nu, B @ qd),
                (f"{w} q̇ = Σ ν", Sig @ red.nu, qd),
            ]
    assert_all_close(checks, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_reduction_kinds(case_id):
    """The built-in B: a joint selection (Ḃ = 0), or [G; R] with Ḃ q̇ = [c1β1 + c2β2; 0]."""
    s = dualcase.setup(case_id)
    c1 = 0.4
    sys = s.system(c1)
    n, k = sys.dof, sys.chain_dof
    q, qd, _ = _states(case_id)[0]
    t = sys.terms(q, qd)

    red = sys.reduction(q, qd, kind="joints")
    assert red.kind == "joints" and len(red.selection) == k == len(set(red.selection))
    np.testing.assert_array_equal(red.B, np.eye(n)[red.selection])
    np.testing.assert_array_equal(red.B_dot_qd, np.zeros(k))
    np.testing.assert_array_equal(red.nu, qd[red.selection])

    red = sys.reduction(q, qd, kind="object")
    assert red.kind == "object" and len(red.selection) == n - 12
    np.testing.assert_allclose(red.B[:6], t.G, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(red.B[6:], np.eye(n)[red.selection])
    np.testing.assert_allclose(red.B_dot_qd[:6], c1 * t.beta[0] + (1 - c1) * t.beta[1], atol=1e-14)
    np.testing.assert_array_equal(red.B_dot_qd[6:], 0.0)
    np.testing.assert_allclose(red.nu[:6], t.object_twist, atol=1e-12)
    assert sys.reduction(q, qd).kind == "object"

    B = np.random.default_rng(3).normal(size=(k, n))
    red = sys.reduction(q, qd, B=B)
    assert red.kind == "given" and red.selection == []
    np.testing.assert_array_equal(red.B, B)
    np.testing.assert_array_equal(red.B_dot_qd, np.zeros(k))
    assert sys.reduction(q, qd, kind="given", B=B).kind == "given"

    # A fixed selection is kept.
    sel = sys.reduction(q, qd, kind="joints").selection
    assert sys.reduction(q, qd, kind="joints", selection=sel).selection == sel
    sel_obj = sys.reduction(q, qd, kind="object").selection
    assert sys.reduction(q, qd, kind="object", selection=np.array(sel_obj)).selection == sel_obj
    assert "DualArmReduction(kind=" in repr(red)


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_reduced_forward_dynamics_equals_kkt(case_id):
    """ν̇ and ε from eqs. (20)–(21); q̈ = Σ ν̇ − Π Ȧ* q̇ − Σ Ḃ q̇ (19) equals the KKT q̈, ε the
    KKT ε, and ν̇ = B q̈ + Ḃ q̇ (15)."""
    s = dualcase.setup(case_id)
    sys = s.system(0.7)
    rng = np.random.default_rng(13)
    checks = []
    for i, (q, qd, tau) in enumerate(_states(case_id)):
        t = sys.terms(q, qd)
        r = sys.forward_dynamics(q, qd, tau)
        for label, red in _choices(sys, q, qd, rng):
            w = f"state {i} {label}"
            nu_dot, eps = sys.reduced_forward_dynamics(q, qd, tau, red)
            assert nu_dot.shape == (sys.chain_dof,) and eps.shape == (6,)
            qdd = red.Sigma @ nu_dot - red.Pi @ t.A_star_dot_qd - red.Sigma @ red.B_dot_qd
            checks += [
                (f"{w} q̈ (19)", qdd, r.qdd),
                (f"{w} ε (21)", eps, r.eps),
                (f"{w} ν̇ = B q̈ + Ḃq̇", nu_dot, red.B @ r.qdd + red.B_dot_qd),
            ]
    assert_all_close(checks, rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("kind", ["joints", "object", "given"])
@pytest.mark.parametrize("case_id", CASE_IDS)
def test_reduction_is_re_evaluated_at_the_new_state(case_id, kind):
    """A reduction made at one state, used at another, is the same choice (same selection,
    or the same B and Ḃq̇) evaluated there."""
    s = dualcase.setup(case_id)
    sys = s.system(0.5)
    states = _states(case_id)
    q_a, qd_a, _ = states[0]
    if kind == "given":
        k, n = sys.chain_dof, sys.dof
        rng = np.random.default_rng(17)
        kw = dict(B=rng.normal(size=(k, n)), B_dot_qd=rng.normal(size=k))
        red_a = sys.reduction(q_a, qd_a, **kw)
    else:
        red_a = sys.reduction(q_a, qd_a, kind=kind)
        kw = dict(kind=kind, selection=red_a.selection)
    same, dynamics = [], []
    for i, (q, qd, tau) in enumerate(states[1:]):
        red_b = sys.reduction(q, qd, **kw)
        got = sys.reduced_forward_dynamics(q, qd, tau, red_a)
        ref = sys.reduced_forward_dynamics(q, qd, tau, red_b)
        same += [(f"state {i} ν̇", got[0], ref[0]), (f"state {i} ε", got[1], ref[1])]
        r = sys.forward_dynamics(q, qd, tau)
        t = sys.terms(q, qd)
        qdd = red_b.Sigma @ got[0] - red_b.Pi @ t.A_star_dot_qd - red_b.Sigma @ red_b.B_dot_qd
        dynamics.append((f"state {i} q̈", qdd, r.qdd))
    assert_all_close(same, rtol=0, atol=0)  # the very same computation
    assert_all_close(dynamics, rtol=1e-9, atol=1e-10)


def test_results_are_fresh_arrays_and_print():
    s = dualcase.setup("panda+panda")
    sys = s.system()
    q, qd, tau = _states("panda+panda")[0]
    t = sys.terms(q, qd)
    r = sys.forward_dynamics(q, qd, tau)
    n1, n2 = s.arms[0].dof, s.arms[1].dof
    n = n1 + n2
    assert sys.dof == n and sys.chain_dof == n - 6
    shapes = {"D_star": (n, n), "A_star": (6, n), "C": (n,), "H_A": (n,), "H_B_qd": (n,),
              "A_star_dot_qd": (6,), "G": (6, n), "Lambda": (6, 6), "object_pose": (4, 4),
              "object_twist": (6,), "h_c": (6,)}
    for name, shape in shapes.items():
        a = getattr(t, name)
        assert isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape, name
    assert [a.shape for a in t.L] == [(6, 6), (6, 6)]
    assert [a.shape for a in t.J_prime] == [(6, n1), (6, n2)]
    assert [a.shape for a in t.beta] == [(6,), (6,)] and [a.shape for a in t.r] == [(3,), (3,)]
    for name, shape in {"qdd": (n,), "eps": (6,), "Y": (6,), "f1": (6,), "f2": (6,)}.items():
        assert getattr(r, name).shape == shape
    with pytest.raises(AttributeError):
        r.qdd = np.zeros(n)  # frozen
    # Fresh arrays: a later call does not change earlier results.
    before = t.D_star.copy()
    sys.terms(q + 0.01, qd)
    np.testing.assert_array_equal(t.D_star, before)
    for obj, prefix in [(t, "DualArmTerms(D_star="), (r, "DualArmDynamics(qdd="),
                        (sys, "DualArm("), (s.obj, "RigidObject(mass=")]:
        assert repr(obj).startswith(prefix)
    # The object round-trips.
    np.testing.assert_array_equal(sys.object.inertia, s.obj.inertia)
    assert sys.object.mass == s.obj.mass
    for a, b in zip(sys.object.grasp_poses, s.obj.grasp_poses):
        np.testing.assert_array_equal(a, b)
