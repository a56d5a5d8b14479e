"""The closed chain's forward-dynamics derivatives (``DualArm.forward_dynamics_derivatives``)
against Pinocchio's ``computeConstraintDynamicsDerivatives`` on the model of
:class:`pinref.PinDualArm` (the two arms plus the object as a free-flyer welded to both tools
by two ``CONTACT_6D`` constraints), on random consistent states of each ``dualcase`` pair.

Coordinates. Pinocchio's unknowns are the arms' joints and the object's free-flyer (its
configuration a pose, its velocity the body twist [Rᵀ ṗ_c; Rᵀ ω_c]), all independent; chaindyn
eliminates the object (its pose and twist are arm 1's tool frame times the grasp, ``X_c =
X_E1 G1⁻¹``, and ``v_c = J'1 q̇1``). On the set of consistent states (closed chain, A* q̇ = 0)
the two describe the same mechanics, so their derivatives agree *along that set*: for a
direction (δq, δq̇) tangent to it, chaindyn's ``∂q̈/∂q δq + ∂q̈/∂q̇ δq̇`` equals Pinocchio's
with the object's directions filled in by the chain rule, ``δ_f = J_f δq1`` (J_f the LOCAL
Jacobian of the object frame carried by arm 1) and ``δv_f = (∂v_f/∂q1) δq1 + J_f δq̇1``
(Pinocchio's own ``getFrameVelocityDerivatives`` of that frame, LOCAL). Off the set the two
are different functions (chaindyn's constraint is that both arms give the object the same
classical acceleration of its centre of mass, with the object wherever arm 1 puts it;
Pinocchio's is the weld's relative spatial acceleration in the tool frame, with the object
where its free-flyer is), so the full-coordinate derivatives differ in the directions that
leave it, and only tangent directions are compared:

- τ: every column (a change of τ keeps the state consistent);
- q̇ at fixed q: the columns of a basis of ker A*(q) (numpy's SVD, not chaindyn's reduction);
- q: each basis column δq of ker A* together with the δq̇ that keeps A*(q) q̇ = 0 to first
  order, δq̇ = −A*⁺ (∂A*/∂q δq) q̇ (that derivative of A* by a central difference of
  ``terms(q ± h δq).A_star``, h = 1e-6: its error, ~1e-10 of δq̇, is far below the tolerance).

Wrenches: Pinocchio's λ_i is the wrench the object exerts on tool i in the tool frame
(test_dual_arm_vs_pinocchio.py), so ``f_i = −[R_Ei λ_lin; R_Ei λ_ang]`` and
``δf_i = −blockdiag(R_Ei) δλ_i − [δθ × (R λ_lin); δθ × (R λ_ang)]`` with ``δθ = J_i,ang δq_i``.
Tolerance: 1e-9 of the largest entry of the compared reference matrix.
"""

import functools

import numpy as np
import pinocchio as pin
import pytest

import dualcase
import pinref

N_STATES = 6
RTOL = 1e-9
LOCAL = pin.ReferenceFrame.LOCAL


@functools.lru_cache(maxsize=None)
def _setup(case_id):
    s = dualcase.setup(case_id)
    p = pinref.dual_arm_reference(s)
    # The object frame as arm 1 carries it: tool 1's frame times G1⁻¹.
    g1 = pin.SE3(np.asarray(s.obj.grasp_poses[0], dtype=float))
    fid = p.model.addFrame(pin.Frame("object_by_arm1", p.tool_joints[0], 0,
                                     p.tool_placements[0] * g1.inverse(), pin.FrameType.OP_FRAME))
    p.data = p.model.createData()
    pin.initConstraintDynamics(p.model, p.data, p.cms, p.cds)
    rng = np.random.default_rng(sum(map(ord, case_id)) + 7)
    states = dualcase.consistent_states(s.system(), s.q0, rng, N_STATES)
    return s, p, fid, states


def _null_space(a):
    _, sv, vt = np.linalg.svd(a)
    assert sv[-1] > 1e-6 * sv[0]
    return vt[a.shape[0]:].T


def _pinocchio_derivatives(p, fid, q, qd, tau, object_pose, object_twist):
    """Pinocchio's (ddq_dq, ddq_dv, ddq_dtau, dlambda_dq, dlambda_dv, dlambda_dtau) at the full
    state, the object frame's LOCAL Jacobian and velocity derivative (6 × nv), and the tools'
    rotations and λ's."""
    qf, vf = p.free_flyer_state(object_pose, object_twist)
    qq, vv = np.concatenate([q, qf]), np.concatenate([qd, vf])
    tt = np.concatenate([tau, np.zeros(6)])
    a = pin.constraintDynamics(p.model, p.data, qq, vv, tt, p.cms, p.cds, p.prox)
    lambdas = [np.array(cd.contact_force.vector) for cd in p.cds]
    out = [np.array(x) for x in pin.computeConstraintDynamicsDerivatives(p.model, p.data, p.cms, p.cds, p.prox)]
    pin.computeForwardKinematicsDerivatives(p.model, p.data, qq, vv, np.array(a))
    pin.updateFramePlacements(p.model, p.data)
    dv_dq, _ = pin.getFrameVelocityDerivatives(p.model, p.data, fid, LOCAL)
    pin.computeJointJacobians(p.model, p.data, qq)
    pin.updateFramePlacements(p.model, p.data)
    jf = pin.getFrameJacobian(p.model, p.data, fid, LOCAL)
    rotations, tool_jac = [], []
    for i in range(2):
        oMc = p.data.oMi[p.tool_joints[i]] * p.tool_placements[i]
        rotations.append(oMc.rotation.copy())
        # The tool frame's world-aligned angular Jacobian (6 × nv).
        j = pin.getFrameJacobian(p.model, p.data, p.tool_joints[i], p.tool_placements[i],
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        tool_jac.append(np.array(j))
    return out, np.array(jf), np.array(dv_dq), lambdas, rotations, tool_jac


def _close(what, got, ref):
    scale = np.max(np.abs(ref))
    err = np.max(np.abs(got - ref))
    return None if err <= RTOL * scale else f"{what}: error {err:.3e} exceeds {RTOL:.0e} × {scale:.3e}"


@pytest.mark.parametrize("case_id", [c.id for c in dualcase.CASES])
def test_derivatives_match_constraint_dynamics_derivatives(case_id):
    s, p, fid, states = _setup(case_id)
    sys = s.system(0.4)
    n = sys.dof
    n1 = s.arms[0].dof
    failures = []
    for k, (q, qd, tau) in enumerate(states):
        t = sys.terms(q, qd)
        d = sys.forward_dynamics_derivatives(q, qd, tau)
        r = sys.forward_dynamics(q, qd, tau)
        (ddq_dq, ddq_dv, ddq_dtau, dl_dq, dl_dv, dl_dtau), jf, dvf_dq, lambdas, rot, tool_jac = \
            _pinocchio_derivatives(p, fid, q, qd, tau, t.object_pose, t.object_twist)
        # The object's directions as functions of arm 1's (zero columns for arm 2).
        jf, dvf_dq = jf[:, :n], dvf_dq[:, :n]
        assert np.max(np.abs(jf[:, n1:])) == 0.0 and np.max(np.abs(dvf_dq[:, n1:])) == 0.0
        # Directions: τ all; q̇ along ker A*; q along ker A* with the compensating δq̇.
        basis = _null_space(t.A_star)
        h = 1e-6
        dqd_comp = []
        for col in basis.T:
            da = (sys.terms(q + h * col, qd).A_star - sys.terms(q - h * col, qd).A_star) / (2 * h)
            dqd_comp.append(-np.linalg.pinv(t.A_star) @ (da @ qd))
        dqd_comp = np.array(dqd_comp).T
        assert np.max(np.abs(t.A_star @ basis)) < 1e-12

        def pin_total(x_q, x_v, d_q, d_v):
            """Pinocchio's total derivative along (δq, δq̇) = columns of (d_q, d_v)."""
            df = jf @ d_q
            dvf = dvf_dq @ d_q + jf @ d_v
            return x_q[:, :n] @ d_q + x_q[:, n:] @ df + x_v[:, :n] @ d_v + x_v[:, n:] @ dvf

        zero = np.zeros_like(basis)
        dirs = {
            "τ": None,
            "q̇ (tangent)": (zero, basis),
            "q (tangent, with δq̇)": (basis, dqd_comp),
        }
        for name, dd in dirs.items():
            where = f"{case_id} state {k}, along {name}"
            if dd is None:
                ours_qdd, pin_qdd = d["dqdd_dtau"], ddq_dtau[:n, :n]
                ours_f = [d["df1_dtau"], d["df2_dtau"]]
                dl = dl_dtau[:, :n]
                dtheta_dirs = np.zeros((n, n))
            else:
                d_q, d_v = dd
                ours_qdd = d["dqdd_dq"] @ d_q + d["dqdd_dqd"] @ d_v
                pin_qdd = pin_total(ddq_dq[:n], ddq_dv[:n], d_q, d_v)
                ours_f = [d["df1_dq"] @ d_q + d["df1_dqd"] @ d_v, d["df2_dq"] @ d_q + d["df2_dqd"] @ d_v]
                dl = pin_total(dl_dq, dl_dv, d_q, d_v)
                dtheta_dirs = d_q
            failures.append(_close(f"{where}: q̈", ours_qdd, pin_qdd))
            for i in range(2):
                R, lam = rot[i], lambdas[i]
                dli = dl[6 * i:6 * i + 6]
                dtheta = tool_jac[i][3:, :n] @ dtheta_dirs
                ref = -np.vstack([R @ dli[:3], R @ dli[3:]])
                ref -= np.vstack([np.cross(dtheta.T, R @ lam[:3]).T, np.cross(dtheta.T, R @ lam[3:]).T])
                failures.append(_close(f"{where}: f{i + 1}", ours_f[i], ref))
        # The wrenches themselves agree (the sign convention used above).
        for i, f in enumerate((r.f1, r.f2)):
            R, lam = rot[i], lambdas[i]
            failures.append(_close(f"{case_id} state {k}: f{i + 1}", f, -np.concatenate([R @ lam[:3], R @ lam[3:]])))
    failures = [f for f in failures if f]
    assert not failures, f"{len(failures)} mismatches; first:\n" + "\n".join(failures[:4])


@pytest.mark.parametrize("case_id", [c.id for c in dualcase.CASES])
def test_derivatives_layout_and_consistency(case_id):
    """Shapes and dtypes; q̈ and the wrenches' derivatives do not depend on c1 along the
    tangent directions; ε's follow from the wrenches', ε = L2 f2 − c2 Y (τ columns)."""
    s, _, _, states = _setup(case_id)
    n = s.q0.size
    q, qd, tau = states[0]
    base = s.system(0.5).forward_dynamics_derivatives(q, qd, tau)
    for key, value in base.items():
        rows = n if key.startswith("dqdd") else 6
        assert value.shape == (rows, n) and value.dtype == np.float64, key
    t = s.system(0.5).terms(q, qd)
    basis = _null_space(t.A_star)
    for c1 in (0.0, 1.0):
        d = s.system(c1).forward_dynamics_derivatives(q, qd, tau)
        for key in ("dqdd_dtau", "df1_dtau", "df2_dtau", "dY_dtau"):
            np.testing.assert_allclose(d[key], base[key], rtol=0, atol=1e-9 * np.max(np.abs(base[key])))
        for key in ("dqdd_dqd", "df1_dqd", "df2_dqd"):
            np.testing.assert_allclose(d[key] @ basis, base[key] @ basis, rtol=0,
                                       atol=1e-9 * np.max(np.abs(base[key] @ basis)))
        np.testing.assert_allclose(d["deps_dtau"], t.L[1] @ d["df2_dtau"] - (1 - c1) * d["dY_dtau"],
                                   rtol=0, atol=1e-9 * np.max(np.abs(d["deps_dtau"])))
