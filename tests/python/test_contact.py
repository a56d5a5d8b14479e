"""Featherstone's contact model from Python (docs/theory.md §6): the change of basis, eq. (12)
against a dense KKT solve built in numpy from Pinocchio's joint-space quantities (the
independent oracle), the closed loop of eq. (13) for three environments and the compliant
wrist, and bad input.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import chaindyn
from pinref import PinArm
from urdfgen import random_rotation

MODELS = Path(__file__).resolve().parents[2] / "models"
LOCKED = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
PLATE = np.array([0.5, 0.0, 0.25])
Q_PANDA = np.array([0.1, -0.4, 0.2, -2.0, 0.1, 1.8, 0.7])


def amax(a):
    """max |a|, 0 for an empty array."""
    a = np.asarray(a)
    return float(np.abs(a).max()) if a.size else 0.0


def homogeneous(R=None, p=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = p
    return T


def skew(r):
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def shift(r):
    """Motion vectors at E expressed at P = E + r: [[1, −S(r)], [0, 1]]."""
    X = np.eye(6)
    X[:3, 3:] = -skew(r)
    return X


def cross_motion(v, m):
    w, vl = v[3:], v[:3]
    return np.concatenate([np.cross(w, m[:3]) + np.cross(vl, m[3:]), np.cross(w, m[3:])])


def cross_force(v, f):
    w, vl = v[3:], v[:3]
    return np.concatenate([np.cross(w, f[:3]), np.cross(w, f[3:]) + np.cross(vl, f[:3])])


TOOL = homogeneous(p=(0.0, 0.0, 0.1))


def panda_pair():
    xml = (MODELS / "panda.urdf").read_text()
    arm = chaindyn.Arm.from_urdf(MODELS / "panda.urdf", "panda_hand", locked=LOCKED, tool_pose=TOOL)
    ref = PinArm(xml, "panda_hand", locked=LOCKED, tool_pose=TOOL)
    return arm, ref


def plate_pair():
    xml = (MODELS / "spring_plate.urdf").read_text()
    base = homogeneous(p=PLATE)
    arm = chaindyn.Arm.from_urdf(MODELS / "spring_plate.urdf", "plate_surface", base_pose=base)
    ref = PinArm(xml, "plate_surface", base_pose=base)
    return arm, ref


FREE_MASS = 2.5
FREE_COM = np.array([0.02, -0.01, 0.03])
FREE_INERTIA = np.array([[0.05, 0.004, -0.002], [0.004, 0.04, 0.001], [-0.002, 0.001, 0.03]])
GRAVITY = np.array([0.0, 0.0, -9.81])


class JointSpace:
    """One body of the KKT system: M ẍ + (contact) = h; the contacting body's spatial
    acceleration at P is J ẍ + bias."""

    def __init__(self, M, h, J, bias):
        self.M, self.h, self.J, self.bias = M, h, J, bias


def environments(rng, p):
    """(name, chaindyn Environment, q, v, its joint-space description at P by Pinocchio / numpy)."""
    out = []
    fixed_pose = homogeneous(random_rotation(rng), rng.uniform(-0.5, 0.5, 3))
    out.append(("fixed", chaindyn.Environment.fixed(fixed_pose), np.zeros(0), np.zeros(0),
                JointSpace(np.zeros((0, 0)), np.zeros(0), np.zeros((6, 0)), np.zeros(6))))

    # Free body: the unknown is its spatial acceleration at P; I_P a = f_g − v ×* I_P v + fᶜ.
    R = random_rotation(rng)
    o = p + rng.uniform(-0.1, 0.1, 3)
    v = rng.uniform(-1, 1, 6)
    env = chaindyn.Environment.free_body(FREE_MASS, FREE_COM, FREE_INERTIA, GRAVITY)
    qe = env.free_body_state(homogeneous(R, o))
    c = o + R @ FREE_COM
    Ic = R @ FREE_INERTIA @ R.T
    r = c - p
    IP = np.zeros((6, 6))
    IP[:3, :3] = FREE_MASS * np.eye(3)
    IP[:3, 3:] = -FREE_MASS * skew(r)
    IP[3:, :3] = FREE_MASS * skew(r)
    IP[3:, 3:] = Ic - FREE_MASS * skew(r) @ skew(r)
    w = v[3:]
    vP = np.concatenate([v[:3] + np.cross(w, p - o), w])
    fg = np.concatenate([FREE_MASS * GRAVITY, np.cross(FREE_MASS * r, GRAVITY)])
    out.append(("free body", env, qe, v, JointSpace(IP, fg - cross_force(vP, IP @ vP), np.eye(6), np.zeros(6))))

    # The spring-mounted plate (Pinocchio for M, h, J, J̇q̇; springs in numpy).
    plate, pref = plate_pair()
    n = plate.dof
    K = rng.uniform(10, 100, n)
    rest = rng.uniform(-0.3, 0.3, n)
    B = rng.uniform(0.1, 2.0, n)
    env = chaindyn.Environment.passive(plate, K, rest, B)
    qe, ve = rng.uniform(-0.3, 0.3, n), rng.uniform(-1, 1, n)
    E = pref.fk(qe)[:3, 3]
    X = shift(p - E)
    tau_p = -K * (qe - rest) - B * ve
    out.append(("passive plate", env, qe, ve,
                JointSpace(pref.mass_matrix(qe), tau_p - pref.nonlinear_effects(qe, ve),
                           X @ pref.jacobian(qe), X @ pref.jdot_qdot_spatial(qe, ve))))
    return out


def kkt(rb, eb, T2, sdot_alpha):
    """[[M_r, 0, J_rᵀT2], [0, M_e, −J_eᵀT2], [T2ᵀJ_r, −T2ᵀJ_e, 0]] [ẍ_r; ẍ_e; λ] =
    [h_r; h_e; T2ᵀ(Ṡᶜα − bias_r + bias_e)]; returns (ẍ_r, ẍ_e, fᶜ = T2 λ)."""
    nr, ne, d = rb.M.shape[0], eb.M.shape[0], T2.shape[1]
    Ar, Ae = T2.T @ rb.J, T2.T @ eb.J
    K = np.zeros((nr + ne + d,) * 2)
    K[:nr, :nr] = rb.M
    K[nr:nr + ne, nr:nr + ne] = eb.M
    K[:nr, nr + ne:] = Ar.T
    K[nr:nr + ne, nr + ne:] = -Ae.T
    K[nr + ne:, :nr] = Ar
    K[nr + ne:, nr:nr + ne] = -Ae
    rhs = np.concatenate([rb.h, eb.h, T2.T @ (sdot_alpha - rb.bias + eb.bias)])
    x = np.linalg.solve(K, rhs)
    return x[:nr], x[nr:nr + ne], T2 @ x[nr + ne:]


def sdot_alpha_numpy(Sc, v_r, v_e):
    """Ṡᶜα = vᵉ ×ₘ (Sᶜα) + [u × (Sᶜα)_ang; 0], α = Sᶜᵀ(vʳ − vᵉ) (orthonormal Sᶜ), u = (vʳ − vᵉ)_lin."""
    dv = v_r - v_e
    w = Sc @ (Sc.T @ dv)
    return cross_motion(v_e, w) + np.concatenate([np.cross(dv[:3], w[3:]), np.zeros(3)])


def contact_types(rng):
    out = [("point", chaindyn.Contact.point), ("face", chaindyn.Contact.face)]
    for k in (4, 2):
        Sc = rng.uniform(-1, 1, (6, k))
        out.append((f"custom k={k}", lambda surface, Sc=Sc: chaindyn.Contact.custom(Sc, surface=surface)))
    return out


# ---------------------------------------------------------------------------------------
# Change of basis


def test_special_basis_is_reciprocal_and_block_diagonal():
    rng = np.random.default_rng(1)
    arm, ref = panda_pair()
    worst = [0.0, 0.0]
    for _ in range(4):
        q, qd = Q_PANDA + rng.uniform(-0.2, 0.2, 7), rng.uniform(-1, 1, 7)
        Phi, b = arm.op_space(q, qd)
        # Pinocchio as an oracle for Φʳ = J D⁻¹ Jᵀ and bʳ.
        Phi_p, b_p = ref.op_space(q, qd)
        assert np.abs(Phi - Phi_p).max() < 1e-10 * np.abs(Phi_p).max()
        assert np.abs(b - b_p).max() < 1e-9 * max(1.0, np.abs(b_p).max())
        for k in range(7):
            # Orthonormal freedoms, as every chaindyn.Contact has (an ill-conditioned basis
            # scales the errors by its condition number).
            Sc = np.linalg.qr(rng.uniform(-1, 1, (6, 6)))[0][:, :k]
            for T2 in (None, chaindyn.reciprocal_complement(Sc) @ np.linalg.qr(rng.uniform(-1, 1, (6 - k, 6 - k)))[0]):
                cb = chaindyn.ChangeOfBasis(Phi, Sc, T2)
                d = 6 - k
                assert cb.d == d
                assert cb.S1.shape == (6, k) and cb.T1.shape == (6, k)
                assert cb.S2.shape == (6, d) and cb.T2.shape == (6, d)
                assert cb.Phi11.shape == (k, k) and cb.Phi22.shape == (d, d)
                assert np.array_equal(cb.S1, Sc)
                S = np.hstack([cb.S1, cb.S2])
                T = np.hstack([cb.T1, cb.T2])
                recip = np.abs(S.T @ T - np.eye(6)).max()
                special = T.T @ Phi @ T
                blocks = np.zeros((6, 6))
                blocks[:k, :k] = cb.Phi11
                blocks[k:, k:] = cb.Phi22
                block = np.abs(special - blocks).max() / np.abs(special).max()
                assert recip < 1e-12, recip
                assert block < 1e-12, block
                worst = [max(worst[0], recip), max(worst[1], block)]
                assert np.allclose(cb.Xm, T.T, rtol=0, atol=0) and np.allclose(cb.Xf, S.T, rtol=0, atol=0)
                assert amax(cb.T2.T @ Sc) < 1e-12
                # The definitions: T1 = Φ⁻¹S1(S1ᵀΦ⁻¹S1)⁻¹, S2 = ΦT2(T2ᵀΦT2)⁻¹.
                Pi = np.linalg.inv(Phi)
                if k:
                    assert np.allclose(cb.T1, Pi @ Sc @ np.linalg.inv(Sc.T @ Pi @ Sc), rtol=1e-9, atol=1e-9 * np.abs(cb.T1).max())
                if d:
                    T2g = cb.T2
                    assert np.allclose(cb.S2, Phi @ T2g @ np.linalg.inv(T2g.T @ Phi @ T2g), rtol=1e-9, atol=1e-12)
                if T2 is not None:
                    assert amax(cb.T2 - T2) == 0.0
                a = rng.uniform(-1, 1, 6)
                assert np.allclose(cb.motion_coords(a), T.T @ a, atol=1e-14)
                assert np.allclose(cb.force_coords(a), S.T @ a, atol=1e-14)
    print(f"change of basis: worst reciprocity error {worst[0]:.2e}, block-diagonal error {worst[1]:.2e}")


def test_default_complement_rule():
    rng = np.random.default_rng(2)
    x, y, z, o = np.eye(3)[0], np.eye(3)[1], np.eye(3)[2], np.zeros(3)
    Sc = np.column_stack([np.r_[x, o], np.r_[y, o], np.r_[o, z]])
    want = np.column_stack([np.r_[z, o], np.r_[o, x], np.r_[o, y]])
    assert np.abs(chaindyn.reciprocal_complement(Sc) - want).max() < 1e-15
    # The same rule everywhere: ChangeOfBasis without T2 uses it.
    assert np.abs(chaindyn.ChangeOfBasis(np.eye(6), Sc).T2 - want).max() < 1e-15
    for k in range(7):
        Sc = rng.uniform(-1, 1, (6, k))
        T2 = chaindyn.reciprocal_complement(Sc)
        assert T2.shape == (6, 6 - k)
        assert amax(T2.T @ Sc) < 1e-13
        assert amax(T2.T @ T2 - np.eye(6 - k)) < 1e-13
        # Depends only on the span of S_c.
        A = 2 * np.eye(k) + rng.uniform(-0.5, 0.5, (k, k))
        assert amax(chaindyn.reciprocal_complement(Sc @ A) - T2) < 1e-10


# ---------------------------------------------------------------------------------------
# Eq. (12) vs KKT


def consistent(rng, arm, q, qd, env, qe, ve, make_contact):
    """A contact frame through the tool point P with a random orientation on the environment's
    contact body, and q̇ made consistent with it (T2ᵀ(vʳ − vᵉ) = 0, minimum-norm change)."""
    X = arm.fk(q)
    p = X[:3, 3]
    body = env.body_pose(qe) if env.nq else env.body_pose()
    C = homogeneous(random_rotation(rng), p)
    contact = make_contact(np.linalg.inv(body) @ C)
    _, _, v_e, body = env.terms(qe, ve, p)
    _, _, T2 = contact.geometry(body)
    J = arm.jacobian(q)
    A = T2.T @ J
    qd = qd - A.T @ np.linalg.solve(A @ A.T, T2.T @ (J @ qd - v_e))
    return contact, qd


def test_eq12_matches_a_dense_kkt_solve_with_pinocchio_dynamics():
    rng = np.random.default_rng(3)
    arm, ref = panda_pair()
    worst = 0.0
    for trial in range(3):
        q = Q_PANDA + rng.uniform(-0.2, 0.2, 7)
        for ename, env, qe, ve, eb in environments(rng, arm.fk(q)[:3, 3]):
            for cname, make in contact_types(rng):
                contact, qd = consistent(rng, arm, q, rng.uniform(-1, 1, 7), env, qe, ve, make)
                p = arm.fk(q)[:3, 3]
                Phi_r, b_r = arm.op_space(q, qd)
                v_r = arm.jacobian(q) @ qd
                Phi_e, b_e, v_e, body = env.terms(qe, ve, p)
                frame, Sc, T2 = contact.geometry(body)
                sa = contact.sdot_alpha(body, v_r, v_e)
                assert np.allclose(sa, sdot_alpha_numpy(Sc, v_r, v_e), atol=1e-12)
                # The environment's Φᵉ, bᵉ against Pinocchio / numpy.
                if eb.M.shape[0]:
                    Minv = np.linalg.inv(eb.M)
                    assert np.allclose(Phi_e, eb.J @ Minv @ eb.J.T, rtol=1e-9, atol=1e-9 * np.abs(Phi_e).max())
                    assert np.allclose(b_e, eb.bias + eb.J @ Minv @ eb.h, rtol=1e-9, atol=1e-9)
                f_r = rng.uniform(-20, 20, 6)
                tau = arm.jacobian(q).T @ f_r
                rb = JointSpace(ref.mass_matrix(q), tau - ref.nonlinear_effects(q, qd), ref.jacobian(q), ref.jdot_qdot_spatial(q, qd))
                qdd_r, qdd_e, fc_kkt = kkt(rb, eb, T2, sa)
                fc = chaindyn.contact_force(Phi_r, b_r, f_r, Phi_e, b_e, Sc, sa, T2)
                scale = max(1.0, np.abs(fc_kkt).max())
                err = np.abs(fc - fc_kkt).max() / scale
                worst = max(worst, err)
                assert err < 1e-9, f"{cname} on {ename}: fᶜ error {err:.3e}"
                # The default T2 gives the same fᶜ (it is a change of coordinates only).
                assert np.abs(chaindyn.contact_force(Phi_r, b_r, f_r, Phi_e, b_e, Sc, sa) - fc_kkt).max() < 1e-9 * scale
                sol = chaindyn.contact_dynamics(Phi_r, b_r, f_r, Phi_e, b_e, Sc, sa, T2)
                assert sol.f2c.shape == (T2.shape[1],)
                assert np.allclose(sol.fc, T2 @ sol.f2c, atol=1e-12 * scale)
                a_r = rb.J @ qdd_r + rb.bias
                assert np.abs(sol.a_r - a_r).max() < 1e-9 * max(1.0, np.abs(a_r).max())
                if eb.M.shape[0]:
                    a_e = eb.J @ qdd_e + eb.bias
                    assert np.abs(sol.a_e - a_e).max() < 1e-9 * max(1.0, np.abs(a_e).max())
                # Eq. (4): Sᶜᵀ fᶜ = 0.
                assert np.abs(Sc.T @ fc).max() < 1e-11 * scale
    print(f"eq. (12) vs KKT with Pinocchio's dynamics: worst relative fᶜ error {worst:.2e}")


# ---------------------------------------------------------------------------------------
# Closed loop, eqs. (14)-(15)


def closed_loop(rng, Phi_r, b_r, v_r, p, label):
    worst = 0.0
    for make in (chaindyn.Contact.point, chaindyn.Contact.face):
        C = homogeneous(random_rotation(rng), p)
        d = make().d
        u_m, u_f = rng.uniform(-2, 2, 6 - d), rng.uniform(-10, 10, d)  # the same for every environment
        f2s = {}
        for ename, env, qe, ve, _ in environments(rng, p):
            Phi_e, b_e, v_e, body = env.terms(qe, ve, p)
            contact = make(np.linalg.inv(body) @ C)
            _, Sc, T2 = contact.geometry(body)
            sa = contact.sdot_alpha(body, v_r, v_e)
            f_r = chaindyn.hybrid_force(Phi_r, b_r, Sc, u_m, u_f, T2)
            cb = chaindyn.ChangeOfBasis(Phi_r, Sc, T2)
            assert np.allclose(f_r, np.linalg.solve(Phi_r, Sc @ u_m - b_r) + T2 @ u_f, rtol=1e-10, atol=1e-10)
            sol = chaindyn.contact_dynamics(Phi_r, b_r, f_r, Phi_e, b_e, Sc, sa, T2)
            a = cb.Xm @ sol.a_r
            e14 = np.abs(a[:6 - d] - u_m).max() / np.abs(u_m).max()
            e15 = np.abs(sol.f2c + np.linalg.solve(cb.Phi22, a[6 - d:]) - u_f).max() / np.abs(u_f).max()
            assert e14 < 1e-9, f"{label} {contact.kind} on {ename}: eq. (14) error {e14:.3e}"
            assert e15 < 1e-9, f"{label} {contact.kind} on {ename}: eq. (15) error {e15:.3e}"
            worst = max(worst, e14, e15)
            f2s[ename] = sol.f2c
        names = list(f2s)
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                diff = np.abs(f2s[names[i]] - f2s[names[j]]).max()
                assert diff > 1e-3 * np.abs(f2s[names[i]]).max(), f"f₂ᶜ alone should depend on the environment ({names[i]}, {names[j]})"
        print(f"{label}, {make.__name__}: f₂ᶜ[0] " + ", ".join(f"{n} {f[0]:.4f}" for n, f in f2s.items()))
    return worst


def test_closed_loop_is_independent_of_the_environment_rigid_arm():
    rng = np.random.default_rng(4)
    arm, _ = panda_pair()
    worst = 0.0
    for _ in range(3):
        q, qd = Q_PANDA + rng.uniform(-0.2, 0.2, 7), rng.uniform(-1, 1, 7)
        Phi, b = arm.op_space(q, qd)
        worst = max(worst, closed_loop(rng, Phi, b, arm.jacobian(q) @ qd, arm.fk(q)[:3, 3], "Panda"))
    print(f"rigid arm: worst relative error of eqs. (14)-(15) {worst:.2e}")


def wrist():
    K = np.diag([3e4, 3e4, 5e4, 300.0, 300.0, 200.0])
    K[0, 4] = K[4, 0] = 50.0
    I = np.array([[2e-3, 1e-4, 0], [1e-4, 2.5e-3, 0], [0, 0, 1.5e-3]])
    return chaindyn.CompliantWrist(0.8, [0.0, 0.01, -0.03], I, K, 0.01 * K,
                                   homogeneous(p=(0, 0, 0.05)), GRAVITY), I


def test_compliant_wrist_terms_closed_loop_and_spring():
    rng = np.random.default_rng(5)
    w, I = wrist()
    worst = 0.0
    for _ in range(3):
        R, o = random_rotation(rng), rng.uniform(-0.5, 0.5, 3)
        X = homogeneous(R, o)
        twist = rng.uniform(-1, 1, 6)
        Phi, b = w.terms(X, twist)
        # Φʳ = inverse spatial inertia at E (Pinocchio's Inertia, rotated to world axes).
        Ib = pin.Inertia(0.8, np.array([0.0, 0.01, -0.03]), I).matrix()
        Rw = np.kron(np.eye(2), R)
        assert np.abs(Phi @ (Rw @ Ib @ Rw.T) - np.eye(6)).max() < 1e-11
        worst = max(worst, closed_loop(rng, Phi, b, twist, o, "wrist"))
        f_cmd = rng.uniform(-20, 20, 6)
        F = w.flange_target(f_cmd, X)
        Rr = (F @ homogeneous(p=(0, 0, 0.05)))
        wf = twist[3:]
        vf = np.r_[twist[:3] - np.cross(wf, Rr[:3, 3] - F[:3, 3]), wf]
        assert np.allclose(w.wrench(F, vf, X, twist), f_cmd, atol=1e-9 * 20)
    print(f"compliant wrist: worst relative error of eqs. (14)-(15) {worst:.2e}")


# ---------------------------------------------------------------------------------------
# Bad input


def test_bad_input():
    rng = np.random.default_rng(6)
    Sc = np.eye(6)[:, :3]
    # Φʳ not SPD (a rank-5 Φʳ: fewer than 6 DMF at P): the method does not apply.
    A = rng.uniform(-1, 1, (6, 5))
    with pytest.raises(chaindyn.DynamicsError, match="not positive definite"):
        chaindyn.ChangeOfBasis(A @ A.T, Sc)
    with pytest.raises(chaindyn.ChaindynError):
        chaindyn.hybrid_force(A @ A.T, np.zeros(6), Sc, np.zeros(3), np.zeros(3))
    with pytest.raises(chaindyn.ChaindynError):
        chaindyn.contact_force(-np.eye(6), np.zeros(6), np.zeros(6), np.zeros((6, 6)), np.zeros(6), Sc, np.zeros(6))
    # A 5-joint arm (Panda with joint 3 locked) has 5 DMF at its tool.
    arm5 = chaindyn.Arm.from_urdf(MODELS / "panda.urdf", "panda_hand", locked={**LOCKED, "panda_joint3": 0.0, "panda_joint5": 0.0})
    Phi5, _ = arm5.op_space(np.zeros(5), np.zeros(5))
    with pytest.raises(chaindyn.DynamicsError):
        chaindyn.ChangeOfBasis(Phi5, Sc)
    asym = np.eye(6)
    asym[0, 1] = 0.1
    with pytest.raises(chaindyn.ModelError, match="symmetric"):
        chaindyn.ChangeOfBasis(asym, Sc)
    with pytest.raises(chaindyn.ModelError, match="reciprocal"):
        chaindyn.ChangeOfBasis(np.eye(6), Sc, np.eye(6)[:, 2:5])
    with pytest.raises(chaindyn.ModelError, match="dependent"):
        chaindyn.ChangeOfBasis(np.eye(6), np.column_stack([Sc[:, 0], 2 * Sc[:, 0]]))
    # Wrong shapes and values: ValueError naming the argument.
    for args, name in [
        ((np.eye(5), Sc), "Phi_r"),
        ((np.eye(6), np.eye(5)[:, :3]), "S_c"),
        ((np.eye(6), np.ones((6, 7))), "S_c"),
        ((np.eye(6), np.ones(6)), "S_c"),
        ((np.eye(6), Sc, np.eye(6)[:, :2]), "T2"),
        ((np.full((6, 6), np.nan), Sc), "Phi_r"),
    ]:
        with pytest.raises(ValueError, match=name):
            chaindyn.ChangeOfBasis(*args)
    with pytest.raises(ValueError, match="u_m"):
        chaindyn.hybrid_force(np.eye(6), np.zeros(6), Sc, np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match="u_f"):
        chaindyn.hybrid_force(np.eye(6), np.zeros(6), Sc, np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="b_e"):
        chaindyn.contact_force(np.eye(6), np.zeros(6), np.zeros(6), np.zeros((6, 6)), np.zeros(5), Sc, np.zeros(6))
    with pytest.raises(ValueError, match="sdot_alpha"):
        chaindyn.contact_force(np.eye(6), np.zeros(6), np.zeros(6), np.zeros((6, 6)), np.zeros(6), Sc, [np.inf] * 6)
    with pytest.raises((TypeError, ValueError), match="Phi_r"):
        chaindyn.ChangeOfBasis("not an array", Sc)
    # Environments, contacts, the wrist, the controller.
    with pytest.raises(chaindyn.ModelError, match="mass"):
        chaindyn.Environment.free_body(-1.0, np.zeros(3), np.eye(3))
    with pytest.raises(chaindyn.ModelError, match="inertia"):
        chaindyn.Environment.free_body(1.0, np.zeros(3), -np.eye(3))
    plate, _ = plate_pair()
    with pytest.raises(ValueError, match="stiffness"):
        chaindyn.Environment.passive(plate, np.ones(2), np.zeros(3))
    with pytest.raises(ValueError, match="damping"):
        chaindyn.Environment.passive(plate, np.ones(3), np.zeros(3), -np.ones(3))
    env = chaindyn.Environment.passive(plate, np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="q"):
        env.terms(np.zeros(2), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="surface"):
        chaindyn.Contact.face(np.ones((4, 4)))
    with pytest.raises(chaindyn.ModelError, match="unilateral"):
        chaindyn.Contact.custom(Sc, unilateral=3)
    with pytest.raises(ValueError, match="stiffness"):
        chaindyn.CompliantWrist(1.0, np.zeros(3), np.eye(3) * 1e-3, -np.eye(6), np.eye(6))
    with pytest.raises(TypeError, match="trajectory"):
        chaindyn.HybridController("circle", [10.0], 1.0, 1.0)
    with pytest.raises(ValueError, match="force"):
        chaindyn.HybridController(np.eye(4), np.zeros(7), 1.0, 1.0)
    ctrl = chaindyn.HybridController(np.eye(4), [10.0, 0.0, 0.0], 1.0, 1.0)
    with pytest.raises(ValueError, match="S_c"):
        ctrl.control(0.0, np.eye(6), np.zeros(6), np.eye(4), np.zeros(6), np.eye(6)[:, :5])
