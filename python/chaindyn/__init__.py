"""chaindyn: rigid-body dynamics of robot arms loaded from URDF.

Conventions (docs/theory.md §1): 6-vectors are ordered [linear; angular]; Jacobians are
world-aligned at the frame origin (Pinocchio's LOCAL_WORLD_ALIGNED); J̇q̇ is the classical
acceleration bias unless a name says "spatial". Arrays are float64 numpy arrays; poses are
4×4 homogeneous matrices.

>>> arm = chaindyn.Arm.from_urdf("panda.urdf", "panda_hand",
...                              locked={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
>>> arm.mass_matrix(q)          # (7, 7)

Two arms holding one rigid object (a closed chain, docs/theory.md §2–§4):

>>> obj = chaindyn.RigidObject(2.0, np.diag([0.02, 0.03, 0.03]), [G1, G2])
>>> sys = chaindyn.DualArm(arm1, arm2, obj, c1=0.5)
>>> q = sys.project(q); qd = sys.project_velocity(q, qd)
>>> r = sys.forward_dynamics(q, qd, tau)   # r.qdd, r.eps, r.Y, r.f1, r.f2

Decoupled position / internal-force control (docs/theory.md §5) and simulation (§7):

>>> ctrl = chaindyn.DecoupledController(sys, "object", q0=q,
...     pose=chaindyn.PoseReference.minimum_jerk(X0, X1, start=0.0, duration=2.0),
...     eps=chaindyn.WrenchReference.squeeze(p1, p2, 20.0))
>>> sim = chaindyn.Simulation(sys, ctrl, dt=1e-3)   # the simulation runs its own copy of ctrl
>>> rec = sim.run(3.0)                              # rec.t (K,), rec.q (K, N12), rec.eps (K, 6), ...

Batches for sweeps, in parallel over the cores with the GIL released (``threads=None``: all):

>>> arm.forward_dynamics_batch(Q, QD, TAU)          # (B, n) each → q̈ (B, n); also rnea_batch, mass_matrix_batch
>>> sys.forward_dynamics_batch(Q, QD, TAU).qdd      # (B, N12); .eps, .Y, .f1, .f2 (B, 6)
>>> sim.run_batch(Q0, 3.0)["q"]                     # B copies of sim from Q0 (B, N12): (B, K, N12)
>>> chaindyn.run_simulations([sim_a, sim_b, contact_sim], 3.0)   # each as .run(3.0): its record

Logs of the command-line simulator (``chaindyn simulate … --out run.mcap``):

>>> log = chaindyn.read_log("run.mcap")
>>> log["/internal_wrench"]["force"]                # (K, 3)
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
    PoseReference,
    RigidObject,
    Schedule,
    Simulation,
    SimulationError,
    SimulationRecord,
    WrenchReference,
    ZeroTorque,
    __version__,
    run_simulations,
    MAX_RECORD_BYTES,
    MAX_RUN_STEPS,
    MAX_THREADS,
)
from .log import Log, read_log
from . import models

__all__ = [
    "Arm",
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
    "Simulation",
    "SimulationRecord",
    "run_simulations",
    "ChaindynError",
    "ModelError",
    "DynamicsError",
    "SimulationError",
    "Log",
    "read_log",
    "models",
    "__version__",
    "MAX_RECORD_BYTES",
    "MAX_RUN_STEPS",
    "MAX_THREADS",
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
]
