"""chaindyn: dynamics, simulation and control of robot arms that share a load or touch the world.

Conventions (docs/theory.md §1): 6-vectors are ordered [linear; angular]; Jacobians are
world-aligned at the frame origin (Pinocchio's LOCAL_WORLD_ALIGNED); J̇q̇ is the classical
acceleration bias unless a name says "spatial". Arrays are float64 numpy arrays; poses are
4×4 homogeneous matrices. Every example below runs as written (it is a doctest).

``help()`` on any class, method or function gives its full reference (shapes, units, errors:
the text of the type stubs, ``_chaindyn.pyi``); the user guide ``docs/guide.md`` goes through
each task with examples.

One arm, from a shipped model (``chaindyn.models``) or your own URDF (``Arm.from_urdf``):

>>> import numpy as np, chaindyn
>>> from chaindyn.models import pose
>>> arm = chaindyn.models.panda()            # tip panda_hand, fingers locked at 0.02 m
>>> q, qd = np.zeros(arm.dof), np.zeros(arm.dof)
>>> arm.mass_matrix(q).shape, arm.jacobian(q).shape
((7, 7), (6, 7))
>>> tau = arm.gravity_torques(q)             # holds the arm still
>>> bool(np.allclose(arm.forward_dynamics(q, qd, tau), 0.0, atol=1e-12))
True

Two arms holding one rigid object (a closed chain, docs/theory.md §2–§4): two Pandas 1.5 m
apart facing each other, a 2 kg box between their hands (tool z into the box, tool x up):

>>> tool = pose([0.0, 0.0, 0.1])            # the tool frame 10 cm beyond the hand
>>> arm1 = chaindyn.models.panda(base_pose=pose([0, -0.75, 0], [0, 0, np.pi / 2]), tool_pose=tool)
>>> arm2 = chaindyn.models.panda(base_pose=pose([0, 0.75, 0], [0, 0, -np.pi / 2]), tool_pose=tool)
>>> grasp1 = pose([0, -0.15, 0], [0, -np.pi / 2, -np.pi / 2])   # grasp frames in the box frame
>>> grasp2 = pose([0, 0.15, 0], [0, -np.pi / 2, np.pi / 2])
>>> a, b, c, m = 0.2, 0.3, 0.15, 2.0        # a solid box: size (m) and mass (kg)
>>> inertia = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
>>> box = chaindyn.RigidObject(m, inertia, [grasp1, grasp2])
>>> sys = chaindyn.DualArm(arm1, arm2, box, c1=0.5)          # equal load shares
>>> q_arm = [0.0004, -0.2458, -0.0003, -2.1496, 0.0005, 3.4747, 0.7849]
>>> q12 = sys.project(np.array(q_arm * 2))                   # close the chain
>>> q12.shape
(14,)
>>> r = sys.forward_dynamics(q12, np.zeros(14), np.zeros(14))  # no torque: it falls
>>> r.qdd.shape, r.eps.shape, r.f1.shape                     # q̈, internal wrench ε, wrenches
((14,), (6,), (6,))

Decoupled position / internal-force control (docs/theory.md §5) and simulation (§7): lift the
box 0.1 m in 1 s while squeezing it with 20 N:

>>> X0 = sys.terms(q12, np.zeros(14)).object_pose
>>> X1 = X0.copy(); X1[2, 3] += 0.1
>>> ctrl = chaindyn.DecoupledController(sys, "object", q0=q12,
...     pose=chaindyn.PoseReference.minimum_jerk(X0, X1, start=0.0, duration=1.0),
...     eps=chaindyn.WrenchReference.squeeze(grasp1[:3, 3], grasp2[:3, 3], 20.0))
>>> sim = chaindyn.Simulation(sys, ctrl, dt=1e-3)   # the simulation runs its own copy of ctrl
>>> rec = sim.run(1.5)                              # rec.t (K,), rec.q (K, 14), rec.eps (K, 6), ...
>>> lifted = rec.object_pose[-1][2, 3] - X0[2, 3]
>>> round(float(lifted), 3)
0.1

Batches for sweeps, in parallel over the cores with the GIL released (``threads=None``: all):

>>> Q = np.tile(q, (100, 1)); QD = np.zeros_like(Q)
>>> arm.forward_dynamics_batch(Q, QD, np.tile(tau, (100, 1))).shape    # also rnea_batch, mass_matrix_batch
(100, 7)
>>> runs = chaindyn.Simulation(sys, ctrl, dt=1e-3).run_batch(np.stack([q12, q12]), 0.1)
>>> runs["q"].shape                                 # (B, K + 1, 14) for K steps
(2, 101, 14)

Logs of the command-line simulator (``chaindyn simulate … --out run.mcap``), read back as
arrays (``chaindyn.read_log``), and plotted (``chaindyn plot run.mcap``, the ``plot`` extra):

>>> import pathlib, subprocess, sys as _sys, tempfile
>>> out = pathlib.Path(tempfile.mkdtemp()) / "run.mcap"
>>> from chaindyn.cli import run as chaindyn_cli
>>> chaindyn_cli(["simulate", "--out", str(out), "--quiet"])
0
>>> log = chaindyn.read_log(out)
>>> log["/internal_wrench"]["force"].shape          # (K + 1, 3): 4 s at 100 Hz and the final state
(401, 3)
"""

from ._chaindyn import (
    Arm,
    ChaindynError,
    ControllerDiagnostics,
    DecoupledController,
    DualArm,
    DualArmDynamics,
    DualArmReduction,
    DualArmTerms,
    DynamicsError,
    ModelError,
    GraspContact,
    PoseReference,
    RigidObject,
    Schedule,
    Simulation,
    SimulationError,
    SimulationRecord,
    WrenchReference,
    ZeroTorque,
    TorqueReplay,
    __version__,
    run_simulations,
    load_scenario,
    format_summary,
    record_schema,
    contact_record_schema,
    summary_schema,
    contact_summary_schema,
    MAX_RECORD_BYTES,
    MAX_RUN_STEPS,
    MAX_THREADS,
    GRASP_BINDINGS,
    SlipError,
    DropError,
)
from .log import Log, read_log
from .sweeps import sweep
from . import models

__all__ = [
    "Arm",
    "GraspContact",
    "RigidObject",
    "DualArm",
    "DualArmTerms",
    "DualArmDynamics",
    "DualArmReduction",
    "DecoupledController",
    "ControllerDiagnostics",
    "PoseReference",
    "WrenchReference",
    "Schedule",
    "ZeroTorque",
    "TorqueReplay",
    "Simulation",
    "SimulationRecord",
    "run_simulations",
    "load_scenario",
    "format_summary",
    "record_schema",
    "contact_record_schema",
    "summary_schema",
    "contact_summary_schema",
    "ChaindynError",
    "ModelError",
    "DynamicsError",
    "SimulationError",
    "Log",
    "read_log",
    "sweep",
    "models",
    "__version__",
    "MAX_RECORD_BYTES",
    "MAX_RUN_STEPS",
    "MAX_THREADS",
    "GRASP_BINDINGS",
    "SlipError",
    "DropError",
]

# Contact with an environment of unknown dynamics (docs/theory.md §6, Featherstone).
from ._chaindyn import (  # noqa: E402
    ChangeOfBasis,
    ContactSolution,
    reciprocal_complement,
    contact_dynamics,
    contact_force,
    hybrid_force,
    Contact,
    Environment,
    CompliantWrist,
    Circle,
    HybridController,
    ContactSimulation,
    ContactRecord,
    SeparationError,
    LimitError,
)

__all__ += [
    "ChangeOfBasis",
    "ContactSolution",
    "reciprocal_complement",
    "contact_dynamics",
    "contact_force",
    "hybrid_force",
    "Contact",
    "Environment",
    "CompliantWrist",
    "Circle",
    "HybridController",
    "ContactSimulation",
    "ContactRecord",
    "SeparationError",
    "LimitError",
]
