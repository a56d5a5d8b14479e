#!/usr/bin/env python3
"""Side-by-side comparison of chaindyn with Pinocchio, MuJoCo and dynibo.

    python benches/compare.py [--quick] [--json out.json] [--criterion] [--no-native]

Installs nothing: it uses the packages of the test venv (``bash scripts/test.sh`` creates
it; run this file with ``.venv/bin/python``). A peer that cannot be imported is skipped and
the table says why.

1. **Agreement.** The same models are built in every library — the shipped
   ``models/panda.urdf`` (fingers locked at 2 cm, tool frame 10 cm beyond the hand) and
   ``models/ur5.urdf`` (tool 10 cm beyond ``tool0``), both with g = 9.80665 m/s² (dynibo's
   fixed value), and the two-Panda box of ``tests/python/twopandas.py`` — and each pair is
   compared on a few random states: RNEA, CRBA (symmetrised), forward dynamics (each
   library's own method: chaindyn CRBA + Cholesky, Pinocchio ABA, MuJoCo ``mj_forward``),
   the tool Jacobian (world-aligned at the tool origin), ``J M⁻¹ Jᵀ`` at the tool, and the
   constrained forward dynamics of the closed chain (joint accelerations; also of three Pandas
   around one box, ``KArm``, against Pinocchio only), and the analytic
   derivatives of RNEA and of the forward dynamics (``[∂/∂q, ∂/∂q̇]``, against Pinocchio's
   ``computeRNEADerivatives`` / ``computeABADerivatives`` only). chaindyn must
   match Pinocchio to 1e-8 (relative, ‖a − b‖∞ / ‖b‖∞): otherwise the exit status is 1.
   MuJoCo and dynibo are reported only; MuJoCo's welds are soft, so its closed-chain
   accelerations are not the exact ones (see the comparison notes in docs/performance.md).
2. **Timing from Python**, interleaved in one process: in every round each library runs a
   batch of N calls of the operation (the order rotating from round to round), timed with
   ``time.perf_counter_ns``; one sample = batch time / N. Reported: min / median / max per
   call, and the ratio chaindyn / peer of the medians (< 1: chaindyn is faster).
3. **Native figures**: chaindyn's criterion medians from ``target/criterion/*/new/
   estimates.json`` (``--criterion`` runs ``cargo bench`` first; otherwise whatever the last
   run left, "not measured" when absent), and Pinocchio's C++ timed by ``benches/
   pin_native.cpp`` compiled against the headers and libraries of the ``pin`` wheel and
   ``cmeel-eigen`` (cached in ``target/compare/``; ``--quick`` uses the cached binary only).

Numpy/OpenBLAS: this file does not touch OPENBLAS_CORETYPE; the only BLAS work is the
Pinocchio ``J M⁻¹ Jᵀ`` products from Python (tiny matrices).
"""

from __future__ import annotations

import argparse
import datetime
import functools
import hashlib
import importlib.metadata
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "python"))

import chaindyn  # noqa: E402
import pinocchio as pin  # noqa: E402

import pinref  # noqa: E402  (Pinocchio references, shared with the tests)
import twopandas  # noqa: E402  (the two-Panda box scenario, shared with the tests)

try:
    import mujoco
    MUJOCO_SKIP = None
except Exception as exc:  # pragma: no cover - depends on the venv
    mujoco = None
    MUJOCO_SKIP = f"mujoco not importable ({type(exc).__name__}: {exc})"

try:
    import dynibo
    DYNIBO_SKIP = None
except Exception as exc:  # pragma: no cover - depends on the venv
    dynibo = None
    DYNIBO_SKIP = f"dynibo not importable ({type(exc).__name__}: {exc})"

TOL = 1e-8
G = 9.80665
GRAVITY = (0.0, 0.0, -G)
TOOL = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0.1], [0, 0, 0, 1.0]])
ARMS = {
    # name: (urdf, tip link, locked joints)
    "Panda": (ROOT / "models" / "panda.urdf", "panda_hand",
              {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}),
    "UR5": (ROOT / "models" / "ur5.urdf", "tool0", {}),
}
ARM_OPS = [
    ("rnea", "RNEA"),
    ("crba", "CRBA"),
    ("fd", "forward dynamics"),
    ("jacobian", "tool Jacobian"),
    ("jminvjt", "`J M⁻¹ Jᵀ` at the tool"),
    ("rnea_deriv", "RNEA derivatives"),
    ("fd_deriv", "forward-dynamics derivatives"),
]
DUAL_ROW = ("two Pandas + box", "cfd", "constrained forward dynamics")
DUAL_DERIV_ROW = ("two Pandas + box", "cfd_deriv", "constrained forward-dynamics derivatives")
K_ROW = ("three Pandas + box", "cfd", "constrained forward dynamics")
DERIV_OPS = ("rnea_deriv", "fd_deriv")
PEERS = ["pinocchio", "mujoco", "dynibo"]
PEER_TITLES = {"pinocchio": "Pinocchio", "mujoco": "MuJoCo", "dynibo": "dynibo"}
# criterion ids of the native chaindyn figures (benches/arm.rs, benches/closed_chain.rs)
CRITERION = {("Panda", "rnea"): "panda/rnea", ("Panda", "crba"): "panda/crba",
             ("Panda", "fd"): "panda/forward_dynamics", ("Panda", "jacobian"): "panda/jacobian",
             ("Panda", "jminvjt"): "panda/op_space",
             ("UR5", "rnea"): "ur5/rnea", ("UR5", "crba"): "ur5/crba",
             ("UR5", "fd"): "ur5/forward_dynamics", ("UR5", "jacobian"): "ur5/jacobian",
             ("UR5", "jminvjt"): "ur5/op_space",
             ("Panda", "rnea_deriv"): "panda/rnea_derivatives", ("Panda", "fd_deriv"): "panda/forward_dynamics_derivatives",
             ("UR5", "rnea_deriv"): "ur5/rnea_derivatives", ("UR5", "fd_deriv"): "ur5/forward_dynamics_derivatives",
             ("two Pandas + box", "cfd"): "two_pandas/forward_dynamics",
             ("two Pandas + box", "cfd_deriv"): "two_pandas/forward_dynamics_derivatives",
             ("three Pandas + box", "cfd"): "k_pandas/forward_dynamics_k3"}
PIN_NATIVE_OPS = {"rnea": "rnea", "crba": "crba", "fd": "aba", "jacobian": "jacobian",
                  "jminvjt": "jminvjt", "cfd": "constraint_dynamics", "cfd_deriv": "constraint_dynamics_derivatives",
                  "rnea_deriv": "rnea_derivatives", "fd_deriv": "aba_derivatives"}


def rel_err(a, b) -> float:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def sym(M):
    M = np.asarray(M)
    return np.triu(M) + np.triu(M, 1).T


# ----------------------------------------------------------------------------------------
# URDF helpers (dynibo and MuJoCo get the same arm: locked joints frozen as fixed joints,
# the tool frame as an extra link / site)
# ----------------------------------------------------------------------------------------

def rpy_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle(axis, angle):
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _floats(text, default):
    return [float(x) for x in text.split()] if text else list(default)


def origin_of(el):
    """4×4 transform of an URDF element's <origin> (identity when absent)."""
    T = np.eye(4)
    o = el.find("origin")
    if o is not None:
        T[:3, :3] = rpy_matrix(_floats(o.get("rpy"), (0, 0, 0)))
        T[:3, 3] = _floats(o.get("xyz"), (0, 0, 0))
    return T


def parse_urdf(path):
    root = ET.fromstring(Path(path).read_text())
    links = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            links[link.get("name")] = None
            continue
        m = float(inertial.find("mass").get("value"))
        i = inertial.find("inertia")
        I = np.array([[float(i.get("ixx", 0)), float(i.get("ixy", 0)), float(i.get("ixz", 0))],
                      [float(i.get("ixy", 0)), float(i.get("iyy", 0)), float(i.get("iyz", 0))],
                      [float(i.get("ixz", 0)), float(i.get("iyz", 0)), float(i.get("izz", 0))]])
        links[link.get("name")] = (m, origin_of(inertial), I)
    joints = []
    for j in root.findall("joint"):
        ax = j.find("axis")
        joints.append(dict(name=j.get("name"), type=j.get("type"), parent=j.find("parent").get("link"),
                           child=j.find("child").get("link"), origin=origin_of(j),
                           axis=np.array(_floats(ax.get("xyz") if ax is not None else None, (1, 0, 0)))))
    return root, links, joints


def frozen_origin(joint, value):
    """The origin of a locked joint with its motion at ``value`` folded in."""
    M = np.eye(4)
    if joint["type"] == "prismatic":
        M[:3, 3] = value * joint["axis"] / np.linalg.norm(joint["axis"])
    else:
        M[:3, :3] = axis_angle(joint["axis"], value)
    return joint["origin"] @ M


def xyz_rpy(T):
    R = T[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return " ".join(f"{x:.17g}" for x in T[:3, 3]), f"{roll:.17g} {pitch:.17g} {yaw:.17g}"


def urdf_for_dynibo(path, tip, locked, tool):
    """The URDF text with the locked joints made fixed (at their value) and a fixed
    ``chaindyn_tool`` link at ``tool`` in the tip link. Meshes are dropped."""
    root = ET.fromstring(Path(path).read_text())
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    _, _, joints = parse_urdf(path)
    by_name = {j["name"]: j for j in joints}
    for j in root.findall("joint"):
        if j.get("name") in locked:
            T = frozen_origin(by_name[j.get("name")], locked[j.get("name")])
            j.set("type", "fixed")
            for tag in ("origin", "axis", "limit", "dynamics", "mimic"):
                for el in j.findall(tag):
                    j.remove(el)
            xyz, rpy = xyz_rpy(T)
            ET.SubElement(j, "origin", xyz=xyz, rpy=rpy)
    ET.SubElement(root, "link", name="chaindyn_tool")
    tj = ET.SubElement(root, "joint", name="chaindyn_tool_joint", type="fixed")
    xyz, rpy = xyz_rpy(tool)
    ET.SubElement(tj, "origin", xyz=xyz, rpy=rpy)
    ET.SubElement(tj, "parent", link=tip)
    ET.SubElement(tj, "child", link="chaindyn_tool")
    return ET.tostring(root, encoding="unicode")


def quat_wxyz(R):
    q = pin.Quaternion(np.asarray(R, dtype=float)).coeffs()  # x, y, z, w
    return np.array([q[3], q[0], q[1], q[2]])


def _f(v):
    return " ".join(f"{x:.17g}" for x in np.ravel(v))


def mjcf_arm_bodies(path, tip, locked, tool, prefix, base_pose):
    """MJCF <body> text of one arm: one body per URDF link below the root, hinge/slide
    joints (unlimited, no damping, no armature) for the movable joints, no joint for
    fixed and locked ones; inertias rotated into the body frame (``fullinertia``); a site
    ``{prefix}tool`` at the tool frame of the tip link."""
    _, links, joints = parse_urdf(path)
    children = {}
    for j in joints:
        children.setdefault(j["parent"], []).append(j)
    child_links = {j["child"] for j in joints}
    (root_link,) = [name for name in links if name not in child_links]

    def inertial(name):
        spec = links.get(name)
        if spec is None or spec[0] <= 0.0:
            return ""
        m, T, I = spec
        R = T[:3, :3]
        Ib = R @ I @ R.T
        return (f'<inertial pos="{_f(T[:3, 3])}" mass="{m:.17g}" fullinertia="'
                f'{Ib[0, 0]:.17g} {Ib[1, 1]:.17g} {Ib[2, 2]:.17g} {Ib[0, 1]:.17g} {Ib[0, 2]:.17g} {Ib[1, 2]:.17g}"/>')

    def body(name, T, joint):
        out = [f'<body name="{prefix}{name}" pos="{_f(T[:3, 3])}" quat="{_f(quat_wxyz(T[:3, :3]))}">']
        if joint is not None:
            kind = {"revolute": "hinge", "continuous": "hinge", "prismatic": "slide"}[joint["type"]]
            out.append(f'<joint name="{prefix}{joint["name"]}" type="{kind}" axis="{_f(joint["axis"])}" '
                       f'limited="false" damping="0" armature="0" frictionloss="0"/>')
        out.append(inertial(name))
        if name == tip:
            out.append(f'<site name="{prefix}tool" pos="{_f(tool[:3, 3])}" quat="{_f(quat_wxyz(tool[:3, :3]))}"/>')
        for j in children.get(name, []):
            if j["type"] == "fixed":
                out.append(body(j["child"], j["origin"], None))
            elif j["name"] in locked:
                out.append(body(j["child"], frozen_origin(j, locked[j["name"]]), None))
            else:
                out.append(body(j["child"], j["origin"], j))
        out.append("</body>")
        return "\n".join(x for x in out if x)

    return body(root_link, base_pose, None)


MJCF_HEAD = f"""<mujoco model="chaindyn_compare">
  <compiler angle="radian" inertiafromgeom="false" fusestatic="false" autolimits="true"/>
  <option gravity="0 0 {-G:.17g}" integrator="Euler" timestep="0.001">
    <flag contact="disable" limit="disable" frictionloss="disable"/>
  </option>
  <worldbody>
"""


# ----------------------------------------------------------------------------------------
# The libraries, one object per (library, model); every method returns numpy arrays in
# chaindyn's conventions ([linear; angular], world-aligned at the tool origin)
# ----------------------------------------------------------------------------------------

class CdArm:
    def __init__(self, name):
        urdf, tip, locked = ARMS[name]
        self.arm = chaindyn.Arm.from_urdf(urdf, tip, locked=locked, tool_pose=TOOL, gravity=GRAVITY)
        self.n = self.arm.dof

    def rnea(self, q, qd, qdd):
        return self.arm.rnea(q, qd, qdd)

    def crba(self, q):
        return self.arm.mass_matrix(q)

    def fd(self, q, qd, tau):
        return self.arm.forward_dynamics(q, qd, tau)

    def jacobian(self, q):
        return self.arm.jacobian(q)

    def jminvjt(self, q, qd):
        return self.arm.op_space(q, qd)[0]

    def rnea_deriv(self, q, qd, qdd):
        return np.hstack(self.arm.rnea_derivatives(q, qd, qdd)[:2])  # [∂τ/∂q, ∂τ/∂q̇]

    def fd_deriv(self, q, qd, tau):
        return np.hstack(self.arm.forward_dynamics_derivatives(q, qd, tau)[:2])  # [∂q̈/∂q, ∂q̈/∂q̇]

    def timed(self, op, q, qd, x):
        a = self.arm
        return {"rnea": functools.partial(a.rnea, q, qd, x), "crba": functools.partial(a.mass_matrix, q),
                "fd": functools.partial(a.forward_dynamics, q, qd, x),
                "jacobian": functools.partial(a.jacobian, q),
                "jminvjt": functools.partial(a.op_space, q, qd),
                "rnea_deriv": functools.partial(a.rnea_derivatives, q, qd, x),
                "fd_deriv": functools.partial(a.forward_dynamics_derivatives, q, qd, x)}[op]


class PinArmLib:
    def __init__(self, name):
        urdf, tip, locked = ARMS[name]
        self.ref = pinref.PinArm(Path(urdf).read_text(), tip, locked=locked, tool_pose=TOOL, gravity=GRAVITY)
        self.model, self.data, self.fid = self.ref.model, self.ref.data, self.ref.tool_fid
        self.n = self.model.nv
        frame = self.model.frames[self.fid]
        self.ddata = self.model.createData()
        self.dcms = pin.StdVec_RigidConstraintModel()
        self.dcms.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, self.model, frame.parentJoint,
                                                  frame.placement, pin.ReferenceFrame.LOCAL))
        self.dcds = pin.StdVec_RigidConstraintData()
        self.dcds.append(self.dcms[0].createData())
        pin.initConstraintDynamics(self.model, self.ddata, self.dcms, self.dcds)

    def rnea(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, q, qd, qdd).copy()

    def crba(self, q):
        return sym(pin.crba(self.model, self.data, q))

    def fd(self, q, qd, tau):
        return pin.aba(self.model, self.data, q, qd, tau).copy()

    def jacobian(self, q):
        return np.array(pin.computeFrameJacobian(self.model, self.data, q, self.fid, pinref.LWA))

    def rnea_deriv(self, q, qd, qdd):
        return np.hstack([np.array(m) for m in pin.computeRNEADerivatives(self.model, self.data, q, qd, qdd)[:2]])

    def fd_deriv(self, q, qd, tau):
        return np.hstack([np.array(m) for m in pin.computeABADerivatives(self.model, self.data, q, qd, tau)[:2]])

    def delassus(self, q):
        """J M⁻¹ Jᵀ at the tool in the tool frame: Pinocchio's Delassus matrix of one
        CONTACT_6D constraint on the tool frame (exact for a single body)."""
        return pin.computeDelassusMatrix(self.model, self.ddata, q, self.dcms, self.dcds, 0.0)

    def jminvjt(self, q, qd=None):
        D = np.array(self.delassus(q))
        pin.framesForwardKinematics(self.model, self.data, q)
        R = self.data.oMf[self.fid].rotation
        X = np.zeros((6, 6))
        X[:3, :3] = R
        X[3:, 3:] = R
        return X @ D @ X.T

    def timed(self, op, q, qd, x):
        m, d = self.model, self.data
        return {"rnea": functools.partial(pin.rnea, m, d, q, qd, x), "crba": functools.partial(pin.crba, m, d, q),
                "fd": functools.partial(pin.aba, m, d, q, qd, x),
                "jacobian": functools.partial(pin.computeFrameJacobian, m, d, q, self.fid, pinref.LWA),
                "jminvjt": functools.partial(pin.computeDelassusMatrix, m, self.ddata, q,
                                             self.dcms, self.dcds, 0.0),
                "rnea_deriv": functools.partial(pin.computeRNEADerivatives, m, d, q, qd, x),
                "fd_deriv": functools.partial(pin.computeABADerivatives, m, d, q, qd, x)}[op]


class DyniboArm:
    def __init__(self, name):
        urdf, tip, locked = ARMS[name]
        self.tmp = tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False)
        self.tmp.write(urdf_for_dynibo(urdf, tip, locked, TOOL))
        self.tmp.close()
        self.robot = dynibo.Robot.from_urdf(self.tmp.name)
        os.unlink(self.tmp.name)
        self.n = self.robot.generalized_count
        self.tool = self.robot.link_id("chaindyn_tool")
        self.J = np.empty(6 * self.n)

    def rnea(self, q, qd, qdd):
        return self.robot.inverse_dynamics(q, qd, qdd)

    def crba(self, q):
        return self.robot.mass_matrix(q).reshape(self.n, self.n, order="F")

    def fd(self, q, qd, tau):
        return self.robot.forward_dynamics(q, qd, tau)

    def jacobian(self, q):
        J = self.robot.jacobian(q, self.tool).reshape(6, self.n, order="F")
        return np.vstack([J[3:], J[:3]])  # dynibo: [angular; linear]

    def timed(self, op, q, qd, x):
        r = self.robot
        return {"rnea": functools.partial(r.inverse_dynamics, q, qd, x),
                "crba": functools.partial(r.mass_matrix, q),
                "fd": functools.partial(r.forward_dynamics, q, qd, x),
                "jacobian": functools.partial(r.jacobian, q, self.tool)}.get(op)


class MjArm:
    def __init__(self, name):
        urdf, tip, locked = ARMS[name]
        xml = MJCF_HEAD + mjcf_arm_bodies(urdf, tip, locked, TOOL, "arm_", np.eye(4)) + "\n  </worldbody>\n</mujoco>\n"
        self.m = mujoco.MjModel.from_xml_string(xml)
        self.d = mujoco.MjData(self.m)
        self.n = self.m.nv
        self.site = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SITE, "arm_tool")
        self.out = np.zeros(self.n)
        self.M = np.zeros((self.n, self.n))
        self.jacp = np.zeros((3, self.n))
        self.jacr = np.zeros((3, self.n))
        self.X = np.zeros((6, self.n))
        self.Jrows = np.zeros((6, self.n))

    # Each method runs the smallest part of MuJoCo's pipeline that yields the quantity.
    def rnea(self, q, qd, qdd):
        m, d = self.m, self.d
        d.qpos[:] = q
        d.qvel[:] = qd
        d.qacc[:] = qdd
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 1, self.out)
        return self.out

    def crba(self, q):
        m, d = self.m, self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_makeM(m, d)
        mujoco.mj_fullM(m, d, self.M)
        return self.M

    def fd(self, q, qd, tau):
        m, d = self.m, self.d
        d.qpos[:] = q
        d.qvel[:] = qd
        d.qfrc_applied[:] = tau
        mujoco.mj_forward(m, d)
        return d.qacc

    def jacobian(self, q):
        m, d = self.m, self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, self.site)
        return np.vstack([self.jacp, self.jacr])

    def jac_only(self, q):
        m, d = self.m, self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, self.site)

    def jminvjt(self, q, qd=None):
        m, d = self.m, self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_makeM(m, d)
        mujoco.mj_factorM(m, d)
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, self.site)
        J = self.Jrows
        J[:3] = self.jacp
        J[3:] = self.jacr
        mujoco.mj_solveM(m, d, self.X, J)  # rows of X: M⁻¹ Jᵀ, transposed
        return J @ self.X.T

    def timed(self, op, q, qd, x):
        return {"rnea": functools.partial(self.rnea, q, qd, x), "crba": functools.partial(self.crba, q),
                "fd": functools.partial(self.fd, q, qd, x), "jacobian": functools.partial(self.jac_only, q),
                "jminvjt": functools.partial(self.jminvjt, q)}[op]


def _pin_arm_like_twopandas(base_y, yaw):
    return pinref.PinArm(twopandas.PANDA_URDF.read_text(), "panda_hand", locked=twopandas.LOCKED,
                         base_pose=twopandas.homogeneous(twopandas.rot_z(yaw), (0.0, base_y, 0.0)),
                         tool_pose=twopandas.homogeneous(p=(0.0, 0.0, 0.1)))


PIN_PROX_TIMED = pin.ProximalSettings(1e-12, 0.0, 1)


class Dual:
    """The two-Panda box in the three libraries (chaindyn's own scenario; g = 9.81)."""

    def __init__(self):
        self.cd = twopandas.system()
        obj = twopandas.box()
        self.pin = pinref.PinDualArm(_pin_arm_like_twopandas(-0.75, math.pi / 2),
                                     _pin_arm_like_twopandas(0.75, -math.pi / 2),
                                     obj.mass, obj.inertia, obj.grasp_poses)
        self.n = self.cd.dof
        self.mj = None
        if mujoco is not None:
            self._build_mujoco(obj)

    def _build_mujoco(self, obj):
        urdf, locked = twopandas.PANDA_URDF, twopandas.LOCKED
        tool = twopandas.homogeneous(p=(0.0, 0.0, 0.1))
        bodies = []
        for k, (y, yaw) in enumerate(((-0.75, math.pi / 2), (0.75, -math.pi / 2))):
            base = twopandas.homogeneous(twopandas.rot_z(yaw), (0.0, y, 0.0))
            bodies.append(mjcf_arm_bodies(urdf, "panda_hand", locked, tool, f"arm{k + 1}_", base))
        I = obj.inertia
        sites = "\n".join(f'<site name="grasp{k + 1}" pos="{_f(T[:3, 3])}" quat="{_f(quat_wxyz(T[:3, :3]))}"/>'
                          for k, T in enumerate(obj.grasp_poses))
        box = (f'<body name="box"><freejoint name="box"/>'
               f'<inertial pos="0 0 0" mass="{obj.mass:.17g}" fullinertia="{I[0, 0]:.17g} {I[1, 1]:.17g} '
               f'{I[2, 2]:.17g} {I[0, 1]:.17g} {I[0, 2]:.17g} {I[1, 2]:.17g}"/>\n{sites}</body>')
        xml = (MJCF_HEAD.replace(f"{-G:.17g}", "-9.81") + "\n".join(bodies) + "\n" + box +
               "\n  </worldbody>\n  <equality>\n"
               '    <weld site1="arm1_tool" site2="grasp1"/>\n    <weld site1="arm2_tool" site2="grasp2"/>\n'
               "  </equality>\n</mujoco>\n")
        self.mj = mujoco.MjModel.from_xml_string(xml)
        self.mjd = mujoco.MjData(self.mj)
        assert self.mj.nv == self.n + 6 and self.mj.nq == self.n + 7

    def state(self, rng, k):
        """A consistent state (closed chain, A* q̇ = 0) and torques; k = 0 is q0 at rest."""
        q0 = twopandas.q0()
        if k == 0:
            q, qd = q0.copy(), np.zeros(self.n)
        else:
            q = self.cd.project(q0 + rng.uniform(-0.15, 0.15, self.n), tol=1e-13)
            qd = self.cd.project_velocity(q, rng.uniform(-0.5, 0.5, self.n))
        tau = self.cd.terms(q, qd).C + rng.uniform(-5, 5, self.n)
        return q, qd, tau

    def object_state(self, q, qd):
        t = self.cd.terms(q, qd)
        return t.object_pose, t.object_twist

    def cd_fd(self, q, qd, tau):
        return self.cd.forward_dynamics(q, qd, tau).qdd

    def pin_args(self, q, qd, tau):
        pose, twist = self.object_state(q, qd)
        qf, vf = self.pin.free_flyer_state(pose, twist)
        return np.concatenate([q, qf]), np.concatenate([qd, vf]), np.concatenate([tau, np.zeros(6)])

    def pin_fd(self, q, qd, tau):
        pose, twist = self.object_state(q, qd)
        return self.pin.forward_dynamics(q, qd, tau, pose, twist)[0]

    def cd_fd_deriv(self, q, qd, tau):
        """∂q̈/∂τ (N12, N12): every τ direction keeps the state consistent, so it is the same
        in both formulations (docs/derivatives.md §7.1)."""
        return self.cd.forward_dynamics_derivatives(q, qd, tau)["dqdd_dtau"]

    def pin_fd_deriv(self, q, qd, tau, prox=None):
        """Pinocchio's ∂q̈/∂τ of the arms' joints (computeConstraintDynamicsDerivatives after
        constraintDynamics), N12 × N12."""
        p = self.pin
        qq, vv, tt = self.pin_args(q, qd, tau)
        prox = p.prox if prox is None else prox
        pin.constraintDynamics(p.model, p.data, qq, vv, tt, p.cms, p.cds, prox)
        ddq_dtau = np.array(pin.computeConstraintDynamicsDerivatives(p.model, p.data, p.cms, p.cds, prox)[2])
        return ddq_dtau[:self.n, :self.n]

    def mj_set(self, q, qd, tau):
        pose, twist = self.object_state(q, qd)
        R = pose[:3, :3]
        d = self.mjd
        d.qpos[:] = np.concatenate([q, pose[:3, 3], quat_wxyz(R)])
        d.qvel[:] = np.concatenate([qd, twist[:3], R.T @ twist[3:]])
        d.qfrc_applied[:] = np.concatenate([tau, np.zeros(6)])

    def mj_fd(self, q, qd, tau):
        self.mj_set(q, qd, tau)
        mujoco.mj_forward(self.mj, self.mjd)
        return self.mjd.qacc[:self.n].copy()

    def mj_fd_stiff(self, q, qd, tau):
        """mj_forward with the welds made nearly hard (impedance 0.99999, time constant
        2 µs at a 1 µs step): checks that the MuJoCo model is the same system, its
        accelerations then approaching the exact ones."""
        m = self.mj
        saved = m.eq_solimp.copy(), m.eq_solref.copy(), m.opt.timestep
        m.eq_solimp[:] = [0.99999, 0.99999, 0.001, 0.5, 2.0]
        m.eq_solref[:] = [2e-6, 1.0]
        m.opt.timestep = 1e-6
        try:
            return self.mj_fd(q, qd, tau)
        finally:
            m.eq_solimp[:], m.eq_solref[:], m.opt.timestep = saved

    def timed_deriv(self, lib, q, qd, tau):
        """The derivatives with the forward dynamics they need (chaindyn's call computes both)."""
        if lib == "chaindyn":
            return functools.partial(self.cd.forward_dynamics_derivatives, q, qd, tau)
        if lib == "pinocchio":
            p = self.pin
            qq, vv, tt = self.pin_args(q, qd, tau)

            def both():
                pin.constraintDynamics(p.model, p.data, qq, vv, tt, p.cms, p.cds, PIN_PROX_TIMED)
                return pin.computeConstraintDynamicsDerivatives(p.model, p.data, p.cms, p.cds, PIN_PROX_TIMED)
            return both
        return None

    def timed(self, lib, q, qd, tau):
        if lib == "chaindyn":
            return functools.partial(self.cd.forward_dynamics, q, qd, tau)
        if lib == "pinocchio":
            p = self.pin
            qq, vv, tt = self.pin_args(q, qd, tau)
            # Timed with Pinocchio's fastest exact setting: no proximal regularisation (μ = 0),
            # one iteration (the agreement check uses the tight settings of tests/python/pinref.py;
            # both agree to 1e-15).
            return functools.partial(pin.constraintDynamics, p.model, p.data, qq, vv, tt, p.cms, p.cds, PIN_PROX_TIMED)
        if lib == "mujoco" and self.mj is not None:
            self.mj_set(q, qd, tau)
            return functools.partial(mujoco.mj_forward, self.mj, self.mjd)
        return None


class KArm:
    """k Pandas on a circle of radius 0.55 m around one 2 kg box (0.2 × 0.3 × 0.15 m), facing the
    centre, equal shares: the case of benches/closed_chain.rs ``k_pandas/forward_dynamics_k{k}``
    (the same bases, joint angles, velocity and torques at its state), in chaindyn
    (``DualArm.from_arms``) and in Pinocchio (:class:`pinref.PinMultiArm`: the box a free-flyer
    body welded to each tool by a ``CONTACT_6D`` constraint). The box frame is arm 1's tool
    frame, each grasp where its tool is at the bench's joint angles. MuJoCo is not built
    for it."""

    Q_ARM = (0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785)

    def __init__(self, k):
        self.k = k
        tool = twopandas.homogeneous(p=(0.0, 0.0, 0.1))
        arms, refs, q_parts = [], [], []
        for i in range(k):
            a = 2.0 * math.pi * i / k
            base = twopandas.homogeneous(twopandas.rot_z(a + math.pi), (0.55 * math.cos(a), 0.55 * math.sin(a), 0.0))
            arms.append(chaindyn.Arm.from_urdf(twopandas.PANDA_URDF, "panda_hand", locked=twopandas.LOCKED,
                                               base_pose=base, tool_pose=tool, gravity=(0.0, 0.0, -9.81)))
            refs.append(pinref.PinArm(twopandas.PANDA_URDF.read_text(), "panda_hand", locked=twopandas.LOCKED,
                                      base_pose=base, tool_pose=tool))
            q_parts.append(np.array([x + 0.05 * math.sin(i * 7 + j) for j, x in enumerate(self.Q_ARM)]))
        tools = [arm.fk(q) for arm, q in zip(arms, q_parts)]
        self.grasps = [_inverse(tools[0]) @ t for t in tools]
        a, b, c = twopandas.SIZE
        m = twopandas.MASS
        inertia = np.diag([m / 12 * (b * b + c * c), m / 12 * (a * a + c * c), m / 12 * (a * a + b * b)])
        self.arms = arms
        self.cd = chaindyn.DualArm.from_arms(arms, chaindyn.RigidObject.for_arms(m, inertia, self.grasps),
                                             [1.0 / k] * k)
        self.pin = pinref.PinMultiArm(refs, m, inertia, self.grasps)
        self.n = self.cd.dof
        self.q0 = np.concatenate(q_parts)

    def state(self, rng, s):
        """s = 0: the bench's state (q̇ projected onto the closed chain); otherwise a random
        consistent state near it."""
        n = self.n
        if s == 0:
            q = self.q0.copy()
            qd = self.cd.project_velocity(q, 0.3 * np.sin(0.7 * np.arange(n)))
            tau = 5.0 * np.cos(1.3 * np.arange(n))
        else:
            q = self.cd.project(self.q0 + rng.uniform(-0.05, 0.05, n), tol=1e-13)
            qd = self.cd.project_velocity(q, rng.uniform(-0.5, 0.5, n))
            tau = rng.uniform(-10, 10, n)
        return q, qd, tau

    def object_state(self, q, qd):
        """The box's pose (carried by arm 1) and its twist [ṗ_c; ω_c] (world)."""
        n1 = self.arms[0].dof
        x1 = self.arms[0].fk(q[:n1])
        x_c = x1 @ _inverse(self.grasps[0])
        tw = self.arms[0].jacobian(q[:n1]) @ qd[:n1]
        v, w = tw[:3], tw[3:]
        return x_c, np.concatenate([v + np.cross(w, x_c[:3, 3] - x1[:3, 3]), w])

    def cd_fd(self, q, qd, tau):
        return self.cd.forward_dynamics(q, qd, tau).qdd

    def pin_args(self, q, qd, tau):
        qf, vf = self.pin.free_flyer_state(*self.object_state(q, qd))
        return np.concatenate([q, qf]), np.concatenate([qd, vf]), np.concatenate([tau, np.zeros(6)])

    def pin_fd(self, q, qd, tau):
        return self.pin.forward_dynamics(q, qd, tau, *self.object_state(q, qd))[0]

    def timed(self, lib, q, qd, tau):
        if lib == "chaindyn":
            return functools.partial(self.cd.forward_dynamics, q, qd, tau)
        p = self.pin
        qq, vv, tt = self.pin_args(q, qd, tau)
        return functools.partial(pin.constraintDynamics, p.model, p.data, qq, vv, tt, p.cms, p.cds, PIN_PROX_TIMED)


def _inverse(T):
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


# ----------------------------------------------------------------------------------------
# Agreement
# ----------------------------------------------------------------------------------------

def arm_states(cd, rng, count):
    lo, hi = cd.arm.joint_limits
    lo = np.where(np.isfinite(lo), lo, -math.pi)
    hi = np.where(np.isfinite(hi), hi, math.pi)
    out = []
    for _ in range(count):
        out.append((rng.uniform(lo, hi), rng.uniform(-1.5, 1.5, cd.n), rng.uniform(-3, 3, cd.n),
                    rng.uniform(-20, 20, cd.n)))
    return out


def check_arm(cd, peer, states, ops):
    worst = {}
    for q, qd, qdd, tau in states:
        for op in ops:
            if op == "rnea":
                a, b = cd.rnea(q, qd, qdd), peer.rnea(q, qd, qdd)
            elif op == "crba":
                a, b = cd.crba(q), peer.crba(q)
            elif op == "fd":
                a, b = cd.fd(q, qd, tau), peer.fd(q, qd, tau)
            elif op == "jacobian":
                a, b = cd.jacobian(q), peer.jacobian(q)
            elif op == "rnea_deriv":
                a, b = cd.rnea_deriv(q, qd, qdd), peer.rnea_deriv(q, qd, qdd)
            elif op == "fd_deriv":
                a, b = cd.fd_deriv(q, qd, tau), peer.fd_deriv(q, qd, tau)
            else:
                a, b = cd.jminvjt(q, qd), peer.jminvjt(q, qd)
            worst[op] = max(worst.get(op, 0.0), rel_err(a, b))
    return worst


# ----------------------------------------------------------------------------------------
# Timing
# ----------------------------------------------------------------------------------------

def calibrate(f, target_ns):
    """Batch size N so that one batch takes about target_ns."""
    n = 1
    while True:
        t0 = time.perf_counter_ns()
        for _ in range(n):
            f()
        dt = time.perf_counter_ns() - t0
        if dt >= target_ns / 4 or n >= 1 << 20:
            return max(1, int(n * target_ns / max(dt, 1)))
        n *= 4


def time_interleaved(funcs, samples, target_ns):
    """funcs: {lib: callable}. In each round every callable runs one batch (the order
    rotating); returns {lib: (min, median, max) ns per call, N}."""
    names = list(funcs)
    for f in funcs.values():  # warm-up
        for _ in range(50):
            f()
    batch = {k: calibrate(funcs[k], target_ns) for k in names}
    per_call = {k: [] for k in names}
    clock = time.perf_counter_ns
    for r in range(samples):
        order = names[r % len(names):] + names[:r % len(names)]
        for k in order:
            f, n = funcs[k], batch[k]
            rng = range(n)
            t0 = clock()
            for _ in rng:
                f()
            per_call[k].append((clock() - t0) / n)
    out = {}
    for k in names:
        s = np.array(per_call[k])
        out[k] = {"min_ns": float(s.min()), "median_ns": float(np.median(s)), "max_ns": float(s.max()),
                  "batch": batch[k], "samples": samples}
    return out


# ----------------------------------------------------------------------------------------
# Native figures
# ----------------------------------------------------------------------------------------

def criterion_medians(run: bool):
    if run:
        cmd = ["cargo", "bench", "-p", "chaindyn", "--bench", "arm", "--bench", "closed_chain", "--", "--noplot"]
        print("running:", " ".join(cmd), file=sys.stderr)
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=sys.stderr)
    out = {}
    base = ROOT / "target" / "criterion"
    for key, cid in CRITERION.items():
        p = base / cid / "new" / "estimates.json"
        if p.is_file():
            est = json.loads(p.read_text())
            out["/".join(key)] = {"median_ns": est["median"]["point_estimate"], "criterion_id": cid,
                                  "measured": datetime.datetime.fromtimestamp(p.stat().st_mtime).isoformat(timespec="minutes")}
    return out


def cmeel_prefix():
    for dist in ("libpinocchio", "pin"):
        try:
            files = importlib.metadata.files(dist) or []
        except importlib.metadata.PackageNotFoundError:
            continue
        for f in files:
            s = str(f).replace("\\", "/")
            if s.startswith("cmeel.prefix/include/pinocchio/"):
                return Path(f.locate()).resolve().parents[len(Path(s).parts) - 2]
    return None


PIN_CXXFLAGS = ["-std=c++17", "-O3", "-DNDEBUG", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
                "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-Wno-deprecated-declarations"]


def pin_native_binary(allow_compile: bool):
    """(path to the compiled benches/pin_native.cpp, None) or (None, reason)."""
    prefix = cmeel_prefix()
    if prefix is None:
        return None, "the pin wheel's cmeel.prefix/include/pinocchio was not found"
    if not (prefix / "include" / "eigen3" / "Eigen").is_dir():
        return None, "Eigen headers missing (pip package cmeel-eigen not installed in the venv)"
    cxx = shutil.which(os.environ.get("CXX", "g++")) or shutil.which("c++")
    if cxx is None:
        return None, "no C++ compiler (g++) on PATH"
    src = ROOT / "benches" / "pin_native.cpp"
    key = hashlib.sha256(src.read_bytes() + " ".join(PIN_CXXFLAGS).encode() + str(prefix).encode() +
                         pin.__version__.encode()).hexdigest()[:16]
    out = ROOT / "target" / "compare" / f"pin_native-{key}"
    if out.is_file():
        return out, None
    if not allow_compile:
        return None, "not compiled yet (--quick only uses a cached build; a full run compiles it, ~2-4 min)"
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cxx, *PIN_CXXFLAGS, f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}", str(src),
           "-o", str(out) + ".tmp", f"-L{prefix / 'lib'}", f"-Wl,-rpath,{prefix / 'lib'}", "-lboost_serialization"]
    print("compiling benches/pin_native.cpp (Pinocchio headers; takes minutes) ...", file=sys.stderr)
    t0 = time.time()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=25 * 60)
    except subprocess.TimeoutExpired:
        return None, "compiling benches/pin_native.cpp took over 25 min"
    if r.returncode != 0:
        err = [line for line in r.stderr.splitlines() if "error" in line][:3]
        return None, "compiling benches/pin_native.cpp failed: " + " | ".join(err)
    os.replace(str(out) + ".tmp", out)
    print(f"compiled in {time.time() - t0:.0f} s", file=sys.stderr)
    return out, None


def run_pin_native(binary, cases, samples, batch):
    """cases: list of ('arm', label, PinArmLib, q, qd, qdd, tau) / ('dual', label, Dual, q, qd, tau)."""
    with tempfile.TemporaryDirectory() as tmp:
        lines = [f"timing {samples} {batch}"]
        for c in cases:
            if c[0] == "arm":
                _, label, lib, q, qd, qdd, tau = c
                path = Path(tmp) / f"{label}.bin"
                lib.model.saveToBinary(str(path))
                lines.append(f"arm {label} {path} {lib.fid} {lib.n} {_f(q)} {_f(qd)} {_f(qdd)} {_f(tau)}")
            else:
                _, label, dual, q, qd, tau = c
                p = dual.pin
                path = Path(tmp) / f"{label}.bin"
                p.model.saveToBinary(str(path))
                qq, vv, tt = dual.pin_args(q, qd, tau)
                cons = []
                for cm in p.cms:
                    for joint, M in ((cm.joint1_id, cm.joint1_placement), (cm.joint2_id, cm.joint2_placement)):
                        cons.append(f"{joint} {_f(M.rotation)} {_f(M.translation)}")
                lines.append(f"dual {label} {path} {p.model.nq} {p.model.nv} {_f(qq)} {_f(vv)} {_f(tt)} "
                             f"{len(p.cms)} {' '.join(cons)}")
        case_file = Path(tmp) / "cases.txt"
        case_file.write_text("\n".join(lines) + "\n")
        r = subprocess.run([str(binary), str(case_file)], capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise RuntimeError(f"pin_native failed: {r.stderr.strip()[:500]}")
        return [json.loads(line) for line in r.stdout.splitlines() if line.strip()]


# ----------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------

def machine():
    cpu, cores = platform.processor() or "unknown", os.cpu_count()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    flags = ""
    try:
        text = Path("/proc/cpuinfo").read_text()
        fl = next((line for line in text.splitlines() if line.startswith("flags")), "")
        flags = "AVX-512" if "avx512f" in fl else ("AVX2" if "avx2" in fl else "")
    except OSError:
        pass
    return {"cpu": cpu, "cores": cores, "simd": flags, "python": platform.python_version(),
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds")}


def us(ns):
    if ns is None:
        return ""
    return f"{ns / 1000:.3g}" if ns < 10000 else f"{ns / 1000:.1f}"


def mmm(t):
    return f"{us(t['min_ns'])} / **{us(t['median_ns'])}** / {us(t['max_ns'])}"


def version(dist):
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="few iterations (the test suite's mode)")
    ap.add_argument("--json", type=Path, help="write every figure to this JSON file")
    ap.add_argument("--criterion", action="store_true", help="run cargo bench (arm, closed_chain) first")
    ap.add_argument("--no-native", action="store_true", help="skip the Pinocchio C++ column")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)

    info = machine()
    versions = {"chaindyn": version("chaindyn"), "pin": pin.__version__, "mujoco": version("mujoco"),
                "dynibo": version("dynibo"), "numpy": np.__version__}
    print(f"# chaindyn comparison — {info['date']}")
    print(f"machine: {info['cpu']}, {info['cores']} cores{', ' + info['simd'] if info['simd'] else ''}; "
          f"Python {info['python']}")
    print("versions: " + ", ".join(f"{k} {v}" for k, v in versions.items() if v) +
          ("" if not os.environ.get("OPENBLAS_CORETYPE") else f"; OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']} (left as set)"))
    skipped = {}
    if MUJOCO_SKIP:
        skipped["mujoco"] = MUJOCO_SKIP
    if DYNIBO_SKIP:
        skipped["dynibo"] = DYNIBO_SKIP

    rng = np.random.default_rng(args.seed)
    n_states = 3 if args.quick else 10
    samples = 15 if args.quick else 300
    target_ns = 200_000 if args.quick else 2_000_000

    # ---- models
    libs = {}
    for name in ARMS:
        libs[name] = {"chaindyn": CdArm(name), "pinocchio": PinArmLib(name)}
        if mujoco is not None:
            libs[name]["mujoco"] = MjArm(name)
        if dynibo is not None:
            libs[name]["dynibo"] = DyniboArm(name)
    dual = Dual()
    karm = KArm(3)

    # ---- agreement
    agreement = {}   # "Panda/rnea" -> {"pinocchio": err, ...}
    failures = []
    for name, ls in libs.items():
        cd = ls["chaindyn"]
        states = arm_states(cd, rng, n_states)
        for peer in PEERS:
            if peer not in ls:
                continue
            ops = [op for op, _ in ARM_OPS if hasattr(ls[peer], op)]
            for op, err in check_arm(cd, ls[peer], states, ops).items():
                agreement.setdefault(f"{name}/{op}", {})[peer] = err
    dstates = [dual.state(rng, k) for k in range(n_states)]
    for q, qd, tau in dstates:
        a = dual.cd_fd(q, qd, tau)
        e = agreement.setdefault("two Pandas + box/cfd", {})
        e["pinocchio"] = max(e.get("pinocchio", 0.0), rel_err(a, dual.pin_fd(q, qd, tau)))
        if dual.mj is not None:
            e["mujoco"] = max(e.get("mujoco", 0.0), rel_err(a, dual.mj_fd(q, qd, tau)))
            e["mujoco_stiff_welds"] = max(e.get("mujoco_stiff_welds", 0.0), rel_err(a, dual.mj_fd_stiff(q, qd, tau)))
        e = agreement.setdefault("two Pandas + box/cfd_deriv", {})
        e["pinocchio"] = max(e.get("pinocchio", 0.0), rel_err(dual.cd_fd_deriv(q, qd, tau), dual.pin_fd_deriv(q, qd, tau)))
    krng = np.random.default_rng(args.seed + 3)
    kstates = [karm.state(krng, s) for s in range(n_states)]
    kkey = f"{K_ROW[0]}/{K_ROW[1]}"
    for q, qd, tau in kstates:
        e = agreement.setdefault(kkey, {})
        e["pinocchio"] = max(e.get("pinocchio", 0.0), rel_err(karm.cd_fd(q, qd, tau), karm.pin_fd(q, qd, tau)))
    for key, errs in agreement.items():
        if not errs["pinocchio"] <= TOL:
            failures.append(f"{key}: chaindyn vs Pinocchio relative difference {errs['pinocchio']:.2e} > {TOL:g}")

    print(f"\n## Agreement (max relative difference ‖a − b‖∞/‖b‖∞ over {n_states} random states; "
          f"chaindyn vs Pinocchio must be ≤ {TOL:g})")
    print("| quantity | vs Pinocchio | vs MuJoCo | vs dynibo |\n| --- | --- | --- | --- |")
    for key, errs in agreement.items():
        cells = []
        for peer in PEERS:
            v = errs.get(peer)
            cell = "" if v is None else f"{v:.1e}"
            if peer == "mujoco" and key.endswith("cfd") and v is not None:
                cell += f" (default soft welds; {errs['mujoco_stiff_welds']:.1e} with the welds stiffened)"
            cells.append(cell or ("skipped" if peer in skipped else "n/a"))
        print(f"| {key} | " + " | ".join(cells) + " |")

    # ---- timing from Python
    rows = []  # (row key, label)
    timings = {}
    for name, ls in libs.items():
        q, qd, qdd, tau = arm_states(ls["chaindyn"], np.random.default_rng(args.seed + 1), 1)[0]
        for op, label in ARM_OPS:
            x = qdd if op in ("rnea", "rnea_deriv") else tau
            funcs = {}
            for lib, obj in ls.items():
                # The derivative rows are chaindyn's and Pinocchio's only.
                f = obj.timed(op, q, qd, x) if op not in DERIV_OPS or hasattr(obj, op) else None
                if f is not None:
                    funcs[lib] = f
            key = f"{name}/{op}"
            rows.append((key, f"{name} {label}"))
            timings[key] = time_interleaved(funcs, samples, target_ns)
        ls["timing_state"] = (q, qd, qdd, tau)
    dq, dqd, dtau = dual.state(np.random.default_rng(args.seed + 2), 1)
    funcs = {lib: dual.timed(lib, dq, dqd, dtau) for lib in ("chaindyn", "pinocchio", "mujoco")}
    funcs = {k: f for k, f in funcs.items() if f is not None}
    dkey = f"{DUAL_ROW[0]}/{DUAL_ROW[1]}"
    rows.append((dkey, f"{DUAL_ROW[0]}, {DUAL_ROW[2]}"))
    timings[dkey] = time_interleaved(funcs, samples, target_ns)
    funcs = {lib: dual.timed_deriv(lib, dq, dqd, dtau) for lib in ("chaindyn", "pinocchio")}
    dkey = f"{DUAL_DERIV_ROW[0]}/{DUAL_DERIV_ROW[1]}"
    rows.append((dkey, f"{DUAL_DERIV_ROW[0]}, {DUAL_DERIV_ROW[2]} (∂q̈, ∂λ / ∂q, ∂q̇, ∂τ)"))
    timings[dkey] = time_interleaved({k: f for k, f in funcs.items() if f is not None}, samples, target_ns)
    kq, kqd, ktau = kstates[0]
    rows.append((kkey, f"{K_ROW[0]}, {K_ROW[2]}"))
    timings[kkey] = time_interleaved({lib: karm.timed(lib, kq, kqd, ktau) for lib in ("chaindyn", "pinocchio")},
                                     samples, target_ns)
    # The harness's own cost: a no-op builtin call, and one with the three array arguments of the
    # Panda RNEA row forwarded through the same partial (slice() only stores its arguments).
    pq, pqd, pqdd, _ = libs["Panda"]["timing_state"]
    noops = time_interleaved({"noop": functools.partial(int), "noop3": functools.partial(slice, pq, pqd, pqdd)}, samples, target_ns)
    loop, loop3 = noops["noop"], noops["noop3"]

    # ---- native
    native = {"criterion": criterion_medians(args.criterion), "pinocchio": {}, "pinocchio_skip": None}
    if args.no_native:
        native["pinocchio_skip"] = "skipped (--no-native)"
    else:
        binary, why = pin_native_binary(allow_compile=not args.quick)
        if binary is None:
            native["pinocchio_skip"] = why
        else:
            cases = []
            for name, ls in libs.items():
                q, qd, qdd, tau = ls["timing_state"]
                cases.append(("arm", name, ls["pinocchio"], q, qd, qdd, tau))
            cases.append(("dual", "dual", dual, dq, dqd, dtau))
            cases.append(("dual", "karm3", karm, kq, kqd, ktau))
            try:
                res = run_pin_native(binary, cases, 10 if args.quick else 200, 200 if args.quick else 2000)
            except Exception as exc:  # a broken native run must not hide the Python figures
                native["pinocchio_skip"] = f"native run failed: {exc}"
                res = []
            inv = {v: k for k, v in PIN_NATIVE_OPS.items()}
            for r in res:
                name = {"dual": DUAL_ROW[0], "karm3": K_ROW[0]}.get(r["case"], r["case"])
                op = inv[r["op"]]
                # the C++ results must be Pinocchio's Python results (same model, same state)
                if r["case"] == "karm3" and op == "cfd_deriv":
                    continue  # pin_native times the derivatives of every chain; no such row here
                if r["case"] == "karm3":
                    ref = karm.pin_fd(kq, kqd, ktau)
                    chk = np.asarray(r["check"])[:karm.n]
                elif r["case"] == "dual" and op == "cfd_deriv":
                    ref = dual.pin_fd_deriv(dq, dqd, dtau, PIN_PROX_TIMED)
                    nv = dual.pin.model.nv
                    chk = np.asarray(r["check"]).reshape(nv, nv, order="F")[:dual.n, :dual.n]
                elif r["case"] == "dual":
                    ref = dual.pin_fd(dq, dqd, dtau)
                    chk = np.asarray(r["check"])[:dual.n]
                else:
                    p = libs[name]["pinocchio"]
                    q, qd, qdd, tau = libs[name]["timing_state"]
                    ref = {"rnea": lambda: p.rnea(q, qd, qdd), "crba": lambda: p.crba(q),
                           "fd": lambda: p.fd(q, qd, tau), "jacobian": lambda: p.jacobian(q),
                           "jminvjt": lambda: p.delassus(q), "rnea_deriv": lambda: p.rnea_deriv(q, qd, qdd),
                           "fd_deriv": lambda: p.fd_deriv(q, qd, tau)}[op]()
                    chk = np.asarray(r["check"]).reshape(np.shape(ref), order="F")
                r["check_rel_err_vs_python"] = rel_err(chk, ref)
                r.pop("check")
                native["pinocchio"][f"{name}/{op}"] = r
                if r["check_rel_err_vs_python"] > 1e-10:
                    failures.append(f"{name}/{op}: Pinocchio C++ result differs from Pinocchio Python "
                                    f"({r['check_rel_err_vs_python']:.1e})")

    # ---- the table
    print(f"\n## Timings, µs per call: min / **median** / max; ratio = chaindyn median / peer median "
          f"(< 1: chaindyn faster)")
    head = ["operation", "chaindyn (Python)", "Pinocchio (Python)", "ratio", "MuJoCo (Python)", "ratio",
            "dynibo (Python)", "ratio", "chaindyn native (criterion median)", "Pinocchio C++", "ratio"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    table_rows = {}
    for key, label in rows:
        t = timings[key]
        cd = t["chaindyn"]
        cells = [label, mmm(cd)]
        for peer in PEERS:
            if peer in t:
                cells += [mmm(t[peer]), f"{cd['median_ns'] / t[peer]['median_ns']:.2f}"]
            elif peer in skipped:
                cells += ["skipped", ""]
            else:
                cells += ["n/a", ""]
        crit = native["criterion"].get(key)
        cells.append(us(crit["median_ns"]) if crit else "not measured")
        pn = native["pinocchio"].get(key)
        if pn:
            cells += [mmm(pn), f"{crit['median_ns'] / pn['median_ns']:.2f}" if crit else ""]
        else:
            cells += ["not measured", ""]
        lines.append("| " + " | ".join(cells) + " |")
        table_rows[key] = cells
    table = "\n".join(lines)
    print(table)

    notes = [
        f"Python figures include the loop and call overhead of the harness (a no-op builtin call costs "
        f"{us(loop['median_ns'])} µs here); {samples} interleaved samples per library, batches of ~{target_ns / 1e6:g} ms.",
        "chaindyn `J M⁻¹ Jᵀ` is `Arm.op_space` (world axes; it also returns the bias b); Pinocchio's is "
        "computeDelassusMatrix of one CONTACT_6D constraint on the tool frame (tool axes: the rotation to world "
        "axes, done for the agreement check, is not timed); MuJoCo's mj_kinematics + mj_comPos + mj_makeM + "
        "mj_factorM + mj_jacSite + mj_solveM + one numpy product. Pinocchio's crba fills the upper triangle only.",
        "MuJoCo single-arm rows run the smallest pipeline for the quantity (RNEA: mj_kinematics, mj_comPos, "
        "mj_comVel, mj_rne; CRBA: + mj_makeM, mj_fullM; Jacobian: mj_jacSite; FD: mj_forward); closed chain: "
        "mj_forward with two welds (soft: its accelerations are not the exact ones, see the agreement table).",
        "Pinocchio constrained FD: constraintDynamics with ProximalSettings(1e-12, 0, 1) (μ = 0, one iteration: its fastest exact setting) and two CONTACT_6D "
        "constraints (exact); chaindyn: DualArm.forward_dynamics.",
        "Constrained forward-dynamics derivatives: Pinocchio's constraintDynamics then "
        "computeConstraintDynamicsDerivatives (the same settings; ∂q̈ and ∂λ with respect to q, v, τ of its "
        "N12 + 6 coordinates); chaindyn's DualArm.forward_dynamics_derivatives (the forward dynamics and ∂q̈, ∂ε, "
        "∂Y, ∂f1, ∂f2 with respect to q, q̇, τ of its N12; docs/derivatives.md §7). Agreement: ∂q̈/∂τ, which "
        "both formulations share (the other derivatives agree along the closed chain's tangent directions "
        "only: tests/python/test_dual_arm_derivatives_vs_pinocchio.py).",
        "Three Pandas + box: chaindyn's DualArm.from_arms (three arms, equal shares) against Pinocchio's "
        "constraintDynamics with three CONTACT_6D welds to the box as a free-flyer body, the same ProximalSettings; "
        "its native column is criterion's k_pandas/forward_dynamics_k3, the very case and state.",
        "dynibo has no closed chains and no operational-space call: those cells are n/a.",
        "Native columns are not interleaved with the Python runs: criterion medians come from the last "
        "`cargo bench` (its closed-chain bench has the bases 1.1 m apart instead of 1.5 m; same sizes); "
        "Pinocchio C++ is benches/pin_native.cpp, header-only instantiation, g++ -O3 (no -march=native, "
        "like the Rust build), on the very models and states of the Python rows.",
    ]
    crit = native["criterion"].get("Panda/rnea")
    if crit:
        above = timings['Panda/rnea']['chaindyn']['median_ns'] - crit['median_ns']
        notes.append(f"chaindyn Python call overhead, Panda RNEA: {us(above - loop3['median_ns'])} µs above the native time "
                     f"(Python median − criterion median − the harness calling a no-op builtin with the same three "
                     f"arguments, {us(loop3['median_ns'])} µs); {us(above)} µs with the harness included.")
    if native["pinocchio_skip"]:
        notes.append(f"Pinocchio C++ not measured: {native['pinocchio_skip']}.")
    if not native["criterion"]:
        notes.append("chaindyn native not measured: no target/criterion/*/new/estimates.json (run with --criterion).")
    for peer, why in skipped.items():
        notes.append(f"{PEER_TITLES[peer]} skipped: {why}.")
    print()
    for n in notes:
        print(f"- {n}")

    if args.json:
        args.json.write_text(json.dumps({
            "machine": info, "versions": versions, "quick": args.quick, "tolerance": TOL,
            "agreement": agreement, "failures": failures, "skipped": skipped,
            "rows": [k for k, _ in rows], "row_labels": dict(rows), "timings": timings,
            "native": native, "loop_overhead_ns": loop["median_ns"], "loop3_overhead_ns": loop3["median_ns"], "table": table, "notes": notes,
        }, indent=2))

    if failures:
        print("\nFAILED:", file=sys.stderr)
        for f in failures:
            print("  " + f, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
