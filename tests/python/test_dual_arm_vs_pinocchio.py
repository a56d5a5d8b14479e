"""The closed chain against Pinocchio's ``constraintDynamics``: the same two arms plus the
object as a free-flyer body welded to both tool frames by two 6D constraints
(:class:`pinref.PinDualArm`), on ≥ 20 random consistent states per pair.

Sign convention of the contact wrenches. Pinocchio solves M a + h = τ + J_cᵀ λ with
J_c = J(frame on joint1) − J(frame on joint2) in the LOCAL frame of the constraint's first
frame; joint1 is the arm's tool joint, so λ = ``cds[i].contact_force`` is the wrench the
object exerts ON the arm's tool frame, in that frame, about its origin. chaindyn's f_i is
the wrench the tool exerts on the object at the tool origin in world coordinates (docs/theory.md
§1–§2), hence f_i = −[R_Ei λ_lin; R_Ei λ_ang]. The same sign is checked independently of
Pinocchio by each arm's own dynamics: τ_i = D_i q̈_i + C_i + J_iᵀ f_i.
"""

import functools

import numpy as np
import pytest

import checks
import dualcase
import pinref

N_STATES = 25
RTOL = 1e-8  # relative to the reference's norm (the bound; the errors are ~1e-13)
C1_VALUES = (0.0, 0.3, 0.5, 1.0)


@functools.lru_cache(maxsize=None)
def _setup(case_id):
    s = dualcase.setup(case_id)
    pin_sys = pinref.dual_arm_reference(s)
    rng = np.random.default_rng(sum(map(ord, case_id)))
    states = dualcase.consistent_states(s.system(), s.q0, rng, N_STATES)
    return s, pin_sys, states


def _pin_wrenches(lambdas, rotations):
    """Pinocchio's λ_i (on the tool, tool frame) as the wrench the tool exerts on the object,
    world coordinates, at the tool origin."""
    return [-np.concatenate([R @ lam[:3], R @ lam[3:]]) for lam, R in zip(lambdas, rotations)]


@pytest.mark.parametrize("c1", C1_VALUES)
@pytest.mark.parametrize("case_id", [c.id for c in dualcase.CASES])
def test_forward_dynamics_matches_constraint_dynamics(case_id, c1):
    s, pin_sys, states = _setup(case_id)
    sys = s.system(c1)
    n1 = s.arms[0].dof
    failures = []
    for k, (q, qd, tau) in enumerate(states):
        where = f"{case_id} c1={c1} state {k}"
        t = sys.terms(q, qd)
        r = sys.forward_dynamics(q, qd, tau)
        qdd, obj_acc, lambdas, rotations, residual = pin_sys.forward_dynamics(
            q, qd, tau, t.object_pose, t.object_twist)
        assert residual < 1e-12, f"{where}: Pinocchio's welds are not closed ({residual:.1e})"
        f_pin = _pin_wrenches(lambdas, rotations)
        # The object's acceleration seen through either arm.
        acc1 = t.J_prime[0] @ r.qdd[:n1] + t.beta[0]
        acc2 = t.J_prime[1] @ r.qdd[n1:] + t.beta[1]
        for qty, got, ref in [
            ("dual_arm qdd", r.qdd, qdd),
            ("dual_arm f1", r.f1, f_pin[0]),
            ("dual_arm f2", r.f2, f_pin[1]),
            ("dual_arm object_acc", acc1, obj_acc),
            ("dual_arm object_acc", acc2, obj_acc),
        ]:
            msg = checks.close(qty, got, ref, where, rtol=RTOL)
            if msg:
                failures.append(msg)
    assert not failures, f"{len(failures)} mismatches; first:\n" + "\n".join(failures[:3])


@pytest.mark.parametrize("case_id", [c.id for c in dualcase.CASES])
def test_contact_wrench_sign_from_arm_dynamics(case_id):
    """τ_i = D_i q̈_i + C_i + J_iᵀ f_i for each arm (chaindyn's Arm, no Pinocchio), and the
    object's Newton–Euler equation Y = L1 f1 + L2 f2 = Λ v̇_c + h_c."""
    s, _, states = _setup(case_id)
    sys = s.system(0.3)
    n1 = s.arms[0].dof
    checks_ = []
    for k, (q, qd, tau) in enumerate(states):
        t = sys.terms(q, qd)
        r = sys.forward_dynamics(q, qd, tau)
        for i, (arm, sl) in enumerate([(s.arms[0], slice(0, n1)), (s.arms[1], slice(n1, None))]):
            f = (r.f1, r.f2)[i]
            lhs = tau[sl] - arm.mass_matrix(q[sl]) @ r.qdd[sl] - arm.nonlinear_effects(q[sl], qd[sl])
            checks_.append((f"state {k} arm {i + 1} τ − Dq̈ − C = Jᵀf", lhs, arm.jacobian(q[sl]).T @ f))
        acc = t.J_prime[0] @ r.qdd[:n1] + t.beta[0]
        checks_.append((f"state {k} Y = L1 f1 + L2 f2", t.L[0] @ r.f1 + t.L[1] @ r.f2, r.Y))
        checks_.append((f"state {k} Y = Λ v̇_c + h_c", t.Lambda @ acc + t.h_c, r.Y))
    dualcase.assert_all_close(checks_, rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("case_id", [c.id for c in dualcase.CASES])
def test_load_distribution_is_a_reparametrisation(case_id):
    """q̈, f1, f2 and Y do not depend on c1 (constructor or setter); ε = L2 f2 − c2 Y does."""
    s, _, states = _setup(case_id)
    sys = s.system(0.5)
    for k, (q, qd, tau) in enumerate(states):
        base = sys.forward_dynamics(q, qd, tau)
        t = sys.terms(q, qd)
        eps = {}
        for c1 in C1_VALUES:
            for label, other in [("new", s.system(c1)), ("setter", sys)]:
                if label == "setter":
                    sys.c1 = c1
                    assert sys.c1 == c1 and sys.c2 == 1.0 - c1
                r = other.forward_dynamics(q, qd, tau)
                where = f"state {k} c1={c1} ({label})"
                dualcase.assert_all_close([
                    (f"{where} qdd", r.qdd, base.qdd),
                    (f"{where} f1", r.f1, base.f1),
                    (f"{where} f2", r.f2, base.f2),
                    (f"{where} Y", r.Y, base.Y),
                    (f"{where} eps = L2 f2 − c2 Y", r.eps, t.L[1] @ r.f2 - (1.0 - c1) * r.Y),
                    (f"{where} eps = c1 Y − L1 f1", r.eps, c1 * r.Y - t.L[0] @ r.f1),
                ], rtol=1e-9, atol=1e-10)
                eps[c1] = r.eps
        sys.c1 = 0.5
        # ε(c1) = L2 f2 − (1 − c1) Y moves with c1 (dε/dc1 = Y), measurably.
        spread = max(np.linalg.norm(eps[a] - eps[b]) for a in eps for b in eps)
        assert spread > 1e-3 * np.linalg.norm(base.Y)
        dualcase.assert_all_close([(f"state {k} ε(1) − ε(0)", eps[1.0] - eps[0.0], base.Y)],
                                  rtol=1e-9, atol=1e-10)
