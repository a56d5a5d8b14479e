"""Properties of the Python API over random inputs (Hypothesis, derandomized: every run tries
the same examples; no example database is written).

- the mass matrix is symmetric positive definite;
- inverse dynamics undoes forward dynamics: rnea(q, q̇, fd(q, q̇, τ)) = τ;
- a batch row is exactly the single call;
- finite inputs of any magnitude give finite outputs or a chaindyn error, never a crash or a
  silent inf/NaN;
- arrays of a wrong shape or dtype raise TypeError or ValueError naming the argument;
- a free body's state derivative is finite for any nonzero quaternion, and a zero one is a
  ValueError.

The budget (examples per property) keeps the file to about half a minute."""


import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import chaindyn
import counts
import twopandas

# The suite tries 100 examples per property, the same ones every run; CHAINDYN_LONG=1 runs
# 3000, CHAINDYN_HYPOTHESIS_EXAMPLES=<n> any number (counts.cases).
_EXAMPLES = counts.cases(100, 3000, "CHAINDYN_HYPOTHESIS_EXAMPLES")
SETTINGS = settings(derandomize=True, database=None, deadline=None, max_examples=_EXAMPLES,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
N = 7

ARM = twopandas.panda(0.0, 0.0)


def vectors(n=N, lo=-3.0, hi=3.0):
    return hnp.arrays(np.float64, n, elements=st.floats(lo, hi, allow_nan=False, allow_infinity=False))


# Any finite double, from tiny to 1e308, of either sign.
ANY_FINITE = st.floats(allow_nan=False, allow_infinity=False)


@SETTINGS
@given(q=vectors())
def test_mass_matrix_is_symmetric_positive_definite(q):
    M = ARM.mass_matrix(q)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0.0


@SETTINGS
@given(q=vectors(), qd=vectors(), tau=vectors(lo=-50.0, hi=50.0))
def test_rnea_undoes_forward_dynamics(q, qd, tau):
    qdd = ARM.forward_dynamics(q, qd, tau)
    back = ARM.rnea(q, qd, qdd)
    scale = 1.0 + np.abs(tau).max() + np.abs(ARM.nonlinear_effects(q, qd)).max()
    np.testing.assert_allclose(back, tau, atol=1e-9 * scale, rtol=0.0)


@SETTINGS
@given(rows=st.integers(0, 5).flatmap(lambda b: st.tuples(*[hnp.arrays(np.float64, (b, N), elements=st.floats(-3, 3))] * 3)),
       threads=st.one_of(st.none(), st.integers(1, 4)))
def test_batch_rows_equal_single_calls(rows, threads):
    Q, V, U = rows
    qdd = ARM.forward_dynamics_batch(Q, V, U, threads=threads)
    tau = ARM.rnea_batch(Q, V, U, threads=threads)
    M = ARM.mass_matrix_batch(Q, threads=threads)
    for i in range(Q.shape[0]):
        assert np.array_equal(qdd[i], ARM.forward_dynamics(Q[i], V[i], U[i]))
        assert np.array_equal(tau[i], ARM.rnea(Q[i], V[i], U[i]))
        assert np.array_equal(M[i], ARM.mass_matrix(Q[i]))


METHODS = {
    "fk": 1, "jacobian": 1, "mass_matrix": 1, "gravity_torques": 1, "potential_energy": 1,
    "jdot_qdot": 2, "jdot_qdot_spatial": 2, "nonlinear_effects": 2, "op_space": 2, "kinetic_energy": 2,
    "rnea": 3, "forward_dynamics": 3,
}


def _all_finite(x):
    if isinstance(x, tuple):
        return all(_all_finite(y) for y in x)
    if isinstance(x, dict):
        return all(_all_finite(y) for y in x.values())
    return bool(np.all(np.isfinite(x)))


@SETTINGS
@given(method=st.sampled_from(sorted(METHODS)),
       args=st.lists(hnp.arrays(np.float64, N, elements=ANY_FINITE), min_size=3, max_size=3))
def test_finite_inputs_give_finite_outputs_or_a_chaindyn_error(method, args):
    try:
        out = getattr(ARM, method)(*args[:METHODS[method]])
    except chaindyn.ChaindynError:
        return
    assert _all_finite(out), f"{method} returned a non-finite value without an error"


@SETTINGS
@given(q=hnp.arrays(np.float64, (4, N), elements=ANY_FINITE), qd=hnp.arrays(np.float64, (4, N), elements=ANY_FINITE))
def test_finite_batch_inputs_give_finite_outputs_or_an_error_naming_the_row(q, qd):
    try:
        out = ARM.rnea_batch(q, qd, np.zeros_like(q))
    except chaindyn.DynamicsError as e:
        assert 0 <= e.row < 4 and str(e).startswith(f"row {e.row}: ")
        with pytest.raises(chaindyn.DynamicsError):
            ARM.rnea(q[e.row], qd[e.row], np.zeros(N))
        return
    assert np.all(np.isfinite(out))


BAD_DTYPES = st.sampled_from([np.complex128, np.complex64, object, "datetime64[s]", "timedelta64[ms]"])


@SETTINGS
@given(method=st.sampled_from(sorted(METHODS)), which=st.integers(0, 2),
       shape=st.one_of(st.just(()), hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=9)))
def test_wrong_shapes_are_a_value_error_naming_the_argument(method, which, shape):
    k = METHODS[method]
    which = which % k
    if shape == (N,):
        return
    args = [np.zeros(N) for _ in range(k)]
    args[which] = np.zeros(shape)
    names = ["q", "qd", "qdd" if method == "rnea" else "tau"]
    with pytest.raises(ValueError, match=rf"^{names[which]}\b"):
        getattr(ARM, method)(*args)


@SETTINGS
@given(method=st.sampled_from(sorted(METHODS)), which=st.integers(0, 2), dtype=BAD_DTYPES)
def test_wrong_dtypes_are_a_type_error_naming_the_argument(method, which, dtype):
    k = METHODS[method]
    which = which % k
    args = [np.zeros(N) for _ in range(k)]
    args[which] = np.zeros(N, dtype=np.int64).astype(dtype)
    names = ["q", "qd", "qdd" if method == "rnea" else "tau"]
    with pytest.raises(TypeError, match=rf"^{names[which]}\b"):
        getattr(ARM, method)(*args)


FREE = chaindyn.Environment.free_body(1.0, np.zeros(3), np.eye(3) * 0.01)


@SETTINGS
@given(quat=hnp.arrays(np.float64, 4, elements=st.floats(-10, 10)), v=vectors(6, -10, 10), fc=vectors(6, -100, 100))
def test_free_body_derivative_for_any_quaternion(quat, v, fc):
    q = np.concatenate([np.zeros(3), quat])
    if np.linalg.norm(quat) < 1e-6:
        with pytest.raises(ValueError, match="quaternion"):
            FREE.derivative(q, v, np.zeros(3), fc)
        return
    qdot, vdot = FREE.derivative(q, v, np.zeros(3), fc)
    assert np.all(np.isfinite(qdot)) and np.all(np.isfinite(vdot))


# --- the API's counts and tolerances: bounded, and errors that name the argument ------------

# Integers of every size: small, near each bound, beyond 64 bits, of either sign.
ANY_INT = st.one_of(st.integers(-3, 12), st.integers(-(2**70), 2**70), st.sampled_from([2**63 - 1, 2**63, 2**64, 2**64 + 1, 2**200, -(2**200)]),
                    st.integers(9_990, 10_010), st.integers(99_990, 100_010), st.integers(10**12 - 2, 10**12 + 2))
ODD_FLOATS = st.sampled_from([1e-300, 5e-324, 0.0, -0.0, -1.0, 1e308, np.inf, -np.inf, np.nan])


def _bounded(call, seconds=10.0):
    import time

    t = time.monotonic()
    try:
        call()
        return None
    finally:
        assert time.monotonic() - t < seconds, f"{time.monotonic() - t:.1f} s"


@SETTINGS
@given(i=st.integers(0, 8), v=ANY_INT)
def test_every_count_is_bounded_and_an_error_names_it(i, v):
    from test_boundary import int_calls

    label, name, lo, hi, call = int_calls()[i]
    if lo <= v <= hi:
        try:
            _bounded(lambda: call(v))
        except chaindyn.ChaindynError:
            pass  # a count the call accepts but cannot use (e.g. one iteration)
    else:
        with pytest.raises(ValueError) as e:
            _bounded(lambda: call(v))
        assert str(e.value).startswith(f"{name}: expected an integer from {lo} to {hi}, got {v}"), (label, str(e.value))


def _float_calls():
    from test_boundary import Q_PANDA, int_calls  # noqa: F401  (the same set-up)
    import test_contact_sim as tcs

    arm = twopandas.panda(0.0, 0.0)
    target = arm.fk(Q_PANDA)
    dual = twopandas.system()
    q0 = twopandas.q0()
    ctrl = chaindyn.DecoupledController(dual, q0=q0)
    carm = tcs.panda()
    circle = chaindyn.Circle(tcs.PLATE, 0.05, 4.0, rotation=tcs.TOOL_DOWN)
    X0, _, _ = circle.sample(0.0)
    cq0 = tcs.ik(carm, X0, tcs.SEED)
    env = chaindyn.Environment.fixed(tcs.homogeneous(p=tcs.PLATE))
    cctrl = chaindyn.HybridController(circle, [tcs.FORCE, 0.0, 0.0], kp=400.0, kd=40.0)
    contact = lambda **kw: chaindyn.ContactSimulation(carm, env, chaindyn.Contact.face(), cctrl, cq0, **kw)  # noqa: E731
    return [
        ("tol", lambda x: arm.inverse_kinematics(target, Q_PANDA, tol=x)),
        ("tol", lambda x: dual.grasp(dual.terms(q0, np.zeros(14)).object_pose, q0, tol=x)),
        ("tol", lambda x: dual.project(q0, tol=x)),
        ("dt", lambda x: chaindyn.Simulation(dual, ctrl, dt=x)),
        ("projection_tol", lambda x: chaindyn.Simulation(dual, ctrl, projection_tol=x)),
        ("max_closure_error", lambda x: chaindyn.Simulation(dual, ctrl, max_closure_error=x)),
        ("dt", lambda x: contact(dt=x)),
        ("projection_tol", lambda x: contact(projection_tol=x, projection_iterations=10_000)),
    ]


FLOAT_CALLS = []


@SETTINGS
@given(i=st.integers(0, 7), x=ODD_FLOATS)
def test_odd_tolerances_and_steps_are_refused_by_name_or_end_quickly(i, x):
    if not FLOAT_CALLS:
        FLOAT_CALLS.extend(_float_calls())
    name, call = FLOAT_CALLS[i]
    try:
        _bounded(lambda: call(x))
    except ValueError as e:
        assert str(e).startswith(f"{name}") or f"{name}:" in str(e), (name, x, str(e))
    except chaindyn.ChaindynError:
        pass  # accepted, and the computation itself failed (e.g. a tolerance it cannot meet)
