"""The Python boundary under hostile use: concurrent calls on one object (RuntimeError, never a
PanicException), runs whose record would not fit (MemoryError naming rows and bytes) or whose
duration is absurd (ValueError), the `threads` cap and the reuse of pools (threads counted in
/proc/self/task), complex and object arrays (TypeError, for every array argument of a table of
callables checked against the stubs), zero or non-finite quaternions (ValueError), and results
that overflow (DynamicsError naming the quantity; batches: the row).

The calls that used to abort the interpreter (an 8 TB allocation, a hang) run in a
subprocess with a timeout."""

import ast
import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import chaindyn
import dualcase
import twopandas

HERE = Path(__file__).resolve().parent
STUBS = HERE.parents[1] / "python" / "chaindyn" / "_chaindyn.pyi"
N = 14


def run_isolated(code, timeout=120):
    """Run `code` in a fresh interpreter (this directory importable); returns its stdout.
    Fails the test on a crash (non-zero exit, e.g. an abort on an allocation) or a hang."""
    script = "import sys\nsys.path.insert(0, %r)\n" % str(HERE) + textwrap.dedent(code)
    try:
        p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the interpreter hung (> {timeout} s)")
    assert p.returncode == 0, f"the interpreter died (exit {p.returncode}):\n{p.stdout}\n{p.stderr}"
    return p.stdout


# --- concurrent use ---------------------------------------------------------------------

def _chain_sim():
    q0 = twopandas.q0()
    ctrl = chaindyn.DecoupledController(twopandas.system(), q0=q0)
    return chaindyn.Simulation(twopandas.system(), ctrl, dt=1e-3), q0


def _hammer(sim, calls, run):
    """Run `run()` in a thread and, while it runs, every call of `calls`; each must succeed or
    raise RuntimeError. Returns the number of RuntimeErrors seen (the run did overlap)."""
    done = threading.Event()
    failure = []

    def worker():
        try:
            run()
        except BaseException as e:  # noqa: BLE001 - recorded and re-raised below
            failure.append(e)
        finally:
            done.set()

    t = threading.Thread(target=worker)
    t.start()
    busy = 0
    deadline = time.monotonic() + 60
    while not done.is_set() and time.monotonic() < deadline:
        for name, call in calls:
            try:
                call()
            except RuntimeError:
                busy += 1
            except BaseException as e:  # a PanicException is a BaseException
                done.wait()
                t.join()
                raise AssertionError(f"{name} during a run raised {type(e).__name__}: {e}") from e
    t.join()
    assert not failure, failure
    return busy


def test_simulation_methods_during_a_run_raise_runtime_error():
    sim, q0 = _chain_sim()
    other, _ = _chain_sim()
    ctrl = chaindyn.DecoupledController(twopandas.system(), q0=q0)
    calls = [
        ("run_batch", lambda: sim.run_batch(q0[None, :], 0.001)),
        ("run", lambda: sim.run(0.001)),
        ("step", lambda: sim.step()),
        ("time", lambda: sim.time),
        ("q", lambda: sim.q),
        ("qd", lambda: sim.qd),
        ("record", lambda: sim.record),
        ("controller", lambda: sim.controller),
        ("set controller", lambda: setattr(sim, "controller", ctrl)),
        ("plant", lambda: sim.plant),
        ("dt", lambda: sim.dt),
        ("integrator", lambda: sim.integrator),
        ("repr", lambda: repr(sim)),
        ("run_simulations", lambda: chaindyn.run_simulations([sim, other], 0.001)),
    ]
    busy = _hammer(sim, calls, lambda: sim.run(3.0))
    assert busy > 0, "no call overlapped the run"


def test_contact_simulation_methods_during_a_run_raise_runtime_error():
    from test_contact_sim import task

    sim = task("fixed")
    names = [n for n in dir(sim) if not n.startswith("_") and n not in ("run", "step", "evaluate", "set_arm_state")]
    calls = [(n, (lambda n=n: getattr(sim, n))) for n in names]
    calls += [("run", lambda: sim.run(0.001)), ("evaluate", lambda: sim.evaluate()),
              ("run_simulations", lambda: chaindyn.run_simulations([sim], 0.001))]
    busy = _hammer(sim, calls, lambda: sim.run(0.5))
    assert busy > 0, "no call overlapped the run"


# --- run lengths --------------------------------------------------------------------------

def test_huge_runs_are_refused_before_they_start():
    out = run_isolated("""
        import numpy as np, chaindyn, twopandas
        from test_contact_sim import task
        q0 = twopandas.q0()
        def sim():
            return chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0))
        def show(label, f):
            try:
                f()
                print(label, "ran", sep="|")
            except (MemoryError, ValueError) as e:
                print(label, type(e).__name__, str(e), sep="|")
        show("chain 1e9", lambda: sim().run(1e9))
        show("chain 1e7", lambda: sim().run(1e7))
        show("chain 1e308", lambda: sim().run(1e308))
        show("chain inf", lambda: sim().run(float("inf")))
        show("chain nan", lambda: sim().run(float("nan")))
        show("chain -1", lambda: sim().run(-1.0))
        show("batch 1e9", lambda: sim().run_batch(np.stack([q0, q0]), 1e9))
        show("batch 1e308", lambda: sim().run_batch(np.stack([q0, q0]), 1e308))
        show("list 1e9", lambda: chaindyn.run_simulations([sim()], 1e9))
        show("list nan", lambda: chaindyn.run_simulations([sim()], float("nan")))
        show("contact 1e9", lambda: task("fixed").run(1e9))
        show("contact 1e308", lambda: task("fixed").run(1e308))
        show("contact nan", lambda: task("fixed").run(float("nan")))
        show("contact list 1e9", lambda: chaindyn.run_simulations([task("fixed")], 1e9))
        s = sim()
        try:
            s.run(1e9)
        except MemoryError:
            pass
        print("after", len(s.record), s.time, sep="|")
    """)
    got = {}
    for line in out.splitlines():
        label, _, rest = line.partition("|")
        got[label] = rest
    for label in ["chain 1e9", "chain 1e7", "batch 1e9", "list 1e9", "contact 1e9", "contact list 1e9"]:
        assert got[label].startswith("MemoryError|"), (label, got[label])
        assert "rows" in got[label] and "bytes" in got[label] and "record_every" in got[label], got[label]
    for label in ["chain 1e308", "chain inf", "chain nan", "chain -1", "batch 1e308", "list nan", "contact 1e308", "contact nan"]:
        assert got[label].startswith("ValueError|"), (label, got[label])
    assert "duration" in got["chain nan"] and "steps" in got["chain 1e308"]
    # A refused run leaves the simulation as it was (no step, no row).
    assert got["after"] == "0|0.0", got["after"]


def test_record_every_makes_a_long_run_fit():
    q0 = twopandas.q0()
    sim = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0),
                              dt=1e-3, record_every=100)
    rec = sim.run(0.5)
    assert len(rec) == 6   # the states after 0, 100, ..., 500 steps


# --- threads ------------------------------------------------------------------------------

def test_threads_are_capped():
    arm = twopandas.panda(0.0, 0.0)
    cap = 4 * os.cpu_count() if not hasattr(os, "sched_getaffinity") else 4 * len(os.sched_getaffinity(0))
    Q = np.zeros((2, 7))
    for bad in [0, -1]:
        with pytest.raises(ValueError, match=r"^threads: expected an integer ≥ 1 or None, got"):
            arm.rnea_batch(Q, Q, Q, threads=bad)
    for bad in [cap + 1, 5000, 10**6]:
        with pytest.raises(ValueError, match=rf"^threads: expected at most {cap} \(4 per available core\), got {bad}$"):
            arm.rnea_batch(Q, Q, Q, threads=bad)
    with pytest.raises(ValueError, match=rf"^threads: expected at most {cap} .*, got {10**30}$"):
        arm.rnea_batch(Q, Q, Q, threads=10**30)
    with pytest.raises(ValueError, match=r"^threads: expected an integer ≥ 1 or None, got -1000000000000000000000000000000$"):
        arm.rnea_batch(Q, Q, Q, threads=-10**30)
    with pytest.raises(TypeError, match=r"^threads: expected an integer or None, got float"):
        arm.rnea_batch(Q, Q, Q, threads=2.0)
    assert chaindyn.MAX_THREADS == cap
    arm.rnea_batch(Q, Q, Q, threads=cap)
    sim, q0 = _chain_sim()
    with pytest.raises(ValueError, match=f"at most {cap}"):
        sim.run_batch(q0[None, :], 0.001, threads=10**6)
    with pytest.raises(ValueError, match=f"at most {cap}"):
        chaindyn.run_simulations([sim], 0.001, threads=cap + 1)


def test_pools_are_shared_and_bounded():
    out = run_isolated("""
        import os, time, numpy as np, chaindyn, twopandas
        arm = twopandas.panda(0.0, 0.0)
        cap = min(4 * len(os.sched_getaffinity(0)), 16)  # bounded on many-core machines
        Q = np.zeros((64, 7))
        arm.rnea_batch(Q, Q, Q)  # the global pool
        def count():
            return len(os.listdir("/proc/self/task"))
        base = count()
        def settled(limit):
            t = time.monotonic() + 10
            while count() > limit and time.monotonic() < t:
                time.sleep(0.05)
            return count()
        # The same size again and again: one pool.
        for _ in range(20):
            arm.rnea_batch(Q, Q, Q, threads=3)
        print("same", settled(base + 3) - base)
        # Every size up to the cap, three times over: only the last few sizes are kept.
        for _ in range(3):
            for k in range(1, cap + 1):
                arm.rnea_batch(Q, Q, Q, threads=k)
        kept = sum(range(cap - 3, cap + 1))
        print("sweep", settled(base + kept) - base, kept)
    """)
    got = {line.split()[0]: list(map(int, line.split()[1:])) for line in out.splitlines()}
    assert got["same"][0] == 3, got
    extra, kept = got["sweep"]
    assert extra <= kept, got


# --- complex and object arrays --------------------------------------------------------------

def _stub_array_params():
    """{(owner, callable): [array parameters]} from the stubs (annotations _Vec, _Pose,
    npt.ArrayLike, Sequence[_Pose], Optional of those)."""
    tree = ast.parse(STUBS.read_text())
    marks = ("_Vec", "_Pose", "ArrayLike")
    out = {}

    def visit(fn, owner):
        params = [a.arg for a in fn.args.args + fn.args.kwonlyargs
                  if a.annotation is not None and any(m in ast.unparse(a.annotation) for m in marks)]
        if params:
            out[(owner, fn.name)] = params

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            visit(node, None)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    visit(item, node.name)
    return out


def _pose(p=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _table():
    """(owner, name, callable, {argument: valid value}) for every array argument of a set of
    entry points; the valid values make the call succeed (checked in the test)."""
    arm = twopandas.panda(0.0, 0.0)
    q, v = np.full(7, 0.1), np.full(7, 0.2)
    Q = np.tile(q, (3, 1))
    case = dualcase.setup("panda+panda")
    dual = case.system()
    dq = case.q0.copy()
    dqd = dual.project_velocity(dq, np.linspace(-1, 1, dual.dof))
    tau = np.linspace(-5, 5, dual.dof)
    phi = np.eye(6) * 2.0
    sc = np.eye(6)[:, :3]
    basis = chaindyn.ChangeOfBasis(phi, sc)
    free = chaindyn.Environment.free_body(1.0, np.zeros(3), np.eye(3) * 0.01)
    qe = np.array([0, 0, 0, 1.0, 0, 0, 0])
    ve = np.zeros(6)
    contact = chaindyn.Contact.face()
    t = []

    def add(owner, name, call, /, **args):
        t.append((owner, name, call, args))

    for m in ["fk", "jacobian", "mass_matrix", "gravity_torques", "potential_energy", "link_poses"]:
        add("Arm", m, getattr(arm, m), q=q)
    for m in ["jdot_qdot", "jdot_qdot_spatial", "nonlinear_effects", "op_space", "kinetic_energy"]:
        add("Arm", m, getattr(arm, m), q=q, qd=v)
    add("Arm", "link_pose", lambda q: arm.link_pose(q, "panda_hand"), q=q)
    add("Arm", "rnea", arm.rnea, q=q, qd=v, qdd=v)
    add("Arm", "forward_dynamics", arm.forward_dynamics, q=q, qd=v, tau=v)
    add("Arm", "rnea_derivatives", arm.rnea_derivatives, q=q, qd=v, qdd=v)
    add("Arm", "forward_dynamics_derivatives", arm.forward_dynamics_derivatives, q=q, qd=v, tau=v)
    add("Arm", "forward_dynamics_batch", arm.forward_dynamics_batch, q=Q, qd=Q, tau=Q)
    add("Arm", "rnea_batch", arm.rnea_batch, q=Q, qd=Q, qdd=Q)
    add("Arm", "mass_matrix_batch", arm.mass_matrix_batch, q=Q)
    add("Arm", "inverse_kinematics", arm.inverse_kinematics, target=arm.fk(q), q_seed=q)
    urdf = twopandas.PANDA_URDF
    for name, f, src in [("from_urdf", chaindyn.Arm.from_urdf, urdf), ("from_urdf_string", chaindyn.Arm.from_urdf_string, urdf.read_text())]:
        add("Arm", name, lambda base_pose, tool_pose, gravity, f=f, src=src: f(src, "panda_hand", locked=twopandas.LOCKED, base_pose=base_pose,
                                                                          tool_pose=tool_pose, gravity=gravity),
            base_pose=_pose(), tool_pose=_pose(), gravity=np.array([0.0, 0.0, -9.81]))
    add("DualArm", "terms", dual.terms, q=dq, qd=dqd)
    add("DualArm", "inertia_matrix", dual.inertia_matrix, q=dq, qd=dqd, d=np.array([1.0, 0.0]))
    add("DualArm", "forward_dynamics", dual.forward_dynamics, q=dq, qd=dqd, tau=tau)
    add("DualArm", "forward_dynamics_derivatives", dual.forward_dynamics_derivatives, q=dq, qd=dqd, tau=tau)
    add("DualArm", "forward_dynamics_batch", dual.forward_dynamics_batch, q=dq[None], qd=dqd[None], tau=tau[None])
    red = dual.reduction(dq, dqd)
    k = dual.chain_dof
    B = np.eye(dual.dof)[:k]
    add("DualArm", "reduction", lambda q, qd, B, B_dot_qd: dual.reduction(q, qd, B=B, B_dot_qd=B_dot_qd),
        q=dq, qd=dqd, B=B, B_dot_qd=np.zeros(k))
    add("DualArm", "reduced_forward_dynamics", lambda q, qd, tau: dual.reduced_forward_dynamics(q, qd, tau, red),
        q=dq, qd=dqd, tau=tau)
    add("DualArm", "reduced_forward_dynamics_derivatives", lambda q, qd, tau: dual.reduced_forward_dynamics_derivatives(q, qd, tau, red),
        q=dq, qd=dqd, tau=tau)
    add("DualArm", "closure_error", dual.closure_error, q=dq)
    add("DualArm", "project", dual.project, q=dq)
    add("DualArm", "joints_outside_limits", dual.joints_outside_limits, q=dq)
    add("DualArm", "project_velocity", dual.project_velocity, q=dq, qd=dqd)
    object_pose = case.arms[0].fk(dq[:case.arms[0].dof]) @ np.linalg.inv(case.obj.grasp_poses[0])
    add("DualArm", "grasp", dual.grasp, object_pose=object_pose, q_seed=dq)
    add("ChangeOfBasis", "__new__", chaindyn.ChangeOfBasis, Phi_r=phi, S_c=sc)
    add("ChangeOfBasis", "motion_coords", basis.motion_coords, a=np.ones(6))
    add("ChangeOfBasis", "force_coords", basis.force_coords, f=np.ones(6))
    add(None, "reciprocal_complement", chaindyn.reciprocal_complement, S_c=sc)
    add(None, "contact_force", chaindyn.contact_force, Phi_r=phi, b_r=np.zeros(6), f_r=np.ones(6), Phi_e=phi,
        b_e=np.zeros(6), S_c=sc, sdot_alpha=np.zeros(6))
    add(None, "contact_dynamics", chaindyn.contact_dynamics, Phi_r=phi, b_r=np.zeros(6), f_r=np.ones(6), Phi_e=phi,
        b_e=np.zeros(6), S_c=sc, sdot_alpha=np.zeros(6))
    add(None, "hybrid_force", chaindyn.hybrid_force, Phi_r=phi, b_r=np.zeros(6), S_c=sc, u_m=np.zeros(3),
        u_f=np.zeros(3))
    add("Environment", "fixed", chaindyn.Environment.fixed, pose=_pose())
    add("Environment", "free_body", chaindyn.Environment.free_body, mass=1.0, com=np.zeros(3), inertia=np.eye(3))
    add("Environment", "free_body_state", chaindyn.Environment.free_body_state, pose=_pose())
    add("Environment", "body_pose", free.body_pose, q=qe)
    add("Environment", "terms", free.terms, q=qe, v=ve, p=np.zeros(3))
    add("Environment", "derivative", free.derivative, q=qe, v=ve, p=np.zeros(3), fc=np.zeros(6))
    add("Contact", "geometry", contact.geometry, body_pose=_pose())
    add("Contact", "sdot_alpha", contact.sdot_alpha, body_pose=_pose(), v_r=np.zeros(6), v_e=np.zeros(6))
    add("Contact", "point", chaindyn.Contact.point, surface=_pose())
    add("Contact", "face", chaindyn.Contact.face, surface=_pose(), half_extents=np.array([0.1, 0.1]))
    add("Contact", "custom", chaindyn.Contact.custom, S_c=sc, T2=np.eye(6)[:, 3:], surface=_pose(), reference=_pose())
    add("Contact", "position_error", contact.position_error, body_pose=_pose(), tool_pose=_pose())
    add("Environment", "passive", lambda stiffness, rest, damping: chaindyn.Environment.passive(arm, stiffness, rest, damping),
        stiffness=np.ones(7), rest=q, damping=np.ones(7))
    add("Circle", "__new__", chaindyn.Circle, center=np.zeros(3), radius=0.1, period=1.0,
        axis=np.array([0.0, 0.0, 1.0]), u=np.array([1.0, 0.0, 0.0]))
    _more(add)
    return t


def _more(add):
    """The controllers, references, wrist, object and simulations."""
    import test_contact_sim as tcs
    import test_contact_wrist as tcw

    grasps = np.stack(twopandas.grasps())
    add("RigidObject", "__new__", chaindyn.RigidObject, mass=2.0, inertia=np.diag([0.02, 0.03, 0.03]), grasp_poses=grasps)
    add("RigidObject", "box", chaindyn.RigidObject.box, mass=2.0, size=np.array([0.2, 0.3, 0.15]), grasp_poses=grasps)
    add("RigidObject", "for_arms", chaindyn.RigidObject.for_arms, mass=2.0, inertia=np.diag([0.02, 0.03, 0.03]), grasp_poses=grasps)
    add("GraspContact", "patch", lambda size: chaindyn.GraspContact.patch(size, 0.5), size=np.array([0.04, 0.03]))
    add("GraspContact", "margin", chaindyn.GraspContact.patch((0.04, 0.03), 0.5).margin, w=np.array([0.1, -0.2, 10.0, 0.01, 0.02, 0.0]))
    add("PoseReference", "hold", chaindyn.PoseReference.hold, pose=_pose())
    add("PoseReference", "minimum_jerk", chaindyn.PoseReference.minimum_jerk, from_pose=_pose(), to_pose=_pose((0.1, 0, 0)),
        start=0.0, duration=1.0)
    add("PoseReference", "sinusoid", chaindyn.PoseReference.sinusoid, center=_pose(), amplitude=np.full(6, 0.01), frequency=1.0)
    add("WrenchReference", "constant", chaindyn.WrenchReference.constant, wrench=np.ones(6))
    add("WrenchReference", "step", chaindyn.WrenchReference.step, before=np.zeros(6), after=np.ones(6), at=1.0)
    add("WrenchReference", "squeeze", chaindyn.WrenchReference.squeeze, grasp1=grasps[0][:3, 3], grasp2=grasps[1][:3, 3],
        newtons=10.0)
    plant = twopandas.system()
    q0 = twopandas.q0()
    qd0 = np.zeros(N)
    ctrl = chaindyn.DecoupledController(plant, q0=q0)
    add("DecoupledController", "__new__", lambda q0, kp, kd, ki, eps: chaindyn.DecoupledController(plant, q0=q0, kp=kp, kd=kd, ki=ki, eps=eps),
        q0=q0, kp=np.full(6, 100.0), kd=np.full(6, 20.0), ki=np.full(6, 5.0), eps=np.zeros(6))
    add("DecoupledController", "tau_p", ctrl.tau_p, q=q0, qd=qd0)
    add("DecoupledController", "tau_s", ctrl.tau_s, q=q0, qd=qd0, tau1s=np.zeros(6), tau2s=np.zeros(N - 6))
    add("DecoupledController", "torque", lambda q, qd, f: ctrl.torque(q, qd, 0.0, f), q=q0, qd=qd0, f=np.zeros((2, 6)))
    add("Simulation", "__new__", lambda q0, qd0, damping: chaindyn.Simulation(plant, ctrl, q0=q0, qd0=qd0, damping=damping),
        q0=q0, qd0=qd0, damping=np.zeros(N))
    sim = chaindyn.Simulation(plant, ctrl)
    add("Simulation", "run_batch", lambda q0, qd0: sim.run_batch(q0, 0.001, qd0=qd0), q0=q0[None], qd0=qd0[None])
    add("Simulation", "step_derivatives", lambda tau, q, qd: sim.step_derivatives(tau, q=q, qd=qd), tau=np.zeros(N), q=sim.q,
        qd=qd0)
    add("Simulation", "controlled_step_derivatives", lambda q, qd: sim.controlled_step_derivatives(q=q, qd=qd), q=sim.q,
        qd=qd0)
    add("Simulation", "step_derivatives_batch", sim.step_derivatives_batch, tau=np.zeros((2, N)), q=np.stack([sim.q] * 2),
        qd=np.zeros((2, N)))
    add("TorqueReplay", "__new__", lambda tau, gains, states, eps_ref:
        chaindyn.TorqueReplay(tau, 1e-3, gains=gains, states=states, eps_ref=eps_ref),
        tau=np.zeros((3, N)), gains=np.zeros((3, N, 2 * N)), states=np.zeros((3, 2 * N)), eps_ref=np.zeros((3, 6)))
    w = tcw.wrist()
    flange, ee = _pose((0.5, 0.0, 0.3)), _pose((0.5, 0.0, 0.35))
    add("CompliantWrist", "__new__", lambda com, inertia, stiffness, damping, rest, gravity:
        chaindyn.CompliantWrist(0.3, com, inertia, stiffness, damping, rest=rest, gravity=gravity),
        com=np.zeros(3), inertia=np.eye(3) * 1e-3, stiffness=np.eye(6) * 100.0, damping=np.eye(6), rest=_pose((0, 0, 0.05)),
        gravity=np.array([0.0, 0.0, -9.81]))
    add("CompliantWrist", "terms", w.terms, pose=ee, twist=np.zeros(6))
    add("CompliantWrist", "wrench", w.wrench, flange=flange, flange_twist=np.zeros(6), ee=ee, ee_twist=np.zeros(6))
    add("CompliantWrist", "flange_target", w.flange_target, f_cmd=np.zeros(6), ee=ee)
    hc = chaindyn.HybridController(_pose((0.5, 0.0, 0.3)), [1.0, 0.0, 0.0], kp=10.0, kd=1.0)
    add("HybridController", "__new__", lambda trajectory, force, force_rate:
        chaindyn.HybridController(trajectory, force, kp=10.0, kd=1.0, force_rate=force_rate),
        trajectory=_pose((0.5, 0.0, 0.3)), force=np.array([1.0, 0.0, 0.0]), force_rate=np.zeros(3))
    add("HybridController", "measured_transmission", lambda measured_transmission: setattr(hc, "measured_transmission", measured_transmission),
        measured_transmission=np.zeros(6))
    add("HybridController", "update_integral", lambda f2c: hc.update_integral(0.0, 1e-3, f2c), f2c=np.zeros(3))
    sc = np.eye(6)[:, :3]
    add("HybridController", "control", lambda Phi_r, b_r, pose, twist, S_c, T2, contact_frame, v_e:
        hc.control(0.0, Phi_r, b_r, pose, twist, S_c, T2=T2, contact_frame=contact_frame, v_e=v_e),
        Phi_r=np.eye(6), b_r=np.zeros(6), pose=_pose((0.5, 0.0, 0.3)), twist=np.zeros(6), S_c=sc, T2=np.eye(6)[:, 3:],
        contact_frame=_pose(), v_e=np.zeros(6))
    arm = tcs.panda()
    circle = chaindyn.Circle(tcs.PLATE, 0.05, 4.0, rotation=tcs.TOOL_DOWN)
    X0, _, _ = circle.sample(0.0)
    cq0 = tcs.ik(arm, X0, tcs.SEED)
    env = chaindyn.Environment.fixed(tcs.homogeneous(p=tcs.PLATE))
    cctrl = chaindyn.HybridController(circle, [tcs.FORCE, 0.0, 0.0], kp=400.0, kd=40.0)
    add("ContactSimulation", "__new__", lambda q0, qd0, env_q0, env_v0, posture:
        chaindyn.ContactSimulation(arm, env, chaindyn.Contact.face(), cctrl, q0, qd0, env_q0=env_q0, env_v0=env_v0,
                                   posture=(posture, 20.0, 5.0)),
        q0=cq0, qd0=np.zeros(7), env_q0=np.zeros(0), env_v0=np.zeros(0), posture=cq0)
    csim = chaindyn.ContactSimulation(arm, env, chaindyn.Contact.face(), cctrl, cq0)
    add("ContactSimulation", "set_arm_state", csim.set_arm_state, q=cq0, qd=np.zeros(7))
    farm = tcw.panda_flange()
    rest_inv = np.linalg.inv(tcs.homogeneous(p=(0.0, 0.0, 0.05)))
    fq0 = tcs.ik(farm, X0 @ rest_inv, tcs.SEED)
    add("ContactSimulation", "with_wrist", lambda q0, ee_pose, qd0, ee_twist, flange_gains, env_q0, env_v0, posture:
        chaindyn.ContactSimulation.with_wrist(farm, w, env, chaindyn.Contact.face(), cctrl, q0, ee_pose, qd0=qd0,
                                              ee_twist=ee_twist, flange_gains=flange_gains, env_q0=env_q0, env_v0=env_v0,
                                              posture=(posture, 20.0, 5.0)),
        q0=fq0, ee_pose=X0, qd0=np.zeros(7), ee_twist=np.zeros(6), flange_gains=np.array([100.0, 20.0, 100.0, 20.0]),
        env_q0=np.zeros(0), env_v0=np.zeros(0), posture=fq0)


def _entries():
    return [pytest.param(i, id=f"{o or 'chaindyn'}.{n}") for i, (o, n, _, _) in enumerate(_table())]


@pytest.fixture(scope="module")
def table():
    return _table()


SETTERS = {("HybridController", "measured_transmission")}


def test_the_table_covers_the_stubs(table):
    stubs = _stub_array_params()
    covered = {(o, n) for o, n, _, _ in table}
    for (owner, name), params in stubs.items():
        if (owner, name) in covered:
            entry = next(e for e in table if (e[0], e[1]) == (owner, name))
            # A property setter's argument is named after the property.
            names = [name if (owner, name) in SETTERS else p for p in params]
            missing = [p for p in names if p not in entry[3] and p not in ("T2", "rotation", "gravity")]
            assert not missing, f"{owner}.{name}: array arguments {missing} not in the table"
    # Every callable of the stubs with an array argument is in the table.
    assert set(stubs) <= covered, sorted(set(stubs) - covered, key=str)


@pytest.mark.parametrize("i", _entries())
@pytest.mark.parametrize("bad", ["complex", "object", "complex list", "datetime"])
def test_complex_and_object_arrays_are_a_type_error(table, i, bad):
    owner, name, f, args = table[i]
    f(**args)  # the valid call succeeds
    for arg, value in args.items():
        if not isinstance(value, np.ndarray) or (bad == "complex list" and value.size == 0):
            continue  # an empty list is an empty array of floats
        if bad == "complex":
            wrong = value.astype(np.complex128) + 1e-3j
        elif bad == "object":
            wrong = value.astype(object)
        elif bad == "complex list":
            wrong = (value.astype(np.complex128) + 1e-3j).tolist()
        else:
            wrong = value.astype(np.int64).astype("datetime64[s]")
        # The message names the argument (or its item: f1, f2 of f).
        with pytest.raises(TypeError, match=rf"^{arg}(\b|\d|\[)"):
            f(**{**args, arg: wrong})


@pytest.mark.parametrize("dtype", [np.bool_, np.int32, np.int64, np.uint8, np.float32, np.float16])
def test_real_dtypes_still_convert(dtype):
    arm = twopandas.panda(0.0, 0.0)
    q = np.array([0, 1, 0, 1, 0, 1, 0])
    np.testing.assert_array_equal(arm.fk(q.astype(dtype)), arm.fk(q.astype(np.float64)))


# --- quaternions --------------------------------------------------------------------------

@pytest.mark.parametrize("quat", [(0, 0, 0, 0), (np.nan, 0, 0, 1), (np.inf, 0, 0, 0), (1e-9, 0, 0, 0)])
def test_bad_free_body_quaternion_is_a_value_error(quat):
    free = chaindyn.Environment.free_body(1.0, np.zeros(3), np.eye(3) * 0.01)
    q = np.array([0.0, 0.0, 0.0, *quat])
    ok = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0])  # any scale: normalised on use
    free.derivative(ok, np.zeros(6), np.zeros(3), np.zeros(6))
    for call in [lambda: free.derivative(q, np.zeros(6), np.zeros(3), np.zeros(6)),
                 lambda: free.terms(q, np.zeros(6), np.zeros(3)),
                 lambda: free.body_pose(q)]:
        with pytest.raises(ValueError, match=r"^q\b.*(quaternion|non-finite)"):
            call()


def test_bad_quaternion_in_a_contact_simulation_start_is_a_value_error():
    from test_contact_sim import task  # noqa: F401 - the same robot set-up
    import test_contact_sim as tcs

    arm = tcs.panda()
    free = chaindyn.Environment.free_body(1.0, np.zeros(3), np.eye(3) * 1e-2)
    ctrl = chaindyn.HybridController(_pose((0.5, 0.0, 0.3)), [1.0, 0.0, 0.0], kp=10.0, kd=1.0)
    with pytest.raises(ValueError, match="env_q0.*quaternion"):
        chaindyn.ContactSimulation(arm, free, chaindyn.Contact.face(), ctrl, np.zeros(7),
                                   env_q0=np.zeros(7), env_v0=np.zeros(6))


# --- results that overflow ------------------------------------------------------------------

def test_overflowing_results_are_a_dynamics_error_naming_the_quantity():
    arm = twopandas.panda(0.0, 0.0)
    q, big = np.zeros(7), np.full(7, 1e200)
    for call, what in [(lambda: arm.rnea(q, big, q), "tau"),
                       (lambda: arm.nonlinear_effects(q, big), "nonlinear_effects"),
                       (lambda: arm.forward_dynamics(q, big, q), "qdd"),
                       (lambda: arm.jdot_qdot(q, big), "jdot_qdot"),
                       (lambda: arm.kinetic_energy(q, big), "kinetic_energy"),
                       (lambda: arm.op_space(q, big), "b")]:
        with pytest.raises(chaindyn.DynamicsError, match=rf"^{what}: the result is not finite"):
            call()
    # The same inputs at a sane scale are fine.
    arm.rnea(q, np.full(7, 1.0), q)


def test_overflowing_closed_chain_results_are_a_dynamics_error():
    case = dualcase.setup("panda+panda")
    dual = case.system()
    q = case.q0.copy()
    big = np.full(dual.dof, 1e200)
    for call in [lambda: dual.forward_dynamics(q, big, np.zeros(dual.dof)), lambda: dual.terms(q, big),
                 lambda: dual.forward_dynamics_derivatives(q, big, np.zeros(dual.dof)),
                 lambda: dual.reduction(q, big)]:
        with pytest.raises(chaindyn.DynamicsError, match=r"the result is not finite"):
            call()


def test_overflowing_batch_rows_are_named():
    arm = twopandas.panda(0.0, 0.0)
    Q = np.zeros((4, 7))
    V = np.zeros((4, 7))
    V[2] = 1e200
    with pytest.raises(chaindyn.DynamicsError, match=r"^row 2: tau: the result is not finite") as e:
        arm.rnea_batch(Q, V, Q)
    assert e.value.row == 2
    with pytest.raises(chaindyn.DynamicsError, match=r"^row 2: qdd:"):
        arm.forward_dynamics_batch(Q, V, Q)


# --- integer arguments: bounded, and named however large -----------------------------------

from chaindyn.models import pose as _model_pose  # noqa: E402

IK_MAX_ITERATIONS = 10_000      # the core's MAX_IK_ITERATIONS
IK_MAX_RESTARTS = 100_000       # the core's MAX_IK_RESTARTS
PROJECTION_MAX = 10_000         # the core's MAX_PROJECTION_ITERATIONS


Q_PANDA = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])


def _reachable_target(arm):
    return arm.fk(Q_PANDA)


def _unreachable_target():
    return _model_pose([5.0, 0.0, 0.5], [0.0, 0.0, 0.0])


def _int_calls():
    """(label, argument name, lowest valid value, highest valid value, call(value))."""
    import test_contact_sim as tcs

    arm = twopandas.panda(0.0, 0.0)
    target = _reachable_target(arm)
    dual = twopandas.system()
    q0 = twopandas.q0()
    x0 = dual.terms(q0, np.zeros(N)).object_pose
    ctrl = chaindyn.DecoupledController(dual, q0=q0)
    carm = tcs.panda()
    circle = chaindyn.Circle(tcs.PLATE, 0.05, 4.0, rotation=tcs.TOOL_DOWN)
    X0, _, _ = circle.sample(0.0)
    cq0 = tcs.ik(carm, X0, tcs.SEED)
    env = chaindyn.Environment.fixed(tcs.homogeneous(p=tcs.PLATE))
    cctrl = chaindyn.HybridController(circle, [tcs.FORCE, 0.0, 0.0], kp=400.0, kd=40.0)
    return [
        ("ik max_iterations", "max_iterations", 1, IK_MAX_ITERATIONS, lambda v: arm.inverse_kinematics(target, Q_PANDA, max_iterations=v)),
        ("ik restarts", "restarts", 0, IK_MAX_RESTARTS, lambda v: arm.inverse_kinematics(target, Q_PANDA, restarts=v)),
        ("grasp max_iterations", "max_iterations", 1, IK_MAX_ITERATIONS, lambda v: dual.grasp(x0, q0, max_iterations=v)),
        ("grasp restarts", "restarts", 0, IK_MAX_RESTARTS, lambda v: dual.grasp(x0, q0, restarts=v)),
        ("project max_iterations", "max_iterations", 0, PROJECTION_MAX, lambda v: dual.project(q0, max_iterations=v)),
        ("simulation record_every", "record_every", 1, 10**12, lambda v: chaindyn.Simulation(dual, ctrl, record_every=v)),
        ("contact projection_iterations", "projection_iterations", 1, PROJECTION_MAX,
         lambda v: chaindyn.ContactSimulation(carm, env, chaindyn.Contact.face(), cctrl, cq0, projection_iterations=v)),
        ("zero torque dof", "dof", 1, 2000, lambda v: chaindyn.ZeroTorque(v)),
        ("custom contact unilateral", "unilateral", 0, 5, lambda v: chaindyn.Contact.custom(np.eye(6), unilateral=v)),
    ]


INT_CALLS = None


def int_calls():
    global INT_CALLS
    if INT_CALLS is None:
        INT_CALLS = _int_calls()
    return INT_CALLS


def _names_argument(e, name):
    return name in str(e) or any(name in n for n in getattr(e, "__notes__", []))


@pytest.mark.parametrize("i", range(9))
def test_integer_arguments_out_of_range_name_the_argument(i):
    label, name, lo, hi, call = int_calls()[i]
    for v in sorted({lo - 1, -1, hi + 1, 10**12 + 1, 2**63, 2**64, 2**200, -(2**64), -(2**200)}):
        if lo <= v <= hi:
            continue
        t = time.monotonic()
        with pytest.raises(ValueError) as e:
            call(v)
        assert time.monotonic() - t < 5.0, (label, v)
        msg = str(e.value)
        assert msg.startswith(f"{name}: expected an integer from {lo} to {hi}, got {v}") or (name in msg and str(hi) in msg), (label, v, msg)
    for bad in (1.5, "3", None if label != "custom contact unilateral" else 2.0):
        with pytest.raises(TypeError) as e:
            call(bad)
        assert _names_argument(e.value, name), (label, bad, str(e.value), getattr(e.value, "__notes__", None))
    # The bounds themselves are accepted (the calls converge at once, so even the largest
    # counts cost nothing).
    for v in (lo, hi):
        try:
            call(v)
        except chaindyn.ChaindynError:
            pass  # a valid count that the call itself cannot use (e.g. too few iterations)


def test_the_core_bounds_the_options_for_rust_callers_too():
    # The bindings' ranges are the core's: the largest count passes the core's own check.
    arm = twopandas.panda(0.0, 0.0)
    q = arm.inverse_kinematics(_reachable_target(arm), max_iterations=IK_MAX_ITERATIONS, restarts=IK_MAX_RESTARTS)
    assert q.shape == (7,)


@pytest.mark.parametrize("tol", [1e-300, np.inf, np.nan, 0.0, -1.0])
def test_ik_tolerances_are_checked_or_bounded(tol):
    arm = twopandas.panda(0.0, 0.0)
    t = time.monotonic()
    if not (np.isfinite(tol) and tol > 0):
        with pytest.raises(ValueError, match="tol"):
            arm.inverse_kinematics(_reachable_target(arm), tol=tol)
    else:
        # An unreachable tolerance: every run ends on its iteration cap or a stall.
        with pytest.raises(chaindyn.DynamicsError, match="inverse kinematics"):
            arm.inverse_kinematics(_reachable_target(arm), tol=tol, max_iterations=IK_MAX_ITERATIONS, restarts=200)
    assert time.monotonic() - t < 20.0


def test_a_contact_projection_that_cannot_converge_ends_quickly():
    import test_contact_sim as tcs

    carm = tcs.panda()
    circle = chaindyn.Circle(tcs.PLATE, 0.05, 4.0, rotation=tcs.TOOL_DOWN)
    X0, _, _ = circle.sample(0.0)
    cq0 = tcs.ik(carm, X0, tcs.SEED) + 0.01   # off the contact: the projection must work
    env = chaindyn.Environment.fixed(tcs.homogeneous(p=tcs.PLATE))
    cctrl = chaindyn.HybridController(circle, [tcs.FORCE, 0.0, 0.0], kp=400.0, kd=40.0)
    make = lambda **kw: chaindyn.ContactSimulation(carm, env, chaindyn.Contact.face(), cctrl, cq0, **kw)  # noqa: E731
    with pytest.raises(ValueError, match=f"projection_iterations: expected an integer from 1 to {PROJECTION_MAX}, got 1000000000000"):
        make(projection_tol=1e-300, projection_iterations=10**12)
    t = time.monotonic()
    try:
        make(projection_tol=1e-300, projection_iterations=PROJECTION_MAX)
    except chaindyn.ChaindynError as e:
        assert "projection" in str(e), str(e)
    elapsed = time.monotonic() - t
    print(f"contact projection of {PROJECTION_MAX} iterations: {elapsed:.3f} s")
    assert elapsed < 10.0
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="projection_tol"):
            make(projection_tol=bad)


# --- Ctrl-C during a long inverse kinematics ------------------------------------------------

CTRL_C = """
import sys, time
import chaindyn, twopandas
from chaindyn.models import pose
arm = twopandas.panda(0.0, 0.0)
dual = twopandas.system()
far = pose([5.0, 0.0, 0.5], [0.0, 0.0, 0.0])
call = {
    "ik": lambda: arm.inverse_kinematics(far, max_iterations=10000, restarts=100000),
    "grasp": lambda: dual.grasp(far, max_iterations=10000, restarts=100000),
}[sys.argv[1]]
name = {"ik": "inverse_kinematics", "grasp": "grasp"}[sys.argv[1]]


def entered(frame, event, arg):
    # The handshake: "ready" is printed as the extension's function is called (the profiler's
    # c_call event, right before it runs), so the signal cannot land before the call started.
    if event == "c_call" and getattr(arg, "__name__", None) == name:
        sys.setprofile(None)
        print("ready", flush=True)


start = time.monotonic()
try:
    sys.setprofile(entered)
    call()
    print("finished", time.monotonic() - start, flush=True)
except KeyboardInterrupt:
    print("interrupted", time.monotonic(), flush=True)
except chaindyn.DynamicsError:
    print("not found", time.monotonic() - start, flush=True)
"""


@pytest.mark.parametrize("label", ["ik", "grasp"])
def test_ctrl_c_stops_a_long_inverse_kinematics_within_a_second(label):
    # A real SIGINT from outside, 0.3 s after the call has started (the child says "ready" as
    # it enters it) into a search of 100,000 restarts (about 2 s): the call ends with
    # KeyboardInterrupt, and soon (CLOCK_MONOTONIC is shared by the processes).
    import signal

    script = "import sys\nsys.path.insert(0, %r)\n" % str(HERE) + CTRL_C
    p = subprocess.Popen([sys.executable, "-c", script, label], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(0.3)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    kind, _, value = out.strip().rpartition(" ")
    assert kind == "interrupted", (out, err)
    latency = float(value) - sent
    print(f"{label}: Ctrl-C honoured after {latency * 1e3:.1f} ms")
    assert 0.0 <= latency < 1.0, latency
