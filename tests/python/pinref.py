"""Pinocchio (PyPI ``pin``) as an independent reference for chaindyn's single-arm outputs.

:class:`PinArm` builds, from the same URDF text and the same options as
``chaindyn.Arm.from_urdf_string``, a Pinocchio model of exactly that arm:

- continuous joints are rewritten as revolute with wide limits (Pinocchio gives a
  continuous joint two coordinates, cos and sin);
- every joint that is not on the base→tip path is locked with ``buildReducedModel``: the
  ones the caller locks at their given value, the others (hanging from the fixed base, or
  above the base link) at 0, where they have no effect on the arm;
- the base link is put at ``base_pose``: every joint attached to the universe after the
  reduction gets its placement left-multiplied by ``base_pose · (pose of base_link)⁻¹``;
- a tool frame ``tip_link · tool_pose`` is added as an operational frame;
- gravity is set on the model.

Every method mirrors the chaindyn method of the same name and returns numpy arrays in
the same conventions (docs/theory.md §1 and §6: [linear; angular], world-aligned axes at the
tool origin, classical J̇q̇; spatial J̇q̇ for ``op_space``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Dict, List, Optional, Sequence

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def continuous_to_revolute(xml: str) -> str:
    """Rewrite every continuous joint as a revolute joint with wide limits."""
    root = ET.fromstring(xml)
    for joint in root.findall("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            for lim in joint.findall("limit"):
                joint.remove(lim)
            ET.SubElement(joint, "limit", lower="-100", upper="100", effort="100", velocity="100")
    return ET.tostring(root, encoding="unicode")


def urdf_root_link(xml: str) -> str:
    root = ET.fromstring(xml)
    links = [l.get("name") for l in root.findall("link")]
    children = {j.find("child").get("link") for j in root.findall("joint")}
    roots = [l for l in links if l not in children]
    assert len(roots) == 1, roots
    return roots[0]


def arm_and_reference(case):
    """A robot case of `robots.CASES` as a chaindyn Arm and its Pinocchio reference, built from
    the same URDF, links, poses, locked joints and gravity."""
    import chaindyn

    arm = chaindyn.Arm.from_urdf(str(case.path), case.tip_link, base_link=case.base_link,
                                 base_pose=case.base_pose, tool_pose=case.tool_pose,
                                 locked=case.locked_dict, gravity=case.gravity)
    ref = PinArm(case.path.read_text(), case.tip_link, case.base_link, case.base_pose,
                 case.tool_pose, case.locked_dict, case.gravity)
    return arm, ref


class PinArm:
    def __init__(self, xml: str, tip_link: str, base_link: Optional[str] = None,
                 base_pose: Optional[np.ndarray] = None, tool_pose: Optional[np.ndarray] = None,
                 locked: Optional[Dict[str, float]] = None,
                 gravity: Sequence[float] = (0.0, 0.0, -9.81)):
        locked = dict(locked or {})
        base_link = base_link if base_link is not None else urdf_root_link(xml)
        base_pose = np.eye(4) if base_pose is None else np.asarray(base_pose, dtype=float)
        tool_pose = np.eye(4) if tool_pose is None else np.asarray(tool_pose, dtype=float)

        full = pin.buildModelFromXML(continuous_to_revolute(xml))
        tip_joint = full.frames[full.getFrameId(tip_link, pin.FrameType.BODY)].parentJoint
        base_joint = full.frames[full.getFrameId(base_link, pin.FrameType.BODY)].parentJoint
        above = set(full.supports[base_joint])
        if base_joint not in set(full.supports[tip_joint]):
            raise ValueError(f"tip {tip_link} is not below base {base_link}")
        chain = [j for j in full.supports[tip_joint] if j not in above]
        for name in locked:
            assert full.existJointName(name), name
        q_ref = pin.neutral(full)
        lock_ids = []
        for j in range(1, full.njoints):
            if j in chain and full.names[j] not in locked:
                continue
            lock_ids.append(j)
            name = full.names[j]
            if name in locked:
                assert full.joints[j].nq == 1, name
                q_ref[full.joints[j].idx_q] = locked[name]
        model = pin.buildReducedModel(full, lock_ids, q_ref) if lock_ids else full

        # Base pose: the base link (now attached to the universe) goes to base_pose.
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        o_M_base = data.oMf[model.getFrameId(base_link, pin.FrameType.BODY)]
        shift = pin.SE3(base_pose) * o_M_base.inverse()
        for j in range(1, model.njoints):
            if model.parents[j] == 0:
                model.jointPlacements[j] = shift * model.jointPlacements[j]
        for f in range(1, len(model.frames)):
            if model.frames[f].parentJoint == 0:  # frames fixed to the world move with the base
                model.frames[f].placement = shift * model.frames[f].placement

        # Tool frame.
        tip_fid = model.getFrameId(tip_link, pin.FrameType.BODY)
        tip_frame = model.frames[tip_fid]
        self.tool_fid = model.addFrame(pin.Frame("chaindyn_tool", tip_frame.parentJoint, tip_fid,
                                                 tip_frame.placement * pin.SE3(tool_pose),
                                                 pin.FrameType.OP_FRAME))
        model.gravity.linear = np.asarray(gravity, dtype=float)

        assert model.nq == model.nv, "unexpected multi-coordinate joint"
        self.model = model
        self.data = model.createData()
        self.joint_names: List[str] = [model.names[j] for j in range(1, model.njoints)]
        self.dof = model.nv
        self.lower = np.array(model.lowerPositionLimit)
        self.upper = np.array(model.upperPositionLimit)

    # Kinematics ---------------------------------------------------------------------
    def fk(self, q):
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tool_fid].homogeneous.copy()

    def link_pose(self, q, name):
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(name, pin.FrameType.BODY)].homogeneous.copy()

    def has_link(self, name):
        return self.model.existFrame(name, pin.FrameType.BODY)

    def jacobian(self, q):
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, self.tool_fid, LWA)
        return np.array(J).reshape(6, self.dof)  # eigenpy returns a 6×1 matrix as (6,)

    def jdot_qdot(self, q, qd):
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.dof))
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameClassicalAcceleration(self.model, self.data, self.tool_fid, LWA).vector.copy()

    def jdot_qdot_spatial(self, q, qd):
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.dof))
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameAcceleration(self.model, self.data, self.tool_fid, LWA).vector.copy()

    # Dynamics -----------------------------------------------------------------------
    def rnea(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, q, qd, qdd).copy()

    def mass_matrix(self, q):
        M = np.array(pin.crba(self.model, self.data, q)).reshape(self.dof, self.dof)
        return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only

    def nonlinear_effects(self, q, qd):
        return pin.nonLinearEffects(self.model, self.data, q, qd).copy()

    def gravity_torques(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def forward_dynamics(self, q, qd, tau):
        return pin.aba(self.model, self.data, q, qd, tau).copy()

    def op_space(self, q, qd):
        J = self.jacobian(q)
        M = self.mass_matrix(q)
        h = self.nonlinear_effects(q, qd)
        MinvJt = np.linalg.solve(M, J.T)
        phi = J @ MinvJt
        b = self.jdot_qdot_spatial(q, qd) - J @ np.linalg.solve(M, h)
        return 0.5 * (phi + phi.T), b

    def kinetic_energy(self, q, qd):
        return float(pin.computeKineticEnergy(self.model, self.data, q, qd))

    def potential_energy(self, q):
        return float(pin.computePotentialEnergy(self.model, self.data, q))


class PinMultiArm:
    """k ≥ 2 arms (each a :class:`PinArm`) holding a rigid object, in one Pinocchio model: the
    joints of arm 1, arm 2, …, then the object as a free-flyer body (its frame at the
    centre of mass) welded to each arm's tool frame by a ``CONTACT_6D``
    ``RigidConstraintModel`` (joint1 = the arm's tool joint with the tool placement, joint2 =
    the object with the grasp pose, ``LOCAL`` reference frame). Solved by
    ``constraintDynamics`` with tight proximal settings, so that the solution is exact.

    Pinocchio's free-flyer configuration is [p; quaternion x, y, z, w]; its velocity is the
    object's twist in its own frame, [Rᵀ ṗ_c; Rᵀ ω_c]."""

    def __init__(self, arms: Sequence[PinArm], mass: float, inertia, grasp_poses):
        arms = list(arms)
        assert len(grasp_poses) == len(arms)
        model = pin.Model()
        model.gravity = pin.Motion(arms[0].model.gravity.vector.copy())
        for arm in arms[1:]:
            assert np.array_equal(arms[0].model.gravity.vector, arm.model.gravity.vector)
        self.tool_joints, self.tool_placements = [], []
        for k, arm in enumerate(arms):
            m = arm.model
            ids = {0: 0}
            for j in range(1, m.njoints):
                jid = model.addJoint(ids[m.parents[j]], m.joints[j], m.jointPlacements[j],
                                     f"arm{k + 1}_{m.names[j]}")
                model.appendBodyToJoint(jid, m.inertias[j], pin.SE3.Identity())
                ids[j] = jid
            tool = m.frames[arm.tool_fid]
            self.tool_joints.append(ids[tool.parentJoint])
            self.tool_placements.append(pin.SE3(tool.placement))
        self.k = len(arms)
        self.n = sum(arm.dof for arm in arms)
        assert model.nv == self.n
        self.ff = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "object")
        model.appendBodyToJoint(self.ff, pin.Inertia(float(mass), np.zeros(3),
                                                     np.asarray(inertia, dtype=float)),
                                pin.SE3.Identity())
        self.model = model
        self.data = model.createData()
        self.cms = pin.StdVec_RigidConstraintModel()
        for i in range(self.k):
            self.cms.append(pin.RigidConstraintModel(
                pin.ContactType.CONTACT_6D, model, self.tool_joints[i], self.tool_placements[i],
                self.ff, pin.SE3(np.asarray(grasp_poses[i], dtype=float)),
                pin.ReferenceFrame.LOCAL))
        self.cds = pin.StdVec_RigidConstraintData()
        for cm in self.cms:
            self.cds.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(1e-14, 1e-12, 50)

    @staticmethod
    def free_flyer_state(object_pose, object_twist):
        """Pinocchio's free-flyer (q (7,), v (6,)) from a pose (4, 4) and the world twist
        [ṗ_c; ω_c] of the centre of mass."""
        T = np.asarray(object_pose, dtype=float)
        R = T[:3, :3]
        qf = np.concatenate([T[:3, 3], pin.Quaternion(R).coeffs()])
        vf = np.concatenate([R.T @ object_twist[:3], R.T @ object_twist[3:]])
        return qf, vf

    def forward_dynamics(self, q, qd, tau, object_pose, object_twist):
        """(q̈ (N,), object acceleration [p̈_c; ω̇_c] (6,) world, [λ1, …, λk], [R_E1, …, R_Ek],
        closure residuals): λ_i = ``cds[i].contact_force`` (6,) as Pinocchio gives it, and
        R_Ei the tool frames' rotations."""
        qf, vf = self.free_flyer_state(object_pose, object_twist)
        qq = np.concatenate([q, qf])
        vv = np.concatenate([qd, vf])
        tt = np.concatenate([tau, np.zeros(6)])
        a = pin.constraintDynamics(self.model, self.data, qq, vv, tt, self.cms, self.cds,
                                   self.prox)
        a = np.array(a)
        R = np.asarray(object_pose)[:3, :3]
        vb, wb = vf[:3], vf[3:]
        af = a[self.n:]
        obj_acc = np.concatenate([R @ (af[:3] + np.cross(wb, vb)), R @ af[3:]])
        lambdas = [np.array(cd.contact_force.vector) for cd in self.cds]
        pin.forwardKinematics(self.model, self.data, qq)
        rotations = []
        residual = 0.0
        for i in range(self.k):
            oMc1 = self.data.oMi[self.tool_joints[i]] * self.tool_placements[i]
            oMc2 = self.data.oMi[self.ff] * self.cms[i].joint2_placement
            residual = max(residual, float(np.max(np.abs(oMc1.homogeneous - oMc2.homogeneous))))
            rotations.append(oMc1.rotation.copy())
        return a[:self.n], obj_acc, lambdas, rotations, residual


class PinDualArm(PinMultiArm):
    """:class:`PinMultiArm` of two arms."""

    def __init__(self, arm1: PinArm, arm2: PinArm, mass: float, inertia, grasp_poses):
        super().__init__([arm1, arm2], mass, inertia, grasp_poses)


def dual_arm_reference(setup) -> "PinDualArm":
    """The Pinocchio reference of a ``dualcase.setup(...)`` result: its two arms and its object
    (mass, inertia about the centre, grasp poses), one object for every dual-arm oracle test."""
    import dualcase

    c = setup.case
    refs = [PinArm(a.path.read_text(), a.tip_link, a.base_link, a.base_pose, a.tool_pose,
                   a.locked_dict, a.gravity) for a in c.arms]
    return PinDualArm(refs[0], refs[1], c.mass, dualcase.object_inertia(c), setup.obj.grasp_poses)
