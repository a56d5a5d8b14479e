"""The reduced-order model's derivatives from Python (``DualArm.reduced_forward_dynamics_derivatives``,
docs/derivatives.md §9): the values those of ``reduced_forward_dynamics`` bit for bit, every
derivative against central differences of ``reduction`` + ``reduced_forward_dynamics`` as a
function of (q, ν, τ) (step h = 1e-6 · max(1, |x_i|), within 1e-5 of the largest entry), for
the object, joint and given choices at consistent states of the two-Panda box and the
dualcase pairs; the shapes; and bad input."""

import functools

import numpy as np
import pytest

import chaindyn
import dualcase
import twopandas

KEYS = ["nu_dot", "eps", "dnu_dot_dq", "dnu_dot_dnu", "dnu_dot_dtau", "deps_dq", "deps_dnu", "deps_dtau", "dqd_dq"]


@functools.lru_cache(maxsize=None)
def _case(case_id):
    if case_id == "two_pandas_box":
        return twopandas.system(0.4), twopandas.q0()
    s = dualcase.setup(case_id)
    return s.system(0.3), s.q0


CASE_IDS = ["two_pandas_box"] + [c.id for c in dualcase.CASES]


def _choice(sys, q, qd, kind, rng):
    """The reduction at (q, q̇) and the keyword arguments that re-evaluate the same choice."""
    if kind == "given":
        base = sys.reduction(q, qd, kind="joints")
        B = base.B + rng.uniform(-0.2, 0.2, size=base.B.shape)
        kw = dict(B=B, B_dot_qd=rng.normal(scale=0.5, size=B.shape[0]))
    else:
        kw = dict(kind=kind, selection=sys.reduction(q, qd, kind=kind).selection)
    return sys.reduction(q, qd, **kw), kw


def _reduced(sys, kw, q, a, nu, tau):
    """[ν̇; ε] as a function of (q, ν, τ) with A* q̇ = a held: q̇ = T(q)⁻¹ [a; ν]."""
    T = sys.reduction(q, np.zeros(q.size), **kw).T
    qd = np.linalg.solve(T, np.r_[a, nu])
    red = sys.reduction(q, qd, **kw)
    nu_dot, eps = sys.reduced_forward_dynamics(q, qd, tau, red)
    return np.r_[nu_dot, eps]


def _central(f, x):
    cols = []
    for j in range(x.size):
        h = 1e-6 * max(1.0, abs(x[j]))
        e = np.zeros(x.size)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.array(cols).T


def _assert_fd(what, got, fd, size):
    """As the Rust tests: max |got − fd| ≤ 1e-5 max |fd| + 1e-8 max(1, size)."""
    assert got.shape == fd.shape, what
    err = float(np.max(np.abs(got - fd)))
    scale = float(np.max(np.abs(fd)))
    assert err <= 1e-5 * scale + 1e-8 * max(1.0, size), f"{what}: error {err:.3e}, largest entry {scale:.3e}"


@pytest.mark.parametrize("kind", ["object", "joints", "given"])
@pytest.mark.parametrize("case_id", CASE_IDS)
def test_reduced_derivatives_match_central_differences(case_id, kind):
    sys, q0 = _case(case_id)
    n, k = sys.dof, sys.chain_dof
    rng = np.random.default_rng(11 + len(case_id) + len(kind))
    for q, qd, tau in dualcase.consistent_states(sys, q0, rng, 2, spread=0.15, tau_scale=20.0):
        red, kw = _choice(sys, q, qd, kind, rng)
        d = sys.reduced_forward_dynamics_derivatives(q, qd, tau, red)
        assert sorted(d) == sorted(KEYS)
        shapes = {"nu_dot": (k,), "eps": (6,), "dnu_dot_dq": (k, n), "dnu_dot_dnu": (k, k), "dnu_dot_dtau": (k, n),
                  "deps_dq": (6, n), "deps_dnu": (6, k), "deps_dtau": (6, n), "dqd_dq": (n, n)}
        assert {key: v.shape for key, v in d.items()} == shapes
        # The values: reduced_forward_dynamics' own, bit for bit.
        nu_dot, eps = sys.reduced_forward_dynamics(q, qd, tau, red)
        assert nu_dot.tobytes() == d["nu_dot"].tobytes() and eps.tobytes() == d["eps"].tobytes()
        a = red.T[:6] @ qd
        nu = red.nu.copy()
        base = _reduced(sys, kw, q, a, nu, tau)
        for name, x, f in [
            ("q", q, lambda x: _reduced(sys, kw, x, a, nu, tau)),
            ("nu", nu, lambda x: _reduced(sys, kw, q, a, x, tau)),
            ("tau", tau, lambda x: _reduced(sys, kw, q, a, nu, x)),
        ]:
            fd = _central(f, x)
            _assert_fd(f"{case_id} {kind} dnu_dot_d{name}", d[f"dnu_dot_d{name}"], fd[:k], np.max(np.abs(base[:k])))
            _assert_fd(f"{case_id} {kind} deps_d{name}", d[f"deps_d{name}"], fd[k:], np.max(np.abs(base[k:])))
        # The tangent directions: q̇ = Σ ν, so ∂q̇/∂ν = Σ, and ∂ν̇/∂τ = B ∂q̈/∂τ.
        full = sys.forward_dynamics_derivatives(q, qd, tau)
        np.testing.assert_allclose(d["dnu_dot_dtau"], red.B @ full["dqdd_dtau"], rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(full["dqdd_dtau"]))))
        np.testing.assert_allclose(d["deps_dnu"], full["deps_dqd"] @ red.Sigma, rtol=0, atol=1e-10 * max(1.0, np.max(np.abs(full["deps_dqd"]))))


def test_reduced_derivatives_bad_input():
    sys, q0 = _case("two_pandas_box")
    n = sys.dof
    q, qd, tau = q0, np.zeros(n), np.zeros(n)
    red = sys.reduction(q, qd)
    with pytest.raises(ValueError, match="tau"):
        sys.reduced_forward_dynamics_derivatives(q, qd, np.zeros(n - 1), red)
    with pytest.raises(ValueError, match="qd"):
        sys.reduced_forward_dynamics_derivatives(q, np.full(n, np.nan), tau, red)
    with pytest.raises(TypeError):
        sys.reduced_forward_dynamics_derivatives(q, qd, tau, "object")
