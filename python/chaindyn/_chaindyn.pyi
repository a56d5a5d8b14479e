"""The compiled core of chaindyn, ``chaindyn._chaindyn`` (re-exported by ``chaindyn``).

n is ``Arm.dof``; for a ``DualArm``, N12 = N1 + N2 is ``DualArm.dof`` and k = N12 − 6 its
``chain_dof``. Every array argument accepts any float64-convertible array-like (lists,
tuples, bool, integer or float32 arrays); a wrong shape or length, or a non-finite entry, raises
``ValueError`` naming the argument (``"q: expected length 7, got 6"``); a complex, object,
datetime or structured array (or a list of complex numbers) raises ``TypeError`` naming the
argument (it is never cut to its real part); strings are parsed as numbers or refused with
``ValueError``. Results are fresh float64 numpy arrays; a
computed result that is not finite (finite inputs too large for double precision, e.g.
velocities of 1e200) raises ``DynamicsError`` naming the quantity
(``"tau: the result is not finite (inf at index 2); ..."``), in a batch prefixed ``"row b: "``
with the ``row`` attribute.

Concurrent use of one object from several threads (e.g. ``sim.run_batch`` while
``sim.run`` runs in another thread) raises ``RuntimeError``; no call raises
``PanicException``. A free body's quaternion that is zero or not finite is a ``ValueError``.

Batches (``*_batch``, ``Simulation.run_batch``, ``run_simulations``) take B states as (B, n)
arrays (any B ≥ 0, any layout or dtype; B rows alike in every argument) and return (B, ...)
arrays. They run over ``threads`` threads (``None``: rayon's global pool, one thread per
core; an integer from 1 to 4 × the available cores, else ``ValueError`` naming the cap: a
pool of that size, shared by every batch asking for it, the last four sizes kept) with the GIL
released, and each row is bit for bit the single-state call. A non-finite entry is a
``ValueError`` naming its row and column; a row that fails numerically raises the
single-state call's exception for the first failing row, its message prefixed ``"row b: "``
and its ``row`` attribute b.
"""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

# What the module exports: every class, function and constant below (pyo3 lists them in the
# runtime `__all__` in the order they are registered).
__all__ = [
    "ChaindynError",
    "ModelError",
    "DynamicsError",
    "SimulationError",
    "SeparationError",
    "LimitError",
    "SlipError",
    "DropError",
    "Arm",
    "GraspContact",
    "RigidObject",
    "DualArm",
    "DualArmTerms",
    "DualArmDynamics",
    "DualArmReduction",
    "PoseReference",
    "WrenchReference",
    "Schedule",
    "DecoupledController",
    "ControllerDiagnostics",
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
    "cli_main",
    "_ray_sweep_args",
    "_read_log",
    "_sweep",
    "_SweepPlan",
    "_SweepDir",
    "_read_results",
    "ChangeOfBasis",
    "ContactSolution",
    "Contact",
    "Environment",
    "CompliantWrist",
    "Circle",
    "HybridController",
    "ContactSimulation",
    "ContactRecord",
    "reciprocal_complement",
    "contact_dynamics",
    "contact_force",
    "hybrid_force",
    "shipped_urdf",
    "_defaults",
    "SHIPPED_ARMS",
    "SHIPPED_ENVIRONMENTS",
    "__version__",
    "GRASP_BINDINGS",
    "MAX_RECORD_BYTES",
    "MAX_RUN_STEPS",
    "MAX_THREADS",
]

__version__: str

GRASP_BINDINGS: List[str]
"""The names of the ``SimulationRecord.grasp_binding`` codes, in code order: "none" (a rigid
grasp), "slip", "tilt", "yaw", "separation"."""

MAX_RECORD_BYTES: int
"""The most a simulation's record may take (8 GiB): a run whose record would grow past it is
refused with MemoryError before it starts (use ``record_every`` or shorter runs)."""
MAX_RUN_STEPS: int
"""The most steps one run may take (10¹²); more is a ValueError."""
MAX_THREADS: int
"""The largest ``threads`` a batch accepts: 4 × the cores available to the process."""
SHIPPED_ARMS: List[str]
"""Names of the shipped arm descriptions (``chaindyn.models``)."""
SHIPPED_ENVIRONMENTS: List[str]
"""Names of the shipped environment descriptions (``chaindyn.models``)."""

def shipped_urdf(name: str) -> str:
    """URDF text of a shipped description (``"panda"``, ``"ur5"``, ``"spring_plate"``), embedded
    in the library; ``chaindyn.models`` builds arms from it. Raises ModelError for an unknown
    name."""

def _defaults() -> Dict[str, Dict[str, Any]]:
    """The core's defaults of the keyword arguments, by callable (``"Simulation"``,
    ``"DualArm.grasp"``, …) and keyword: the values the signatures take when a keyword is
    left out (and, under ``"force_policy"``, what ``set_force_policy`` takes for an absent
    figure)."""

_Vec = npt.ArrayLike
_Pose = npt.ArrayLike
_F64 = npt.NDArray[np.float64]

class ChaindynError(Exception):
    """Base class of every error raised by chaindyn."""

class ModelError(ChaindynError, ValueError):
    """A URDF or a model option that cannot be honoured: unreadable file, unknown link or
    joint, non-physical inertia (negative mass, inertia not positive semi-definite or
    breaking the triangle inequality), floating/planar joint in the chain, tip not below the
    base, a movable joint hanging from the chain that is not locked, a singular mass matrix
    (massless chain). The message names the offending element.

    Also every closed-chain input the core rejects: object mass not positive, object inertia
    asymmetric / not positive definite / breaking the triangle inequality, a grasp pose that
    is not a rigid transform, c1 outside [0, 1], arms under different gravity, a joint
    selection of the wrong size or with repeated / out-of-range indices, pseudovelocities B
    with T = [A*; B] singular."""

class DynamicsError(ChaindynError):
    """A numerical failure at a given state: a mass matrix that is not positive definite; for
    a ``DualArm``, a constraint matrix A* of rank < 6 (the message names the rank; both arms
    singular in a common direction), an ``[A*; G]`` of rank < 12 for the object-twist
    pseudovelocities (an arm singular), a matrix of the state that is not positive definite
    (D*, or the reduced Σᵀ D* Σ of an ill-conditioned B), or a projection onto the closed
    chain that does not converge (the message gives the closure error and the iterations); a
    result that is not finite (the message names the quantity, e.g.
    ``"qdd: the result is not finite ..."``).

    When inverse kinematics (``Arm.inverse_kinematics``, ``DualArm.grasp``) finds nothing, the
    exception has the attributes arm (str, the arm's name), position_error (m) and
    orientation_error (rad) of the best attempt, runs (int, the attempts made), best (the
    best q found) and arm_index (``DualArm.grasp``: 0 or 1; None for one arm). In a batch,
    the attribute row (int) names the failing row."""
    arm: str
    position_error: float
    orientation_error: float
    runs: int
    best: _F64
    arm_index: Optional[int]

_Threads = Optional[int]

class SimulationError(ChaindynError):
    """A simulation run that stopped (``Simulation.run`` / ``step``): the state became
    non-finite, the closure error before projection exceeded ``max_closure_error``, or a
    closed-chain computation failed on the way (A* lost rank, the projection did not
    converge; then ``__cause__`` is that DynamicsError). The message is the core's and names
    the time (``"simulation diverged at t = 0.0100 s: closure error 3.3e0 exceeds 1.0e-3"``).

    Attributes: record, everything recorded up to (and including) the failing step (a
    SimulationRecord from a closed-chain ``Simulation``, a ContactRecord from a
    ``ContactSimulation``); time (float, s), the time the core names; index (int), from
    ``Simulation.run_batch`` / ``run_simulations`` only, which run stopped (the message then
    starts with ``"run i: "``)."""

    record: Union["SimulationRecord", "ContactRecord"]
    time: float
    index: int

@final
class Arm:
    """A serial chain from a base link to a tip link of a URDF: revolute, continuous and
    prismatic joints; fixed and locked joints folded into their parent body; everything
    rigidly attached to a moving body (a hand, locked fingers) carried along.

    Holds the immutable model and its workspace; methods are not re-entrant.

    Pickles (multiprocessing, Ray, Dask) as the core's state of its model (joints, inertias,
    frames, poses, not the URDF text): the copy gives the same numbers bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    @classmethod
    def from_urdf(
        cls,
        path: Union[str, PathLike[str]],
        tip_link: str,
        base_link: Optional[str] = None,
        base_pose: Optional[_Pose] = None,
        tool_pose: Optional[_Pose] = None,
        locked: Optional[Mapping[str, float]] = None,
        gravity: Optional[_Vec] = None,
    ) -> "Arm":
        """Load an arm from a URDF file.

        path: the URDF file. tip_link: last link of the chain (carries the tool frame).
        base_link: first link (fixed in the world); default the URDF root.
        base_pose: (4, 4) pose of the base link in the world; default identity.
        tool_pose: (4, 4) pose of the tool frame in the tip link's frame; default identity.
        Both must be rigid transforms (orthonormal rotation, det +1 to 1e-9, last row
        0 0 0 1), else ValueError.
        locked: joint name -> value (rad or m) for joints held fixed, e.g. a Panda's fingers.
        gravity: (3,) in the world frame; default (0, 0, -9.81).

        Raises ModelError (a ValueError) when the URDF or the options cannot be honoured."""
    @classmethod
    def from_urdf_string(
        cls,
        xml: str,
        tip_link: str,
        base_link: Optional[str] = None,
        base_pose: Optional[_Pose] = None,
        tool_pose: Optional[_Pose] = None,
        locked: Optional[Mapping[str, float]] = None,
        gravity: Optional[_Vec] = None,
    ) -> "Arm":
        """Load an arm from URDF text; arguments as ``from_urdf``."""

    @property
    def dof(self) -> int:
        """Number of degrees of freedom n."""
    @property
    def joint_names(self) -> List[str]:
        """The n movable joints, base to tip (the order of q)."""
    @property
    def link_names(self) -> List[str]:
        """Every URDF link the arm carries (the keys of ``link_poses``)."""
    @property
    def joint_limits(self) -> Tuple[_F64, _F64]:
        """(lower (n,), upper (n,)) position limits; ±inf where the URDF gives none."""
    @property
    def base_link(self) -> str:
        """Name of the base link, the first link of the chain (fixed in the world)."""
    @property
    def tip_link(self) -> str:
        """Name of the tip link, the last link of the chain (it carries the tool frame)."""
    @property
    def base_pose(self) -> _F64:
        """(4, 4) pose of the base link in the world."""
    @property
    def tool_pose(self) -> _F64:
        """(4, 4) pose of the tool frame in the tip link's frame."""
    @property
    def gravity(self) -> _F64:
        """(3,) gravity in the world frame."""

    def fk(self, q: _Vec) -> _F64:
        """(4, 4) tool pose in the world. q: (n,)."""
    def link_poses(self, q: _Vec) -> Dict[str, _F64]:
        """World pose (4, 4) of every link the arm carries, by name. q: (n,)."""
    def link_pose(self, q: _Vec, name: str) -> _F64:
        """World pose (4, 4) of link ``name`` (ValueError if the arm does not carry it)."""
    def jacobian(self, q: _Vec) -> _F64:
        """(6, n) tool Jacobian, world-aligned at the tool origin: J q̇ = [ṗ; ω]."""
    def jdot_qdot(self, q: _Vec, qd: _Vec) -> _F64:
        """(6,) classical bias of the tool origin: [p̈; ω̇] = J q̈ + J̇q̇."""
    def jdot_qdot_spatial(self, q: _Vec, qd: _Vec) -> _F64:
        """Spatial acceleration bias (6,) at the tool origin, world-aligned: [p̈ − ω × ṗ; ω̇]
        for q̈ = 0 (docs/theory.md §6)."""
    def rnea(self, q: _Vec, qd: _Vec, qdd: _Vec) -> _F64:
        """(n,) inverse dynamics τ = D(q) q̈ + C(q, q̇)."""
    def mass_matrix(self, q: _Vec) -> _F64:
        """(n, n) joint-space mass matrix D(q), full and symmetric."""
    def nonlinear_effects(self, q: _Vec, qd: _Vec) -> _F64:
        """(n,) C(q, q̇) = RNEA(q, q̇, 0): Coriolis, centrifugal and gravity terms."""
    def gravity_torques(self, q: _Vec) -> _F64:
        """(n,) gravity torques RNEA(q, 0, 0)."""
    def forward_dynamics(self, q: _Vec, qd: _Vec, tau: _Vec) -> _F64:
        """(n,) q̈ = D⁻¹ (τ − C(q, q̇)). Raises DynamicsError if D is singular."""
    def forward_dynamics_batch(self, q: _Vec, qd: _Vec, tau: _Vec, threads: _Threads = None) -> _F64:
        """Forward dynamics of B states: q, qd, tau (B, n) → q̈ (B, n); row b is exactly
        ``forward_dynamics(q[b], qd[b], tau[b])``. Runs over ``threads`` threads (None: every
        core) with the GIL released. Raises ValueError for a bad shape or a non-finite entry
        (naming its row), DynamicsError naming the first row whose mass matrix is singular
        (message ``row b: ...``, attribute ``.row``), MemoryError (naming what and the bytes)
        if the copy of an input or the output cannot be allocated."""
    def rnea_batch(self, q: _Vec, qd: _Vec, qdd: _Vec, threads: _Threads = None) -> _F64:
        """Inverse dynamics of B states: q, qd, qdd (B, n) → τ (B, n); row b is exactly
        ``rnea(q[b], qd[b], qdd[b])``. Threads and errors as for ``forward_dynamics_batch``."""
    def mass_matrix_batch(self, q: _Vec, threads: _Threads = None) -> npt.NDArray[np.float64]:
        """Mass matrices of B configurations: q (B, n) → D (B, n, n), each full and symmetric;
        ``D[b]`` is exactly ``mass_matrix(q[b])``. Threads and errors as for
        ``forward_dynamics_batch``."""
    def rnea_derivatives(self, q: _Vec, qd: _Vec, qdd: _Vec) -> Tuple[_F64, _F64, _F64]:
        """Analytic derivatives of the inverse dynamics (docs/derivatives.md) as three (n, n)
        arrays ``(dtau_dq, dtau_dqd, M)``: ∂τ/∂q, ∂τ/∂q̇ and ∂τ/∂q̈ = D(q) (full), row i for τᵢ
        (Pinocchio's ``computeRNEADerivatives`` layout)."""
    def forward_dynamics_derivatives(self, q: _Vec, qd: _Vec, tau: _Vec) -> Tuple[_F64, _F64, _F64]:
        """Analytic derivatives of the forward dynamics q̈ = D⁻¹ (τ − C(q, q̇)) (docs/derivatives.md)
        as three (n, n) arrays ``(dqdd_dq, dqdd_dqd, Minv)``: ∂q̈/∂q, ∂q̈/∂q̇ and ∂q̈/∂τ = D⁻¹
        (full), row i for q̈ᵢ (Pinocchio's ``computeABADerivatives`` layout). Raises
        DynamicsError if D is singular."""
    def op_space(self, q: _Vec, qd: _Vec) -> Tuple[_F64, _F64]:
        """Operational space at the tool origin (docs/theory.md §6, spatial, world-aligned):
        Φ = J D⁻¹ Jᵀ (6, 6) and b = (J̇q̇)_spatial − J D⁻¹ C (6,), so that the tool's spatial
        acceleration under τ = C + Jᵀ f is Φ f + b. Raises DynamicsError if D is singular."""
    def kinetic_energy(self, q: _Vec, qd: _Vec) -> float:
        """Kinetic energy ½ q̇ᵀ D q̇ (float)."""
    def potential_energy(self, q: _Vec) -> float:
        """Potential energy −Σ mᵢ gᵀ cᵢ of the moving bodies (float), zero at the world origin."""
    def inverse_kinematics(
        self,
        target: _Pose,
        q_seed: Optional[_Vec] = None,
        *,
        tol: float = 1e-12,
        max_iterations: int = 100,
        restarts: int = 50,
    ) -> _F64:
        """Inverse kinematics: a joint configuration q (n,) within the joint limits whose tool
        frame is at `target`, a (4, 4) homogeneous world pose of the tool frame.

        The search is a Levenberg–Marquardt iteration on the pose error
        e = [p − p_target; log(R R_targetᵀ)] (m and rad; the rotation error by its log map),
        with the joint limits enforced by projection (continuous joints have none) and a pull
        towards the seed in the null space of a redundant arm (more than six joints). It
        starts from `q_seed` (n,) (default: the neutral configuration, 0 clamped into the
        limits; a seed outside the limits is clamped into them) and stops when
        ‖e‖ ≤ `tol`. A run that stalls or takes `max_iterations` iterations is followed by up to
        `restarts` runs from random configurations within the limits, drawn from a generator
        with a fixed seed (0x5EED0F1C20260001, the Rust crate's DEFAULT_IK_SEED), so that
        the same call always returns the same q. A converged run from the seed is returned at
        once; otherwise the nearer to the seed of the first two converged restarts. Revolute
        joints are finally moved by the multiple of 2π nearest the seed that keeps them within
        their limits.

        Raises DynamicsError when no run converges: the message names the arm (its base and
        tip links) and the best residual; attributes `arm` (str), `position_error` (m),
        `orientation_error` (rad), `runs` (int), `best` (the best configuration found, (n,),
        within the limits). ValueError for a target that is not a rigid transform, a seed of
        the wrong length or with a non-finite entry, tol ≤ 0 or not finite, max_iterations
        outside 1 to 10000 or restarts outside 0 to 100000 (the message names the argument,
        however large the value). Ctrl-C stops the search between two runs
        (KeyboardInterrupt)."""


# --- closed chain: two arms holding one rigid object (docs/theory.md §2–§4, §7) -----------------

@final
class GraspContact:
    """How a tool holds the object (docs/theory.md §9): the wrenches its grasp can transmit, as
    linear rows on the contact-frame wrench w = [f; τ] (6,), the one the tool exerts on the
    object at the contact origin in the contact frame (the grasp's tool frame, z into the
    object). Frozen; made by the static constructors, each figure > 0 and finite (else
    ValueError naming it)."""

    @staticmethod
    def rigid() -> "GraspContact":
        """A weld: any wrench (the default of every grasp); no rows, margin +inf."""
    @staticmethod
    def patch(size: _Vec, friction: float) -> "GraspContact":
        """A rectangular patch of side lengths ``size`` = (a, b) (m, along the contact frame's x
        and y; each at least 2e-6 and at most 1e12) with Coulomb friction ``friction`` (in
        [1e-3, 10]): sixteen rows (slip, tilt, yaw). ValueError names a figure beyond its
        bound."""
    @staticmethod
    def point(friction: float) -> "GraspContact":
        """A point contact with friction ``friction`` (in [1e-3, 10]), transmitting no moment."""
    @staticmethod
    def suction(friction: float, pull_off: float, moment: float, torsion: float) -> "GraspContact":
        """A suction cup: friction μ on the preload (in [1e-3, 10]), pull-off force (N), bending
        moment and torsion limits (N·m, each at least 1e-5), each > 0 and at most 1e12."""
    @property
    def kind(self) -> str:
        """"rigid", "patch", "point" or "suction"."""
    @property
    def figures(self) -> Dict[str, Union[float, Tuple[float, float]]]:
        """The model's figures by name: {} for a rigid grasp, {"size": (a, b), "friction": μ} for a
        patch, {"friction": μ} for a point, {"friction", "pull_off", "moment", "torsion"} for a
        cup."""
    def rows(self) -> Tuple[_F64, _F64]:
        """The rows as (A (m, 6), b (m,)): w is admissible when A w ≤ b (m = 0 for a rigid
        grasp, 16 for a patch, 10 for a point, 11 for a cup)."""
    def margin(self, w: _Vec) -> Tuple[float, str]:
        """(margin, binding) of the contact-frame wrench ``w`` (6,): the smallest normalised slack of
        the rows, in [-1, 1] (1 a pure push, 0 on the edge, below 0 outside; +inf for a rigid
        grasp), and what binds there ("slip", "tilt", "yaw", "separation"; "none" for a rigid
        grasp). A wrench that does not press has margin -1, binding "separation"."""

@final
class RigidObject:
    """A rigid object held by two arms. Frozen.

    mass: kg, > 0. inertia: (3, 3) rotational inertia about the centre of mass in the object
    frame (whose origin is the centre of mass): symmetric positive definite, principal
    moments satisfying the triangle inequality. grasp_poses: a sequence of two (4, 4) poses
    of the grasp frames in the object frame; arm i's tool frame coincides with grasp frame i.
    contacts: a sequence of two GraspContact, how each grasp holds the object (default: both
    rigid). The plant stays welded whatever they are; a simulation records each grasp's
    margin against its contact (``SimulationRecord.grasp_margin``).

    A wrong shape or a non-finite entry raises ValueError naming the argument
    (``inertia``, ``grasp_poses[1]``); a non-physical mass or inertia, or a grasp pose that
    is not a rigid transform, raises ModelError (a ValueError) with the core's message.

    Pickles to an object with the same numbers, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(cls, mass: float, inertia: npt.ArrayLike, grasp_poses: Sequence[_Pose], contacts: Optional[Sequence[GraspContact]] = None) -> "RigidObject": ...
    @staticmethod
    def for_arms(mass: float, inertia: npt.ArrayLike, grasp_poses: Sequence[_Pose], contacts: Optional[Sequence[GraspContact]] = None) -> "RigidObject":
        """An object held by k ≥ 2 arms: as the constructor, with ``grasp_poses`` a sequence of k
        (4, 4) poses (grasp i for arm i) and ``contacts`` one GraspContact per grasp (default:
        all rigid). Fewer than two poses, or a contact count other than k, raises ValueError."""
    @staticmethod
    def box(mass: float, size: _Vec, grasp_poses: Sequence[_Pose], contacts: Optional[Sequence[GraspContact]] = None) -> "RigidObject":
        """A solid box of uniform density: ``mass`` (kg, > 0) and side lengths ``size`` = (a, b, c)
        (m along the object frame's x, y, z, each > 0), centred on the object frame's origin,
        so that its inertia about the centre of mass is m/12 · diag(b² + c², a² + c², a² + b²).
        ``grasp_poses`` and ``contacts`` as for the constructor.

        A non-positive or non-finite mass or side, or a ``size`` that is not three numbers,
        raises ValueError naming the argument (``mass``, ``size``, ``grasp_poses[0]``)."""
    @property
    def contacts(self) -> List[GraspContact]:
        """How each grasp holds the object: [GraspContact, GraspContact]."""
    @property
    def mass(self) -> float:
        """Mass (kg)."""
    @property
    def inertia(self) -> _F64:
        """(3, 3) about the centre of mass, object frame."""
    @property
    def grasp_poses(self) -> List[_F64]:
        """The two (4, 4) grasp poses in the object frame."""

@final
class DualArmTerms:
    """The closed-chain terms at a state (``DualArm.terms``). Frozen; world coordinates,
    6-vectors [linear; angular], object quantities about its centre of mass. Pickles, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    D_star: _F64
    """(N12, N12) eq. (8) with d = c: diag(D1, D2) + Gᵀ Λ G, symmetric positive definite."""
    A_star: _F64
    """(6, N12) eq. (3): [−J'1, J'2]."""
    C: _F64
    """(N12,) [C1; C2], Cᵢ = RNEA(qᵢ, q̇ᵢ, 0)."""
    H_A: _F64
    """(N12,) eq. (10): Gᵀ h_c."""
    H_B_qd: _F64
    """(N12,) eq. (11): Gᵀ Λ (c1 β1 + c2 β2)."""
    A_star_dot_qd: _F64
    """(6,) Ȧ* q̇ = β2 − β1."""
    G: _F64
    """(6, N12) [c1 J'1, c2 J'2]."""
    Lambda: _F64
    """(6, 6) diag(m I, K_c), K_c in world coordinates."""
    object_pose: _F64
    """(4, 4) object (centre-of-mass frame) pose, carried by arm 1."""
    object_twist: _F64
    """(6,) [ṗ_c; ω_c] = J'1 q̇1."""
    L: List[_F64]
    """[L1, L2], each (6, 6): Lᵢ = [[I, 0], [S(rᵢ), I]]."""
    J_prime: List[_F64]
    """[J'1 (6, N1), J'2 (6, N2)]: object Jacobian through arm i, Lᵢ⁻ᵀ Jᵢ."""
    beta: List[_F64]
    """[β1, β2], each (6,): βᵢ = J̇'ᵢ q̇ᵢ, so v̇_c = J'ᵢ q̈ᵢ + βᵢ."""
    r: List[_F64]
    """[r1, r2], each (3,): rᵢ = p_Eᵢ − p_c."""
    h_c: _F64
    """(6,) [−m g; ω_c × K_c ω_c]."""

@final
class DualArmDynamics:
    """Closed-chain forward dynamics at a state (``DualArm.forward_dynamics``). Frozen. From
    ``DualArm.forward_dynamics_batch``, of B states: every array below has a leading batch
    axis (qdd (B, N12), the wrenches (B, 6)). Pickles, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    qdd: _F64
    """(N12,) joint accelerations."""
    eps: _F64
    """(6,) internal wrench ε at the centre of mass: ε = L2 f2 − c2 Y. With k arms
    (``DualArm.from_arms``), (6(k − 1),): block j − 2 is ε_j = L_j f_j − c_j Y."""
    Y: _F64
    """(6,) object wrench Λ v̇_c + h_c = L1 f1 + L2 f2."""
    f1: _F64
    """(6,) wrench arm 1's tool exerts on the object, at the tool origin, world
    coordinates [force; torque]: f1 = L1⁻¹ (c1 Y − ε)."""
    f2: _F64
    """Wrench (6,) arm 2's tool exerts on the object at its origin, world coordinates."""
    f: _F64
    """(k, 6) every arm's tool wrench on the object (rows f1, f2, …; (B, 2, 6) from
    ``forward_dynamics_batch``)."""

@final
class DualArmReduction:
    """A choice of pseudovelocities ν = B q̇ evaluated at a state (``DualArm.reduction``),
    docs/theory.md §4. Frozen. Pass it to ``DualArm.reduced_forward_dynamics``. Pickles, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    Pi: _F64
    """(N12, 6) Π: first 6 columns of T⁻¹."""
    Sigma: _F64
    """(N12, k) Σ: last k columns of T⁻¹; q̇ = Σ ν on the closed chain."""
    B: _F64
    """(k, N12)."""
    B_dot_qd: _F64
    """(k,) Ḃ q̇."""
    nu: _F64
    """(k,) ν = B q̇."""
    T: _F64
    """(N12, N12) [A*; B]."""
    kind: str
    """"joints", "object" or "given"."""
    selection: List[int]
    """The joints B selects: the k independent joints ("joints"), the N12 − 12 redundancy
    joints R ("object"), [] ("given")."""

@final
class DualArm:
    """Two arms rigidly holding one rigid object (Unseren's closed chain, docs/theory.md §2–§4):
    q = [q1; q2] (N12,), load distribution c1 ∈ [0, 1], c2 = 1 − c1. Holds copies of both
    arms' models and of the object; methods are not re-entrant.

    Array arguments are checked as for ``Arm`` (ValueError naming the argument). Errors of
    the core: ModelError (a ValueError) for a bad description or input (c1 outside [0, 1],
    arms with different gravity, a B that does not complement A*), DynamicsError at a state
    where A* has rank < 6 (message names the rank), an arm's mass matrix is singular, or the
    projection does not converge.

    arm1, arm2: their tool frames are the object's grasp frames 1 and 2 (both arms
    must have the same gravity). Raises ModelError if c1 is outside [0, 1].

    Pickles with both arms (as ``Arm`` pickles), the object and c1: the copy computes the
    same numbers, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(cls, arm1: Arm, arm2: Arm, obj: RigidObject, c1: float = 0.5) -> "DualArm": ...
    @staticmethod
    def from_arms(arms: Sequence[Arm], obj: RigidObject, c: Optional[Sequence[float]] = None) -> "DualArm":
        """k ≥ 2 arms holding ``obj`` (a RigidObject with k grasp poses, ``RigidObject.for_arms``),
        arm i at grasp i, with load shares ``c`` (k values in [0, 1] summing to 1 within
        1e-12; default: equal shares). Two arms give the model of ``DualArm(arm1, arm2, obj,
        c[0])``. Raises ModelError for a bad count, share, grasp count or gravity mismatch."""
    @property
    def arm_count(self) -> int:
        """k, the number of arms."""
    @property
    def c(self) -> List[float]:
        """The load shares [c1, …, ck]."""
    @property
    def dof(self) -> int:
        """N12 = arm1.dof + arm2.dof."""
    @property
    def chain_dof(self) -> int:
        """k = N12 − 6, the closed chain's degrees of freedom."""
    @property
    def c1(self) -> float:
        """Settable; outside [0, 1] (or nan) raises ModelError."""
    @c1.setter
    def c1(self, value: float) -> None: ...
    @property
    def c2(self) -> float:
        """1 − c1."""
    @property
    def object(self) -> RigidObject:
        """The held object (a copy)."""

    def terms(self, q: _Vec, qd: _Vec) -> DualArmTerms:
        """All terms of eq. (7) at (q, q̇); q, qd: (N12,)."""
    def inertia_matrix(self, q: _Vec, qd: _Vec, d: Optional[_Vec] = None) -> _F64:
        """(N12, N12) eq. (8) for weights d = (d1, d2) (normally d1 + d2 = 1): block (i, j)
        = Dᵢ δᵢⱼ + cᵢ dⱼ J'ᵢᵀ Λ J'ⱼ. Symmetric only for d = (c1, c2) (then D_star); the default
        d = (1, 0) is the asymmetric matrix of eq. (4)."""
    def forward_dynamics(self, q: _Vec, qd: _Vec, tau: _Vec) -> DualArmDynamics:
        """Given τ (N12,), q̈ and ε from the KKT system of docs/theory.md §3 (Schur complement), and
        Y, f1, f2. The state should be consistent (closed chain, A* q̇ = 0). Raises
        DynamicsError if A* has rank < 6 or an arm's mass matrix is singular."""
    def forward_dynamics_batch(self, q: _Vec, qd: _Vec, tau: _Vec, threads: _Threads = None) -> DualArmDynamics:
        """Closed-chain forward dynamics of B states: q, qd, tau (B, N12) (states on the closed
        chain, as for ``forward_dynamics``) → a DualArmDynamics whose qdd is (B, N12) and eps,
        Y, f1, f2 are (B, 6); row b is exactly ``forward_dynamics(q[b], qd[b], tau[b])``. Runs
        over ``threads`` threads (None: every core) with the GIL released. Raises ValueError
        for a bad shape or a non-finite entry (naming its row), DynamicsError naming the first
        failing row (message ``row b: ...``, attribute ``.row``), MemoryError (naming what and
        the bytes) if the copy of an input or an output cannot be allocated."""
    def forward_dynamics_derivatives(self, q: _Vec, qd: _Vec, tau: _Vec) -> Dict[str, _F64]:
        """Analytic derivatives of the closed chain's forward dynamics (docs/derivatives.md §7) at
        (q, q̇, τ), in full joint coordinates (N12 columns per input; the object's pose is arm
        1's): a dict of arrays, row = output entry, column = input entry (Pinocchio's layout),
        keys ``dqdd_dq``, ``dqdd_dqd``, ``dqdd_dtau`` (N12, N12) and, (6, N12) each,
        ``deps_dq``, ``deps_dqd``, ``deps_dtau`` (ε), ``dY_dq``, ``dY_dqd``, ``dY_dtau``,
        ``df1_dq``, ``df1_dqd``, ``df1_dtau``, ``df2_dq``, ``df2_dqd``, ``df2_dtau``. Along
        directions tangent to the closed chain (A* δq = 0) they do not depend on how the object
        is eliminated. Raises as ``forward_dynamics``."""
    def reduction(
        self,
        q: _Vec,
        qd: _Vec,
        kind: Optional[str] = None,
        B: Optional[npt.ArrayLike] = None,
        B_dot_qd: Optional[_Vec] = None,
        selection: Optional[Sequence[int]] = None,
    ) -> DualArmReduction:
        """Pseudovelocities at (q, q̇) (docs/theory.md §4):

        - ``kind="object"`` (the default without B): B = [G; R], ν = [v_c; R q̇], R selecting
          N12 − 12 redundancy joints (needs N12 ≥ 12);
        - ``kind="joints"``: B selects k independent joints, Ḃ = 0;
        - ``B=`` (k, N12) array (kind "given"), with ``B_dot_qd=`` (k,) Ḃq̇ (default zeros).

        ``selection``: fix the joints B selects ("joints": k indices; "object": N12 − 12);
        by default they are picked from a column-pivoted QR of A* (or [A*; G]) at q.
        Raises ValueError for a bad argument (naming it), ModelError for a selection of the
        wrong size / repeated / out of range, or a B with T = [A*; B] singular, and
        DynamicsError if A* has rank < 6."""
    def reduced_forward_dynamics(
        self, q: _Vec, qd: _Vec, tau: _Vec, red: DualArmReduction
    ) -> Tuple[_F64, _F64]:
        """(ν̇ (k,), ε (6,)) from eqs. (20) and (21) at (q, q̇), with ``red``'s choice of B
        re-evaluated there (same kind and selection, or the same B and Ḃq̇). Then
        q̈ = Σ ν̇ − Π Ȧ*q̇ − Σ Ḃq̇ (eq. (19))."""
    def reduced_forward_dynamics_derivatives(
        self, q: _Vec, qd: _Vec, tau: _Vec, red: DualArmReduction
    ) -> Dict[str, _F64]:
        """Analytic derivatives of the reduced-order model (docs/derivatives.md §9) at (q, q̇, τ)
        with ``red``'s choice of B re-evaluated there (as ``reduced_forward_dynamics``): the
        reduced state is (q, ν), ν = B q̇ (k = N12 − 6 entries), with q̇ = Σ ν on the closed
        chain. A dict of arrays, row = output entry, column = input entry (Pinocchio's layout):
        ``nu_dot`` (k,) and ``eps`` (6,), the values of ``reduced_forward_dynamics`` (the same
        bits); ``dnu_dot_dq`` (k, N12) at fixed ν, ``dnu_dot_dnu`` (k, k), ``dnu_dot_dtau``
        (k, N12); ``deps_dq`` (6, N12), ``deps_dnu`` (6, k), ``deps_dtau`` (6, N12); and
        ``dqd_dq`` (N12, N12), how q̇ = T⁻¹ [A* q̇; ν] moves with q at fixed ν. q is in full
        joint coordinates: the directions tangent to the closed chain are the columns of
        ``red.Sigma`` (A* Σ = 0). For kind "object" B = [G(q); R] and Ḃq̇ are differentiated;
        "joints" has a constant B; a given B and its Ḃq̇ are constants. Raises as
        ``reduced_forward_dynamics``."""
    def closure_error(self, q: _Vec) -> _F64:
        """(6,) arm 2's tool pose against its grasp frame on the object carried by arm 1:
        [p_E2 − p_d; log(R_E2 R_dᵀ)], world coordinates. Zero on the closed chain. With k
        arms (``DualArm.from_arms``), (6(k − 1),): block j − 2 is arm j's."""
    def project(self, q: _Vec, tol: float = 1e-12, max_iterations: int = 50, within_limits: bool = False) -> _F64:
        """(N12,) q moved onto the closed chain by Newton iterations (minimum-norm steps)
        until ‖closure_error‖ ≤ tol; a new array (q is not modified). Raises DynamicsError if
        it does not converge in max_iterations (0 to 10000, else ValueError) or A* loses rank
        on the way.

        With `within_limits=True`, every joint of the result is within its position limits:
        the Newton projection of q if it ends within them, else that of q clamped into the
        limits, else q clamped with one arm held and the other's tool put on its grasp frame by
        inverse kinematics (arm 1 held first, then arm 2). Raises DynamicsError naming the
        joint the projection leaves outside its limits when none of these closes the chain."""
    def joints_outside_limits(self, q: _Vec) -> List[Tuple[int, str, float, float, float]]:
        """The joints of q (N12,) outside their position limits, in the order of q: a list of
        (arm, joint name, value, lower, upper) with arm 1 or 2 (continuous joints have no
        limits). Empty when every joint is within its limits."""
    def project_velocity(self, q: _Vec, qd: _Vec) -> _F64:
        """(N12,) minimum-norm projection of q̇ onto A* q̇ = 0 at q; a new array. Raises
        DynamicsError if A* has rank < 6."""
    def grasp(
        self,
        object_pose: _Pose,
        q_seed: Optional[_Vec] = None,
        *,
        tol: float = 1e-12,
        max_iterations: int = 100,
        restarts: int = 50,
    ) -> _F64:
        """The joint vector q (N12,) that closes the chain with the object frame at
        `object_pose`, a (4, 4) homogeneous world pose: each arm's `inverse_kinematics` for the
        tool pose object_pose · grasp_pose[i], so that both tools land on their grasp frames
        (closure error at most about 2·tol), every joint within its limits. `q_seed` (N12,)
        seeds both searches (default: each arm's neutral configuration); keyword arguments as
        for `Arm.inverse_kinematics`.

        Raises DynamicsError naming the first arm that cannot reach its grasp frame ("arm 1"
        or "arm 2", with its base and tip links) with the attributes of
        `Arm.inverse_kinematics`' error and `arm_index` (1 or 2); ValueError for an object
        pose that is not a rigid transform, a bad seed or bad options."""


# --- decoupled control and simulation (docs/theory.md §5, §7) -----------------------------------

@final
class PoseReference:
    """An object pose trajectory in the world frame: at each time a pose (4, 4), a twist
    [ṗ; ω] (6,) and a classical acceleration [p̈; ω̇] (6,). Frozen; made by the static
    constructors. Poses must be rigid transforms (else ValueError naming the argument).

    Pickles to a reference with the same parameters, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    @staticmethod
    def hold(pose: _Pose) -> "PoseReference":
        """Stay at ``pose`` (4, 4)."""
    @staticmethod
    def minimum_jerk(from_pose: _Pose, to_pose: _Pose, start: float, duration: float) -> "PoseReference":
        """Minimum-jerk move (s(τ) = 10τ³ − 15τ⁴ + 6τ⁵) from ``from_pose`` to ``to_pose`` (4, 4)
        over [start, start + duration] (duration > 0), then hold: the position along the
        straight line, the orientation about the fixed axis of R_fromᵀ R_to."""
    @staticmethod
    def sinusoid(center: _Pose, amplitude: _Vec, frequency: float, phase: float = 0.0) -> "PoseReference":
        """p = p₀ + a_lin sin(2π f t + φ), R = exp(S(a_ang) sin(2π f t + φ)) R₀ with
        ``amplitude`` = [a_lin; a_ang] (6,) (m; rad, about the fixed world axis a_ang)."""
    @property
    def kind(self) -> str:
        """"hold", "minimum_jerk" or "sinusoid"."""
    def sample(self, t: float) -> Tuple[_F64, _F64, _F64]:
        """(pose (4, 4), twist (6,), accel (6,)) at time t."""

@final
class WrenchReference:
    """An internal-wrench reference ε_d (6,) [force; torque] about the object's centre of
    mass, in the **object frame** (the controller turns it with the object). Frozen.

    Pickles to a reference with the same parameters, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    @staticmethod
    def constant(wrench: _Vec) -> "WrenchReference":
        """Always ``wrench`` (6,)."""
    @staticmethod
    def step(before: _Vec, after: _Vec, at: float) -> "WrenchReference":
        """``before`` (6,) for t < at, then ``after`` (6,)."""
    @staticmethod
    def squeeze(grasp1: _Vec, grasp2: _Vec, newtons: float) -> _F64:
        """The (6,) internal wrench of a squeeze of ``newtons`` along the line from grasp
        point 2 towards grasp point 1 (each (3,), object frame, e.g.
        ``obj.grasp_poses[i][:3, 3]``): each arm pushes towards the other by that much beyond
        its load share. A vector, not a reference: pass it to ``constant``, ``step`` or a
        controller's ``eps`` directly. ValueError if the points coincide."""
    @property
    def kind(self) -> str:
        """"constant" or "step"."""
    def sample(self, t: float) -> _F64:
        """ε_d (6,) at time t, object frame."""

@final
class Schedule:
    """A scalar over time: the load distribution c1 of a controller. Frozen. Values are not
    range-checked here; a controller rejects a schedule that leaves [0, 1].

    Pickles to a schedule with the same parameters, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    @staticmethod
    def constant(value: float) -> "Schedule":
        """``value`` at every time."""
    @staticmethod
    def step(before: float, after: float, at: float) -> "Schedule":
        """``before`` for t < at, then ``after``."""
    @staticmethod
    def ramp(from_value: float, to_value: float, start: float, duration: float) -> "Schedule":
        """Linear from ``from_value`` to ``to_value`` over [start, start + duration]
        (duration > 0), constant outside."""
    @property
    def kind(self) -> str:
        """"constant", "step" or "ramp"."""
    def sample(self, t: float) -> float:
        """The value at time t (s)."""

@final
class ControllerDiagnostics:
    """What the last ``DecoupledController.torque`` call saw and commanded. Frozen; world
    coordinates, 6-vectors [linear; angular].

    Pickles with every field, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    time: float
    """The time t of the call (s)."""
    c1: float
    """The load distribution in force (the schedule at ``time``)."""
    reference_pose: _F64
    """(4, 4) the pose reference at ``time``."""
    reference_twist: _F64
    """(6,)"""
    reference_accel: _F64
    """(6,)"""
    object_pose: _F64
    """(4, 4) the object pose from the controller's model at the given q."""
    pose_error: _F64
    """(6,) e = [p_d − p; log(R_d Rᵀ)]."""
    eps_desired: _F64
    """(6,) ε_d turned into the world."""
    eps_measured: Optional[_F64]
    """(6,) ε_m = c1 L2 f2 − c2 L1 f1 from the measured wrenches; None without them."""
    integral: _F64
    """(6,) ∫ (ε_d − ε_m) dt so far."""
    force_status: str
    """How the force policy chose ε_d: "fixed" (the reference, no program), "solved" (the
    program's optimum), "fallback" (the program was infeasible: its least-violating point) or
    "violated" (solved, but in a simulation the plant's wrenches at that state missed the
    policy's margin by more than 1e-4)."""
    force_violation: float
    """The program's largest row violation with "fallback" (rows scaled to unit norm); with
    "violated", the largest shortfall of a realised margin below the policy's; 0.0
    otherwise."""
    force_c1: float
    """The policy's load distribution c1 (the schedule's with load = "schedule")."""
    force_eps: _F64
    """(6,) the policy's ε_d (world, at the centre of mass), in the parametrisation of its
    ``force_c1``."""
    force_y: _F64
    """(6,) the object wrench Y the motion channel commands (world, at the centre of mass);
    zeros with the default policy ("fixed", "schedule"), which does not form it."""

@final
class DecoupledController:
    """Unseren's decoupled position / internal-force controller (docs/theory.md §5, eqs.
    (22)–(25)): τ = τᵖ + τˢ with τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ, so that with a perfect model
    ν̇ = τ₂ˢ and ε = τ₁ˢ. Everything is computed from the controller's **own** copy of
    ``model``, which may differ from a simulated plant (e.g. a DualArm built with a heavier
    RigidObject).

    - motion channel: τ₂ˢ = [a_d + K_d (v_d − v_c) + K_p e; K_p,q (q_ref − q_R) − K_d,q q̇_R]
      ("object") or the posture term alone on the independent joints ("joints");
    - force channel: τ₁ˢ = ε_d + K_i ∫ (ε_d − ε_m) dt.

    Holds state (the integral, the last call) and workspaces; methods are not re-entrant.
    ``copy()`` / ``copy.copy`` / ``copy.deepcopy`` give an independent controller with the
    same configuration and state. A ``Simulation`` runs its own copy.

    model: the controller's model (copied), of k ≥ 2 arms (``DualArm.from_arms``; with
    k > 2 ``eps`` is arm 2's block of ε_d, arms 3…k's are zero, and c1 stays the model's
    shares). reduction: "object" (ν = [v_c; R q̇], R the
    N12 − 12 redundancy joints; needs N12 ≥ 12) or "joints" (ν = N12 − 6 independent joint
    velocities). q0 (N12,), required: the configuration at which the pseudovelocities
    (the selection) are picked, kept fixed afterwards, and the default posture targets
    and pose reference; it should be on the closed chain (``DualArm.project``).

    kp, kd, ki: a float (all axes) or (6,) [linear; angular], ≥ 0; defaults 100, 20, 5.
    posture_kp, posture_kd: floats ≥ 0; defaults 25, 10.
    pose: default ``PoseReference.hold`` of the object pose at q0.
    eps: a WrenchReference or a (6,) vector (constant), object frame; default zero.
    c1: a float (constant) or a Schedule; default model.c1. Every value must lie in
    [0, 1], else ModelError (a ValueError).

    ValueError naming the argument for a bad one; DynamicsError if A* has rank < 6 at q0.

    Pickles with its model, choice of ν, gains, posture targets, references, schedule,
    force policy (with its warm start), damping compensation, integral state and ``last``
    diagnostics: the copy continues bit for bit as the original."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(
        cls,
        model: DualArm,
        reduction: str = "object",
        *,
        q0: _Vec,
        kp: Union[float, _Vec, None] = None,
        kd: Union[float, _Vec, None] = None,
        ki: Union[float, _Vec, None] = None,
        posture_kp: Optional[float] = None,
        posture_kd: Optional[float] = None,
        pose: Optional[PoseReference] = None,
        eps: Union[WrenchReference, _Vec, None] = None,
        c1: Union[float, Schedule, None] = None,
    ) -> "DecoupledController": ...
    @property
    def dof(self) -> int:
        """N12, the length of q and of τ."""
    @property
    def kind(self) -> str:
        """"object" or "joints"."""
    @property
    def selection(self) -> List[int]:
        """The joints whose velocities complete ν: N12 − 12 redundancy joints ("object") or
        N12 − 6 independent joints ("joints"). Pass to ``DualArm.reduction(...,
        kind=ctrl.kind, selection=ctrl.selection)`` for the same ν."""
    @property
    def q0(self) -> _F64:
        """(N12,) as given (a simulation's default start)."""
    @property
    def model(self) -> DualArm:
        """A copy of the controller's model (its c1 is the last one ``torque`` applied)."""
    kp: _F64
    """Pose gain (6,), [linear; angular]. Set with a float or a (6,) array."""
    kd: _F64
    """(6,) twist gain; settable with a float or (6,)."""
    ki: _F64
    """(6,) internal-wrench integral gain; settable with a float or (6,)."""
    posture_kp: float
    """Posture stiffness gain of the selected joints, ≥ 0. Settable."""
    posture_kd: float
    """Posture damping gain of the selected joints, ≥ 0. Settable."""
    posture: _F64
    """(len(selection),) posture targets of the selected joints; q0's values by default.
    Settable."""
    pose: PoseReference
    """The object pose reference. Settable with a ``PoseReference``."""
    eps: WrenchReference
    """The internal-wrench reference (object frame). Set with a ``WrenchReference`` or a (6,)
    array (constant)."""
    c1: Schedule
    """The load-distribution schedule. Set with a float (constant) or a ``Schedule``, every
    value in [0, 1] (else ModelError)."""
    @property
    def last(self) -> Optional[ControllerDiagnostics]:
        """The last ``torque`` call's diagnostics; None before the first or after ``reset``."""
    def set_force_policy(
        self,
        internal: str = "fixed",
        *,
        margin: Optional[float] = None,
        objective: Optional[str] = None,
        reference_weight: Optional[float] = None,
        load: str = "schedule",
    ) -> None:
        """Choose how ε_d and c1 are chosen at each ``torque`` call (docs/theory.md §10).

        internal: "fixed" (ε_d is the reference ``eps``, the default) or "friction" (ε_d from a
        small convex program keeping every grasp inside its contact cone with ``margin`` and
        every joint torque inside its effort limit, and every grasp with a contact model
        pressed with at least 1 N). margin in [1e-4, 1) (1e-4 is the tolerance to which a
        simulation checks each solved plan against the plant's wrenches), default 0.1; objective
        "squeeze" (the sum of the contacts' normal forces, default) or "torque" (Σ (τ_j /
        τ_max,j)²); reference_weight ≥ 0 (default 0): the weight of ½ w ‖ε_d − ε_ref‖². These
        three only with "friction". load: "schedule" (the ``c1`` schedule, default),
        "capacity" (c1 from the arms' remaining torque capacity) or "optimal" (c1 a variable
        of the program). The cone rows are the contact models of the controller model's
        object (``RigidObject.contacts``; a rigid grasp has none). The defaults give the
        controller's law unchanged. ValueError naming the argument for a bad value;
        the policy is unchanged then."""
    @property
    def force_policy(self) -> Dict[str, Union[str, float, None]]:
        """The force policy as the keyword arguments of ``set_force_policy``: a dict with
        ``internal``, ``margin``, ``objective``, ``reference_weight`` (None with "fixed") and
        ``load``."""
    damping_compensation: Optional[_F64]
    """(N12,) the viscous joint damping the law cancels (N·m·s/rad, or N·s/m for a
    prismatic joint), or None (the default): with it the torque is the law's plus D q̇,
    so that on a plant whose joints have this damping (``Simulation(damping=...)``, by
    default the URDF's ``<dynamics damping>``) the motion and the grasp loads are those the
    law plans, as with an undamped plant: the force policy's margins then hold on the
    plant as planned. Settable with None or an (N12,) array of finite values ≥ 0 (else
    ValueError, and the compensation is unchanged)."""

    def reset(self) -> None:
        """Forget the internal-wrench integral and the last call."""
    def tau_p(self, q: _Vec, qd: _Vec) -> _F64:
        """(N12,) τᵖ = −D* (Π Ȧ*q̇ + Σ Ḃq̇) + H_B*q̇ + C + H_A* (eq. (22)) at (q (N12,), q̇ (N12,)),
        with the load distribution of the controller's model (``model.c1``: the DualArm's, or
        the last one ``torque`` applied)."""
    def tau_s(self, q: _Vec, qd: _Vec, tau1s: _Vec, tau2s: _Vec) -> _F64:
        """(N12,) τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ (eq. (23)); tau1s (6,), tau2s (N12 − 6,) (with k arms
        tau1s (6(k − 1),), tau2s (N − 6(k − 1),)). With a perfect model, τᵖ + τˢ gives ν̇ = τ₂ˢ
        and ε = τ₁ˢ."""
    def torque(self, q: _Vec, qd: _Vec, t: float, f: Optional[Sequence[_Vec]] = None) -> _F64:
        """(N12,) the full law at time t: c1 from its schedule, τ₂ˢ from the pose reference and
        the gains, τ₁ˢ from the wrench reference and the integral. f = (f1, f2): the measured
        wrist wrenches (each (6,), exerted on the object at the tool origin, world; or a
        (2, 6) array; with k arms k of them, or a (k, 6) array); without them the integral is
        not updated. Updates ``last``."""
    def copy(self) -> "DecoupledController":
        """A copy with the same model, choice of ν, gains, references and integral state."""
    def __copy__(self) -> "DecoupledController": ...
    def __deepcopy__(self, memo: object) -> "DecoupledController": ...

@final
class ZeroTorque:
    """τ = 0, a controller for a simulation of the free closed chain (a zero-gain
    DecoupledController is not one: it still compensates the dynamics).

    dof: N12 of the plant (1 to 2000).

    Pickles."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(cls, dof: int) -> "ZeroTorque": ...
    @property
    def dof(self) -> int:
        """N12, the length of the torque it returns."""

@final
class TorqueReplay:
    """A torque schedule replayed (docs/derivatives.md §10): row k of ``tau`` is the torque of
    the state at t = k·dt, held over the step that follows it (zero-order hold), plus, with
    ``gains`` and ``states``, the feedback K_k (x − x̄_k) on x = (q, q̇) (2·N12,), as iLQR's
    policy u = ū_k + K_k (x − x̄_k). The simulation asks for row round(t / dt) (its ``dt`` must
    be this one) and clips the torque to the effort limits as any controller's; a run of S
    steps evaluates S + 1 states (the record's final row), so it needs S + 1 rows. It keeps
    the plant's c1 and reports no pose error (zeros) and, as ε_d, row k of ``eps_ref`` (the
    internal wrench a plan expects at that state; zeros without it), so that the record's
    ``eps - eps_ref`` and the run's checks measure how far the run is from the plan's.

    tau: (R, N12) torques (R ≥ 1); dt > 0 (s); gains: (R, N12, 2·N12), states: (R, 2·N12),
    both or neither; eps_ref: (R, 6) (N, N·m; world, at the centre of mass). ValueError for a
    bad shape, a non-finite entry (naming its row) or a bad dt; MemoryError if a copy cannot
    be allocated.

    Replaying the torques another controller commanded (``Simulation.step`` and the record's
    states) reproduces its run bit for bit. Pickles."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(cls, tau: npt.ArrayLike, dt: float, gains: Optional[npt.ArrayLike] = None, states: Optional[npt.ArrayLike] = None,
                eps_ref: Optional[npt.ArrayLike] = None) -> "TorqueReplay": ...
    @property
    def dof(self) -> int:
        """N12, the length of the torque it returns."""
    @property
    def rows(self) -> int:
        """R, the number of rows (states t = 0 to (R − 1)·dt)."""
    @property
    def dt(self) -> float:
        """The step of the schedule (s)."""
    @property
    def tau(self) -> _F64:
        """(R, N12) the torques (a copy)."""
    @property
    def gains(self) -> Optional[_F64]:
        """(R, N12, 2·N12) the feedback gains (a copy), or None without a feedback."""
    @property
    def states(self) -> Optional[_F64]:
        """(R, 2·N12) the feedback's reference states x̄_k = (q̄_k, q̄̇_k) (a copy), or None."""
    @property
    def eps_ref(self) -> Optional[_F64]:
        """(R, 6) the internal wrenches reported as ε_d (a copy), or None."""

@final
class SimulationRecord:
    """What a simulation recorded: a run of S steps has S + 1 rows (with record_every = 1),
    the state at the **start** of each step with what was applied during it, then the final
    state with the torque the controller commands there (which the next step applies). With
    record_every = k, the states after 0, k, 2k, … steps. K below is the number of rows.
    Frozen; world coordinates, 6-vectors [linear; angular], float64 arrays except
    ``saturated``, ``limits``, ``grasp_binding`` and ``force_policy``.

    Pickles with every channel and the summary, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    dof: int
    """N12."""
    arms: int
    """The number of arms k (E = 6(k − 1) internal-wrench entries)."""
    t: _F64
    """(K,) time (s)."""
    q: _F64
    """(K, N12) joint positions (rad or m)."""
    qd: _F64
    """(K, N12) joint velocities (rad/s or m/s)."""
    tau: _F64
    """(K, N12) applied torque (N·m or N): the command after saturation, minus joint damping."""
    object_pose: _F64
    """(K, 4, 4) object (centre-of-mass frame) pose, translation in m."""
    object_twist: _F64
    """(K, 6) [ṗ_c; ω_c] (m/s, rad/s)."""
    eps: _F64
    """(K, E) internal wrench ε (N, N·m) of the plant with the controller's load distribution,
    E = 6(k − 1): one 6-block per arm after the first (the star basis; (K, 6) for two arms)."""
    eps_ref: _F64
    """(K, E) the controller's ε_d (N, N·m; world, the blocks of ``eps``); zeros with
    ZeroTorque."""
    f: _F64
    """(K, k, 6) wrench (N, N·m) each arm's tool exerts on the object, at the tool origin
    (``f[:, i]``: arm i + 1; ``f1`` and ``f2`` are arms 1 and 2)."""
    y: _F64
    """(K, 6) the object's wrench Y = Σ L_i f_i (N, N·m)."""
    c1: _F64
    """(K,) load distribution c1 in force (arm 1's share)."""
    c: _F64
    """(K, k) each arm's load share c_i in force (two arms: c1, 1 − c1)."""
    closure_error: _F64
    """(K, E) closure error (m, rad) the projection at the end of the previous step removed
    (zero at the first step), the blocks of ``eps``."""
    energy: _F64
    """(K,) kinetic + potential energy of arms and object (J)."""
    pose_error: _F64
    """(K, 6) the controller's object pose error [p_d − p; log(R_d Rᵀ)] (m, rad); zeros with
    ZeroTorque."""
    saturated: npt.NDArray[np.int64]
    """(K,) number of joints whose command was clipped to its effort limit."""
    limits: npt.NDArray[np.uint8]
    """(K, N12) per-joint limit flags, bits 1 = position outside [lower, upper], 2 = |q̇|
    beyond the velocity limit, 4 = the commanded torque clipped to the effort limit."""
    force_policy: npt.NDArray[np.uint8]
    """(K,) how the controller chose ε_d: 0 fixed (the reference, or not a
    DecoupledController), 1 solved (the force policy's program, every grasp's margin in
    ``grasp_margin`` within 1e-4 of the policy's or above), 2 fallback (infeasible: its
    least-violating point), 3 violated (solved, but a grasp's margin fell more than 1e-4 below
    the policy's)."""
    grasp_margin: _F64
    """(K, k) each grasp's margin against its contact model (one per arm, in order): in
    [-1, 1], below 0 where the grasp cannot hold the wrench its tool exerts; +inf for a rigid
    grasp."""
    grasp_binding: npt.NDArray[np.uint8]
    """(K, k) what binds at each grasp, the index into ``chaindyn.GRASP_BINDINGS``: 0 none (a rigid grasp),
    1 slip, 2 tilt, 3 yaw, 4 separation."""
    grasp_normal: _F64
    """(K, k) each grasp's normal force f_z (N, contact frame; > 0 presses)."""
    grasp_cop: _F64
    """(K, k, 2) each grasp's centre of pressure (x, y) = (−τ_y / f_z, τ_x / f_z) (m, contact
    frame); zeros where f_z ≤ 0."""
    grasp_slip_distance: _F64
    """(K, k) each grasp's slip since t = 0 on the frictional plant: the distance (m) its
    grasp frame's origin has moved in the tool frame; zeros on the welded plant."""
    grasp_slip_angle: _F64
    """(K, k) each grasp's slip angle since t = 0 on the frictional plant: the angle (rad) its
    grasp frame has turned in the tool frame; zeros on the welded plant."""
    grasp_relative_twist: _F64
    """(K, k, 6) each grasp's relative twist [v; ω] (m/s, rad/s) on the frictional plant: the
    object's grasp origin and rotation relative to the tool, tool axes; zeros on the welded
    plant."""
    grasp_contact_mode: npt.NDArray[np.uint8]
    """(K, k, 4) each grasp's contact modes in the last step: 0 stick, 1 slip, 2 open, 3 no
    such contact (a patch has 4 corners, a point or a cup 1, a rigid grasp none); stick on
    the welded plant."""
    @property
    def f1(self) -> _F64:
        """(K, 6) wrench (N, N·m) arm 1's tool exerts on the object, at the tool origin: a view of
        ``f[:, 0]``."""
    @property
    def f2(self) -> _F64:
        """(K, 6) the same for arm 2 (N, N·m): a view of ``f[:, 1]``."""
    def __len__(self) -> int: ...
    def limit_counts(self) -> Dict[str, npt.NDArray[np.int64]]:
        """Per-joint counts of the rows with each limit flag: a dict with the keys ``position``,
        ``velocity`` and ``torque``, each an (N12,) int64 array."""
    def summary(self) -> Dict[str, Union[int, float, str, None]]:
        """The run in figures: a dict of peaks, RMS (sqrt of the mean square over the K rows) and
        final values, the same numbers as the core's ``RunSummary`` and the summary that
        ``chaindyn simulate`` prints. Errors are norms of the rows: ``pose_error`` and
        ``closure_error`` split into translation and rotation, ``eps - eps_ref`` into force and
        moment.

        - ``steps`` (int): K, the rows summarised; ``final_time_s`` (s): the last row's time.
        - ``max_pose_error_m``, ``rms_pose_error_m``, ``final_pose_error_m`` (m): |p_d − p|.
        - ``max_orientation_error_deg``, ``rms_orientation_error_deg``,
          ``final_orientation_error_deg`` (deg): |log(R_d Rᵀ)|.
        - ``max_eps_force_error_n``, ``rms_eps_force_error_n``, ``final_eps_force_error_n`` (N):
          the force part of |ε − ε_ref|.
        - ``max_eps_moment_error_nm``, ``rms_eps_moment_error_nm``, ``final_eps_moment_error_nm``
          (N·m): its moment part.
        - ``max_eps_ref_force_n`` (N): the peak commanded squeeze, force part of |ε_ref|.
        - ``max_closure_error_m`` (m), ``max_closure_error_rad`` (rad): the peak closure error.
        - ``saturated_steps`` (int): rows with a torque clipped at its effort limit;
          ``saturated_joint`` (int or None): the column of the joint clipped at the most rows,
          ``saturated_joint_name`` (str or None), ``saturated_joint_steps`` (int).
        - for ``X`` in ``position_limit``, ``velocity_limit``: ``X_steps`` (int): rows with a joint
          beyond that limit (the ``limits`` flags); ``X_joint`` (int or None): the column of the
          joint furthest beyond it, ``X_joint_name`` (str or None), ``X_joint_steps`` (int): its rows
          beyond, ``X_excess``: its largest excess (rad or m for a position, rad/s or m/s for a
          velocity; 0.0 when no joint was beyond).
        - for ``G`` in ``grasp1``, ``grasp2`` (the grasps of arm 1 and arm 2, against their
          contact models; the ``grasp_margin`` and ``grasp_binding`` channels): ``G_contact``
          (str): "rigid", "patch", "point" or "suction"; ``G_min_margin``: the smallest margin
          (inf for a rigid grasp, which has none); ``G_min_margin_time_s`` (s, or None for a
          rigid grasp): the first row with it; ``G_min_margin_binding`` (str): what binds there
          ("none" for a rigid grasp); ``G_slip_steps`` (int): rows with a negative margin (the
          grasp cannot hold its wrench); ``G_first_slip_s`` (s, or None): the first such row;
          ``G_first_slip_binding`` (str, "none" without one): what binds there;
          ``G_final_slip_m`` (m): on the frictional plant the distance the grasp frame slid in
          its tool by the last row (0.0 on the welded plant).
        - ``force_policy_solved_steps``, ``force_policy_fallback_steps``,
          ``force_policy_violated_steps`` (int): rows whose ε_d the force policy's program
          chose, rows where it was infeasible, and rows where its plan was solved but the
          plant's wrenches missed its margin (``force_policy`` 1, 2 and 3).
        - for ``A`` in ``arm1``, ``arm2``, how close the arm came to its limits (also when it
          stayed inside them), over its joints with a finite limit of each kind (None when it
          has none): ``A_peak_torque_pct`` (%) and ``A_peak_torque_joint`` (str): the peak |τ|
          (``tau``: the clipped command minus the joint damping, so that it may pass 100 % a little)
          as a percentage of the effort limit and the joint where it was highest;
          ``A_peak_velocity_pct`` (%) and ``A_peak_velocity_joint``: the same for |q̇| and the
          velocity limit; ``A_min_position_margin`` (rad or m, negative beyond the limit),
          ``A_min_position_margin_joint`` and ``A_min_position_margin_unit`` (``"rad"`` or
          ``"m"``): the smallest distance to a position limit, ``min(q − lower, upper − q)``.

        ``chaindyn.format_summary(record.summary())`` turns the dict into the text ``chaindyn
        simulate`` prints."""
    def to_dict(self) -> Dict[str, np.ndarray]:
        """Every channel by name (the arrays themselves, not copies; e.g. for
        ``numpy.savez(path, **rec.to_dict())``)."""

@final
class Simulation:
    """Two arms holding an object (``plant``, the true model) driven by a controller,
    integrated at a fixed step dt; after every step the state is projected back onto the
    closed chain (docs/theory.md §7). The controller's measured wrenches are the plant's contact
    wrenches of the previous step. A plant of k > 2 arms (``DualArm.from_arms``) runs the same
    way: its record holds every arm (``f`` (K, k, 6), ``eps`` (K, 6(k − 1)), ...), its summary
    a ``graspI_*`` and an ``armI_*`` group per arm, and it pickles bit for bit.

    The simulation takes a **copy** of the controller at construction (and of the plant):
    changing ``controller`` afterwards does not affect it; ``sim.controller`` gives a copy of
    the simulation's own (its integral, its ``last`` diagnostics) and setting
    ``sim.controller = c`` installs a copy of ``c`` from the next step on.

    ``run`` releases the GIL, so other Python threads run meanwhile; touching the same
    Simulation from another thread during a run (any method, ``run_batch`` included) raises
    RuntimeError ("Already borrowed").

    dt > 0 (s). integrator: "rk4" (classical Runge–Kutta, torque held over the step) or
    "euler" (semi-implicit: q̇ += h q̈; q += h q̇). q0 (N12,): default the controller's q0
    (required with ZeroTorque and TorqueReplay); qd0 (N12,): default zeros; both are projected onto the
    closed chain first. damping (N12,) ≥ 0: viscous joint damping (default: the URDF's
    ``<dynamics damping>``). torque_limits: clip commands to the URDF effort limits.
    record_every: record every k-th step (1 to 10¹²). max_closure_error: a closure error before
    projection above this stops the run. projection_tol: closure tolerance of the
    projection. limits: "report" (flag the rows with a joint beyond a limit in
    ``record.limits``) or "stop" (end the run at the first such row, raising LimitError).
    on_slip: "report" (record each grasp's margin against the plant object's contacts in
    ``record.grasp_margin``) or "stop" (end the run at the first row with a negative margin,
    raising SlipError). grasp_plant: "welded" (every grasp a weld: the closed chain) or
    "frictional" (the object a free rigid body held by its grasps' contacts with Coulomb
    friction, docs/frictional_plant.md; two arms; ``integrator`` applies to the welded plant
    only); the record's ``grasp_slip_distance``, ``grasp_slip_angle``,
    ``grasp_relative_twist`` and ``grasp_contact_mode`` then say how each grasp slips.
    on_drop: on the frictional plant, once the object has dropped out of the hands, "stop"
    (raise DropError at that row) or "continue" (let it fall 0.5 s more, then raise DropError).

    ValueError naming the argument for a bad option or a controller for another number of
    joints; ModelError naming the arm, joint, value and limit if q0 or qd0 (as given, or
    projected) is outside a position limit or beyond a velocity limit; DynamicsError if q0
    cannot be brought onto the closed chain.

    Pickles at any point of a run (plant, controller with its state, options, the current
    state with its evaluation, the record, and what ``run_batch`` starts from): the copy
    continues bit for bit as the original, e.g. in a ``multiprocessing`` worker. A simulation
    on the frictional plant refuses to pickle (ValueError): its state does not hold the free
    object's."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(
        cls,
        plant: DualArm,
        controller: Union[DecoupledController, ZeroTorque, TorqueReplay],
        dt: float = 1e-3,
        integrator: str = "rk4",
        q0: Optional[_Vec] = None,
        qd0: Optional[_Vec] = None,
        damping: Optional[_Vec] = None,
        torque_limits: bool = True,
        record_every: int = 1,
        max_closure_error: float = 1e-3,
        projection_tol: float = 1e-12,
        limits: str = "report",
        on_slip: str = "report",
        grasp_plant: str = "welded",
        on_drop: str = "stop",
    ) -> "Simulation": ...
    def run(self, duration: float) -> SimulationRecord:
        """Advance by round(duration / dt) steps, with the GIL released; returns the whole
        record so far (a new SimulationRecord). Raises SimulationError, whose ``record`` holds
        everything up to the failing step, if the run diverges; the simulation should then be
        discarded. Refused before any step: ValueError for a duration that is not finite or
        is negative, or more than 10¹² steps, or for a TorqueReplay controller whose schedule
        has no row for the run's last state; MemoryError (naming the rows and bytes) if the
        record would grow past 8 GiB (``chaindyn.MAX_RECORD_BYTES``) or cannot be allocated
        — pass ``record_every`` to the constructor or run in shorter pieces. After the run,
        MemoryError (naming the channel and the bytes) if numpy cannot allocate the returned
        record's arrays; the simulation has then advanced and keeps its record."""
    def run_batch(self, q0: _Vec, duration: float, qd0: Optional[_Vec] = None, threads: _Threads = None) -> Dict[str, np.ndarray]:
        """B copies of this simulation started from q0 (B, N12) (and qd0 (B, N12), default
        zeros; projected onto the closed chain like ``q0``), run for ``duration`` seconds in
        parallel with the GIL released. Each copy has this simulation's plant and options and
        a fresh copy of the controller it was given (at construction, or the last one set
        through ``controller``), and starts at t = 0: run b is exactly ``Simulation(plant,
        controller, q0=q0[b], qd0=qd0[b], ...).run(duration)``. This simulation does not move.

        Returns the channels of ``SimulationRecord`` stacked over the runs: ``t``, ``c1``,
        ``energy``, ``saturated``, ``force_policy`` (B, K); ``q``, ``qd``, ``tau``,
        ``limits`` (B, K, N12); ``object_pose`` (B, K, 4, 4); ``object_twist``, ``eps``,
        ``eps_ref``, ``y``, ``closure_error``, ``pose_error`` (B, K, 6); ``f`` (B, K, 2, 6)
        (the record's ``f1``, ``f2`` are ``f[:, :, 0]``, ``f[:, :, 1]``); ``c``,
        ``grasp_margin``, ``grasp_binding``, ``grasp_normal``, ``grasp_slip_distance``,
        ``grasp_slip_angle`` (B, K, 2); ``grasp_cop`` (B, K, 2, 2); ``grasp_relative_twist``
        (B, K, 2, 6); ``grasp_contact_mode`` (B, K, 2, 4). The first failing run raises (its
        message starts with ``"run b: "``,
        attribute ``index``): SimulationError with that run's ``record`` if it diverged,
        DynamicsError if its q0 cannot be closed; MemoryError if the stacked records cannot
        be allocated."""
    def step(self) -> None:
        """One step of dt: the current state is recorded (unless it already is) and integrated.
        Raises SimulationError (with `.record`) if it diverges, LimitError with limits="stop",
        SlipError with on_slip="stop"."""
    def step_derivatives(self, tau: _Vec, q: Optional[_Vec] = None, qd: Optional[_Vec] = None) -> Dict[str, _F64]:
        """The Jacobians of one step of this simulation (docs/derivatives.md §8) with the torque
        ``tau`` (N12,) held over it, from the state ``(q, qd)`` (N12 each, taken as given: not
        projected; by default the simulation's current state). The step is the simulator's own
        (its integrator, dt, plant with its current c1, damping, effort limits, projections),
        open loop: the controller is not called, and nothing of the simulation changes. A dict:
        ``q``, ``qd`` (N12,), the state x₊ = (q₊, q̇₊) the step reaches (bit for bit what
        ``step`` reaches from that state when the controller commands ``tau``); ``dx_dx``
        (2·N12, 2·N12), ∂x₊/∂x with x = (q, q̇) stacked, and ``dx_du`` (2·N12, N12), ∂x₊/∂u
        (iLQR's f_x and f_u; row = output entry, column = input entry, as Pinocchio; a column
        of a torque the effort limit clips is zero). Raises ValueError for a bad argument,
        SimulationError (with `.record`) if the step diverges or its projection fails."""
    def controlled_step_derivatives(self, q: Optional[_Vec] = None, qd: Optional[_Vec] = None) -> Dict[str, _F64]:
        """The Jacobians of one closed-loop step with the simulation's decoupled controller
        attached (docs/derivatives.md §11): the controller is called once, at the step's start,
        and its torque held over the step, so x₊ = Φ(x, τ(x, r)). From the state ``(q, qd)``
        (N12 each, taken as given; by default the simulation's current state), at the
        simulation's time, with the controller's run state (its internal-force integral) and
        the wrist wrenches the next step's call is given (held fixed). A dict: ``q``, ``qd``
        (N12,), the state the step reaches; ``tau`` (N12,), the torque the controller commands
        there; ``dx_dx`` (2·N12, 2·N12), ∂x₊/∂x with the controller in the loop; ``dx_dref``
        (2·N12, 24), ∂x₊/∂r for the references of the call, columns p_d (3), the orientation
        as a world rotation vector δθ with R_d ← exp([δθ]×) R_d (3), v_d (6), a_d (6) of the
        pose sample, then eps_ref (6, object frame); ``dx_dintegral`` (2·N12, 6), ∂x₊/∂I for
        the integral ∫(ε_d − ε_m)dt the call starts from; ``dtau_dx`` (N12, 2·N12),
        ``dtau_dref`` (N12, 24), ``dtau_dintegral`` (N12, 6), the controller's; ``dx_dx_open``
        and ``dx_du``, the open-loop step's Φ_x and Φ_u. Nothing of the simulation changes.
        Raises ValueError for a bad argument; SimulationError (with `.record`) for a
        controller other than the decoupled one, a force policy other than the default, a
        state already evaluated with measured wrenches (after ``run`` or ``record_state``:
        ``step`` first), or a step that diverges or whose projection fails."""
    def step_derivatives_batch(self, tau: _Vec, q: _Vec, qd: _Vec, threads: _Threads = None) -> Dict[str, _F64]:
        """``step_derivatives`` of B states with B torques: tau, q, qd (B, N12) → a dict of ``q``,
        ``qd`` (B, N12), ``dx_dx`` (B, 2·N12, 2·N12) and ``dx_du`` (B, 2·N12, N12); row b is
        exactly ``step_derivatives(tau[b], q=q[b], qd=qd[b])`` (e.g. a whole trajectory
        linearised in one call). Runs over ``threads`` threads (None: every core) with the GIL
        released. Raises ValueError for a bad shape or a non-finite entry (naming its row),
        and, as ``step_derivatives`` raises it, SimulationError (with `.record`) if a row's step
        diverges or its projection fails, naming the first failing row (message ``row b: ...``,
        attribute ``.row``); MemoryError if an output cannot be allocated."""
    def record_state(self) -> None:
        """Record the current state as a run's final row (what `run` ends with): the controller
        is evaluated there once, and the next step applies that torque. After S calls of
        `step`, this gives the record its (S + 1)-th row. Raises LimitError with limits="stop",
        SlipError with on_slip="stop"."""
    @property
    def time(self) -> float:
        """Simulated time (s)."""
    @property
    def q(self) -> _F64:
        """(N12,) current joint positions."""
    @property
    def qd(self) -> _F64:
        """(N12,) current joint velocities."""
    @property
    def record(self) -> SimulationRecord:
        """The record so far (a new SimulationRecord, copied from the simulation's)."""
    controller: Union[DecoupledController, ZeroTorque, TorqueReplay]
    """A copy of the simulation's own controller (its integral state, last diagnostics, ...).
    Setting it installs a copy of the given controller (same number of joints) from the
    next step on."""
    @property
    def plant(self) -> DualArm:
        """A copy of the plant's model."""
    @property
    def dt(self) -> float:
        """The time step (s)."""
    @property
    def integrator(self) -> str:
        """"rk4" or "euler"."""


def run_simulations(
    simulations: Sequence[Union[Simulation, "ContactSimulation"]],
    duration: float,
    threads: _Threads = None,
    on_error: str = "raise",
) -> List[Union[SimulationRecord, "ContactRecord", SimulationError]]:
    """Run every simulation (closed-chain and contact ones, mixed as needed: other scenarios,
    gains, masses, initial states) for ``duration`` seconds, in parallel over ``threads``
    threads with the GIL released; each advances exactly as ``sim.run(duration)`` would and
    its record comes back in the input order. A run that stops: ``on_error="raise"`` raises
    the first failing run's exception (as its ``run`` raises it, message prefixed
    ``"run i: "``, attribute ``index``) after every run is done; ``on_error="return"`` puts
    that exception object in the run's place. ValueError if a simulation is listed twice,
    RuntimeError if one is running in another thread; TypeError for anything else than a
    simulation. Durations and record sizes are refused as ``Simulation.run`` refuses them."""
    ...


def load_scenario(path: Union[str, PathLike[str]]) -> Tuple[Simulation, float]:
    """The simulation that ``chaindyn simulate path`` runs, built by the command's own scenario
    loader (the same checks, start configuration — solved from ``object.pose`` if given —,
    controller, gains, references and options), and the scenario's duration (s):
    ``sim, duration = chaindyn.load_scenario("examples/lift.toml"); rec = sim.run(duration)``.

    The simulation records one row every ``1 / simulation.log_rate`` seconds of simulated
    time, the rows the command logs: ``rec.q`` of that run holds, row for row and bit for bit,
    the positions of the log's ``/<arm>/joint_states`` (arm 1's joints, then arm 2's), ``rec.qd``
    their velocities and ``rec.tau`` their efforts. A relative URDF path is read from the
    scenario's folder. The scenario's warnings (a step too large for the gains, a reference
    that leaves an arm's reach) are issued as ``UserWarning``. Two-arm scenarios only (``[[arm]]``
    tables); a contact scenario (a ``[robot]`` table) is refused.

    ValueError with the command's one-line message (without its ``error: ``) for a file that
    cannot be read or a scenario it refuses, naming the file and the key."""
    ...

# --- command line and logs -------------------------------------------------------------

def cli_main(argv: List[str]) -> int:
    """Run the command line ``argv`` (including the program name) and return its exit code. The
    GIL is released while it runs."""
    ...

def _ray_sweep_args(argv: List[str]) -> Union[None, Dict[str, Any], Tuple[int, str]]:
    """The command line ``argv`` (including the program name) read by the command's one parser:
    ``None`` unless it is ``chaindyn sweep … --ray``; for that, a dict of its options (``sweep``,
    ``out``, ``address``, ``chunk``, ``quiet``, ``verbose``); for a usage error, ``--help`` or
    ``--version``, ``(exit code, text to print)``."""
    ...

def _read_log(path: str) -> Tuple[Dict[str, Dict[str, npt.NDArray[Any]]], Dict[str, str], Dict[str, Dict[str, str]], Optional[str]]:
    """Raw reader behind :func:`chaindyn.read_log`."""
    ...

def _sweep(path: Optional[str], spec_json: Optional[str], base_dir: str, out: str, threads: Optional[int], quiet: bool) -> Dict[str, Union[int, bool, float]]:
    """Raw runner behind :func:`chaindyn.sweep`: the sweep file ``path`` or the JSON text
    ``spec_json`` (a ``base`` path relative to ``base_dir``) run on the local cores into
    ``out``; returns the counts of the rows' statuses and whether it was interrupted."""
    ...

@final
class _SweepPlan:
    """A sweep's variants, validated on request, run chunk by chunk into rows."""

    @staticmethod
    def load(path: Optional[str], spec_json: Optional[str], base_dir: str) -> "_SweepPlan":
        """The sweep file ``path``, or the JSON text ``spec_json`` whose ``base`` path is relative
        to ``base_dir``. ``ValueError`` for a bad sweep (its variants are built by
        ``validate``)."""
        ...
    @staticmethod
    def _from_texts(text: str, file: str, base_text: str, dir: str) -> "_SweepPlan":
        """The plan from the texts it was read from (what ``__reduce__`` ships)."""
        ...
    def __reduce__(self) -> Tuple[Any, Tuple[str, str, str, str]]: ...
    def __len__(self) -> int: ...
    @property
    def keep_logs(self) -> str:
        """``"none"``, ``"failed"`` or ``"all"``: which runs keep their log."""
        ...
    def columns(self) -> List[Tuple[str, str]]:
        """The table's columns as ``(name, kind)``, kind ``"int"``, ``"float"``, ``"str"`` or
        ``"bool"``."""
        ...
    def validate(self, threads: int) -> None:
        """Build every variant on ``threads`` threads (GIL released; at most ``MAX_THREADS``);
        ``ValueError`` naming the first bad one, or for too many threads."""
        ...
    def run_chunk(self, indices: List[int], logs: Optional[str] = None) -> List[Tuple[Any, ...]]:
        """Run the variants ``indices`` one after the other (GIL released) and return their rows
        (tuples in the order of ``columns()``); with ``logs``, a folder, their logs are written
        there as ``<variant>.mcap`` as the sweep's ``keep_logs`` says; ``OSError`` if a log
        cannot be written (it is removed, never left unfinished)."""
        ...

@final
class _SweepDir:
    """A sweep's output folder, opened for one plan."""

    @staticmethod
    def open(out: str, plan: _SweepPlan) -> "_SweepDir":
        """Check ``out`` for ``plan`` (absent, empty, or holding this very sweep) and create or
        reopen it, locked for this sweep until ``close()`` (or until the object is freed, or
        the process ends); ``ValueError`` otherwise, and for a folder another sweep holds."""
        ...
    def close(self) -> None:
        """Release the folder's lock; the object is not used after."""
        ...
    def done(self) -> List[int]:
        """The variants whose rows are on disk (parts and ``results.parquet``), sorted."""
        ...
    def append(self, rows: List[Tuple[Any, ...]]) -> None:
        """Append ``rows`` (tuples as ``_SweepPlan.run_chunk`` returns them) as a new part."""
        ...
    def merge(self) -> Dict[str, int]:
        """Merge every row on disk into ``results.parquet`` (sorted by variant), remove the parts,
        and return the statuses counted: ``rows``, ``variants``, ``ok``, ``checks``, ``failed``,
        ``diverged``, ``limit``, ``slip``."""
        ...

def format_summary(
    summary: Dict[str, Union[int, float, str, None]],
    arm_names: Optional[Tuple[str, str]] = None,
    load_warnings: Optional[Sequence[str]] = None,
    reach: Optional[bool] = None,
) -> str:
    """The summary text ``chaindyn simulate`` prints after its first line (the same function
    writes both), for the dict of a two-arm ``SimulationRecord.summary()``: one line per topic,
    each indented by two spaces, the arms named ``arm_names`` (default ``("arm1", "arm2")``),
    ending with the ``checks:`` line of the default checks (a ``[checks]`` table is the CLI's).
    ``load_warnings``: a scenario's load warnings, which make the ``scenario_warnings`` check
    (a list, empty or not, counts it, as the CLI does; None leaves it out). ``reach``: whether
    the pre-flight reach check passed (``True`` or ``False`` count it, as a scenario run does;
    None leaves it out). The force policy's line of a non-default policy is the CLI's only. ``ValueError`` for a dict that is not such
    a summary (a key missing or of the wrong type, a contact run's)."""
    ...

def record_schema() -> List[Dict[str, Any]]:
    """The channels of ``SimulationRecord`` (and of the dicts of ``to_dict()`` and
    ``Simulation.run_batch``), in order, as the core describes them once: a list of dicts with
    the keys ``name``, ``shape`` (a row's shape after the leading K: a tuple of ints and of the
    size names ``"N12"``; ``()`` for a scalar per row), ``dtype`` (numpy's name: ``"float64"``,
    ``"uint8"``, ``"int64"``), ``unit`` and ``doc`` (one line)."""
    ...

def contact_record_schema() -> List[Dict[str, Any]]:
    """The channels of ``ContactRecord`` (and of its ``to_dict()``), in order, as the core
    describes them once: dicts as those of ``record_schema()``, the sizes ``"n"`` (the robot's
    joints), ``"nq_e"``, ``"nv_e"`` (the environment's coordinates), ``"d"`` and ``"6-d"`` in the
    shapes, ``"bool"`` among the dtypes, and the key ``optional``: True for the channels only a
    compliant wrist fills (a rigid arm's record has rows of no entries there)."""
    ...

def summary_schema(arms: Optional[int] = None) -> List[Dict[str, str]]:
    """The fields of ``SimulationRecord.summary()``, in the dict's order, as the core describes
    them once: a list of dicts with the keys ``name``, ``dtype`` (``"int"``, ``"float"``,
    ``"str"``, or one of them ``" or None"``), ``unit`` (``""`` for a name) and ``doc`` (one
    line). ``arms``: the run's arm count k, default two (each grasp's and each arm's fields
    once per arm, ``grasp3_*`` and ``arm3_*`` after those of arms 1 and 2); ValueError below 2
    or above 64."""
    ...

def contact_summary_schema() -> List[Dict[str, str]]:
    """The fields of ``ContactRecord.summary()``, as ``summary_schema()`` gives those of a
    closed-chain run."""
    ...

def _read_results(path: str) -> Tuple[List[str], Dict[str, Union[npt.NDArray[Any], List[str]]]]:
    """A sweep's table (``results.parquet``, or a part) read back: the column names in order and
    a dict of name → column (int64, float64 or bool arrays of shape ``(rows,)``; a list of str
    for a string column). Read with pyarrow (``chaindyn._tables``, the ``sweep`` extra), after
    checking what the file claims; reads the tables that chaindyn, pandas and pyarrow write (a
    null float is NaN). ``ValueError`` for a file that is not such a table (damaged, truncated,
    or claiming more than it holds) and when pyarrow is not installed."""
    ...

# --- Contact with an environment of unknown dynamics (docs/theory.md §6, Featherstone) ----------
#
# All 6-vectors are spatial (Plücker), world-aligned at the contact point P, ordered
# [linear; angular]; the scalar product of a motion and a force is mᵀ f. A basis is a (6, k)
# array of columns. d is the number of constraints (columns of T2), 6 − d the motion freedoms
# (columns of S_c).
#
# The fixed rule for T2 (used whenever T2 is None, everywhere: ChangeOfBasis, contact_force,
# contact_dynamics, hybrid_force, HybridController.control, Contact.custom), so that u_f always
# means the same coordinates: form the orthogonal projector P = I − S_c (S_cᵀS_c)⁻¹ S_cᵀ onto
# {f : S_cᵀ f = 0} (in plain [linear; angular] coordinates), then run column-pivoted
# Gram–Schmidt on P's columns: at each step take the remaining column of largest norm (the
# lowest index among norms within 1e-9 relative of the largest), normalise it, remove it from
# the others. T2 has orthonormal columns, depends only on span(S_c), and each column is
# positive at its pivot index. Example: S_c = [[x;0], [y;0], [0;z]] gives T2 = [[z;0], [0;x],
# [0;y]]. The point and face contacts have their own documented T2 (see Contact).

class SeparationError(SimulationError):
    """A contact simulation stopped because the unilateral contact separates: the f₂ᶜ
    coordinate that must stay ≥ 0 (the normal force) became negative, so the robot would have
    to pull on the surface, or a face with half-extents tips over (its centre of pressure
    leaves the face). The message names the time and the step.

    Attributes: record (ContactRecord up to and including that step), time (float, s),
    step (int), force (float, the negative force coordinate; None when tipping), tipping
    (bool), center_of_pressure ((x, y) in the face's axes, m; None unless tipping). Raised
    outside a run (a contact computation on its own), it carries none of these attributes."""
    record: "ContactRecord"
    step: int
    force: Optional[float]
    tipping: bool
    center_of_pressure: Optional[Tuple[float, float]]

class LimitError(SimulationError):
    """A simulation run with limits="stop" ended at the first recorded row with a joint
    beyond a limit (position outside [lower, upper], |q̇| beyond the velocity limit, or the
    commanded torque clipped to the effort limit). The message names the time, step, arm,
    joint, value and limit. Attributes: record (up to and including that row), time (float),
    step (int), arm (1 or 2; 0 for a contact simulation's robot), joint (str), kind
    ("position", "velocity" or "torque"), value (float), limit (float)."""
    step: int
    arm: int
    joint: str
    kind: str
    value: float
    limit: float

class SlipError(SimulationError):
    """A closed-chain simulation run with on_slip="stop" ended at the first recorded row where
    a grasp cannot hold the wrench its tool exerts (its margin against the grasp's contact
    model is below 0). The message names the time, step, arm, margin and what binds.
    Attributes: record (up to and including that row), time (float), step (int), arm (1 or
    2; 1 when both grasps are lost at that row), margin (float, in [-1, 0)), binding
    ("slip", "tilt", "yaw" or "separation")."""
    record: "SimulationRecord"
    step: int
    arm: int
    margin: float
    binding: str

class DropError(SimulationError):
    """A closed-chain simulation on the frictional plant (grasp_plant="frictional") ended because
    its object dropped out of the hands (every contact open by more than 1 mm, or a grasp frame
    moved more than 0.1 m in its tool since t = 0): at that row with on_drop="stop", 0.5 s of
    fall later with on_drop="continue". Attributes: record (up to and including the last row),
    time (float, the run's end), step (int), dropped (float, when it dropped)."""
    record: "SimulationRecord"
    step: int
    dropped: float

@final
class ChangeOfBasis:
    """Featherstone's special basis for (Φʳ, S_c) (§5): S1 = S_c, T2 a basis of (S_c)^⊥
    (given, or by the fixed rule), T1 = Φʳ⁻¹ S1 (S1ᵀ Φʳ⁻¹ S1)⁻¹, S2 = Φʳ T2 (T2ᵀ Φʳ T2)⁻¹;
    then [S1 S2]ᵀ [T1 T2] = I and [T1 T2]ᵀ Φʳ [T1 T2] = diag(Phi11, Phi22). Motion coordinates
    [a1; a2] = Xm a, force coordinates [f1; f2] = Xf f.

    Phi_r (6, 6) symmetric positive definite; S_c (6, 6 − d) with independent columns;
    T2 (6, d) with T2ᵀ S_c = 0 (relative 1e-9), or None for the fixed rule.

    DynamicsError if Φʳ is not positive definite (the robot body has fewer than 6 DMF at P,
    or is at a singularity: the method does not apply); ModelError (a ValueError) if Φʳ is
    not symmetric, S_c's or T2's columns are dependent, or T2 is not reciprocal to S_c;
    ValueError for a wrong shape or a non-finite entry.

    Pickles as the core's state of the basis as computed: the copy gives the same numbers
    bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(cls, Phi_r: _Vec, S_c: _Vec, T2: Optional[_Vec] = None) -> "ChangeOfBasis": ...
    @property
    def d(self) -> int:
        """Number of constraints d (the columns of T2; S_c has 6 − d)."""
    @property
    def S1(self) -> _F64:
        """(6, 6 − d) = S_c."""
    @property
    def S2(self) -> _F64:
        """(6, d) ``S2 = Φʳ T2 (T2ᵀ Φʳ T2)⁻¹``."""
    @property
    def T1(self) -> _F64:
        """(6, 6 − d) ``T1 = Φʳ⁻¹ S1 (S1ᵀ Φʳ⁻¹ S1)⁻¹``."""
    @property
    def T2(self) -> _F64:
        """(6, d) ``T2``, the basis of ``(S_c)^⊥``."""
    @property
    def Phi11(self) -> _F64:
        """(6 − d, 6 − d) = T1ᵀ Φʳ T1 = (S1ᵀ Φʳ⁻¹ S1)⁻¹."""
    @property
    def Phi22(self) -> _F64:
        """(d, d) = T2ᵀ Φʳ T2."""
    @property
    def Xm(self) -> _F64:
        """(6, 6) ``X_m = [T1 T2]ᵀ``: a motion vector to its coordinates ``[a1; a2]``."""
    @property
    def Xf(self) -> _F64:
        """(6, 6) ``X_f = [S1 S2]ᵀ``: a force vector to its coordinates ``[f1; f2]``."""
    def motion_coords(self, a: _Vec) -> _F64:
        """(6,) [a1; a2] = Xm a."""
    def force_coords(self, f: _Vec) -> _F64:
        """(6,) [f1; f2] = Xf f."""

def reciprocal_complement(S_c: _Vec) -> _F64:
    """(6, 6 − k): the basis of (S_c)^⊥ by the fixed rule above, for S_c (6, k).
    ModelError if S_c's columns are dependent."""

@final
class ContactSolution:
    """The contact problem's solution at one instant: ``f2c`` (d,), ``fc`` (6,), ``a_r`` (6,),
    ``a_e`` (6,).

    Pickles (its four arrays, exact)."""

    def __reduce__(self) -> Tuple[object, ...]: ...
    @property
    def f2c(self) -> _F64:
        """(d,) f₂ᶜ, the contact force in the coordinates of T2."""
    @property
    def fc(self) -> _F64:
        """(6,) fᶜ = T2 f₂ᶜ, the wrench the robot body exerts on the environment body at P."""
    @property
    def a_r(self) -> _F64:
        """(6,) aʳ = Φʳ (fʳ − fᶜ) + bʳ."""
    @property
    def a_e(self) -> _F64:
        """(6,) aᵉ = Φᵉ fᶜ + bᵉ."""

def contact_dynamics(Phi_r: _Vec, b_r: _Vec, f_r: _Vec, Phi_e: _Vec, b_e: _Vec, S_c: _Vec,
                     sdot_alpha: _Vec, T2: Optional[_Vec] = None) -> ContactSolution:
    """Eq. (12): f₂ᶜ = (Φ₂₂ʳ + Φ₂₂ᵉ)⁻¹ (Φ₂₂ʳ f₂ʳ + b₂ʳ − b₂ᵉ − b₂ᶜ), b₂ᶜ = T2ᵀ (Ṡᶜα), fᶜ = T2 f₂ᶜ,
    and both accelerations. Phi_r (6, 6) SPD, b_r (6,), f_r (6,), Phi_e (6, 6) SPSD (zero for a
    fixed environment), b_e (6,), S_c (6, 6 − d), sdot_alpha (6,) = Ṡᶜα (see
    Contact.sdot_alpha), T2 (6, d) or None (fixed rule). Errors as ChangeOfBasis."""

def contact_force(Phi_r: _Vec, b_r: _Vec, f_r: _Vec, Phi_e: _Vec, b_e: _Vec, S_c: _Vec,
                  sdot_alpha: _Vec, T2: Optional[_Vec] = None) -> _F64:
    """(6,) fᶜ = T2 f₂ᶜ by eq. (12) (see contact_dynamics); independent of the choice of T2."""

def hybrid_force(Phi_r: _Vec, b_r: _Vec, S_c: _Vec, u_m: _Vec, u_f: _Vec, T2: Optional[_Vec] = None) -> _F64:
    """(6,) eq. (13): fʳ = Φʳ⁻¹ (S1 u_m − bʳ) + T2 u_f, with u_m (6 − d,) and u_f (d,) (u_f in
    the coordinates of T2: given, or by the fixed rule). In closed loop, for any environment:
    a₁ʳ = u_m (14) and f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ = u_f (15)."""

@final
class Contact:
    """A contact between the robot body's point P and the environment's contact body. The
    contact frame C (``surface``: its pose in the contact body) has its origin on the surface
    and its z-axis n along the outward normal (towards the robot); t1, t2 are its x, y axes.

    ============  ===  ==================================  ========================
    kind          d    S_c (freedoms)                      T2 (constraint wrenches)
    ============  ===  ==================================  ========================
    point         1    [t1;0] [t2;0] [0;t1] [0;t2] [0;n]   [−n;0]
    face          3    [t1;0] [t2;0] [0;n]                 [−n;0] [0;t1] [0;t2]
    custom        d    the user's, orthonormalised, C axes the user's or the fixed rule
    ============  ===  ==================================  ========================

    For point and face, f₂ᶜ[0] is the normal pressing force (≥ 0 while the unilateral contact
    holds); for the face f₂ᶜ[1:3] are the moments about t1, t2 the robot exerts.

    Pickles as the core's state (its kind with a custom S_c as given, not orthonormalised, the
    surface, the face's extent, the reference): the copy is made again by the same
    constructors, the same numbers bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    @staticmethod
    def point(surface: Optional[_Pose] = None) -> "Contact":
        """A point contact (d = 1, unilateral: the normal force f₂ᶜ[0] must stay ≥ 0);
        surface: (4, 4) pose of C in the contact body, default identity."""
    @staticmethod
    def face(surface: Optional[_Pose] = None, half_extents: Optional[_Vec] = None) -> "Contact":
        """half_extents (2,): the robot face's half-sizes along its x, y axes (centred on P);
        the contact then also fails when the centre of pressure r = (m₂ t1 − m₁ t2) / N leaves
        the face (tipping over)."""
    @staticmethod
    def custom(S_c: _Vec, T2: Optional[_Vec] = None, unilateral: Optional[int] = None,
               surface: Optional[_Pose] = None, reference: Optional[_Pose] = None) -> "Contact":
        """S_c (6, k) in C's axes (orthonormalised, column order kept), T2 (6, 6 − k) or None;
        unilateral: index of the f₂ᶜ coordinate that must stay ≥ 0 (None: bilateral);
        reference (4, 4): the robot body's pose in C where the position-level error
        T2ᵀ [p − p_ref; log(R R_refᵀ)] vanishes (a simulation projects positions onto it; None:
        the simulation takes the initial relative pose)."""
    @property
    def half_extents(self) -> Optional[_F64]:
        """The face's half-extents (2,) (m), or None."""
    @property
    def reference(self) -> Optional[_F64]:
        """A custom contact's position reference (4, 4), or None."""
    @property
    def kind(self) -> str:
        """"point", "face" or "custom"."""
    @property
    def d(self) -> int:
        """d, the number of constraints (force coordinates f₂ᶜ)."""
    @property
    def unilateral_index(self) -> Optional[int]:
        """Index of the f₂ᶜ coordinate that must stay ≥ 0, or None (bilateral)."""
    @property
    def surface(self) -> _F64:
        """(4, 4) pose of C in the contact body."""
    def geometry(self, body_pose: _Pose) -> Tuple[_F64, _F64, _F64]:
        """(frame (4, 4), S_c (6, 6 − d), T2 (6, d)) in world axes for the contact body at
        body_pose."""
    def sdot_alpha(self, body_pose: _Pose, v_r: _Vec, v_e: _Vec) -> _F64:
        """(6,) Ṡᶜα = vᵉ ×ₘ (Sᶜα) + [u × (Sᶜα)_ang; 0], α = Sᶜᵀ(vʳ − vᵉ), u = (vʳ − vᵉ)_lin,
        from the twists v_r, v_e (6,) of the two bodies at P (spatial)."""
    def position_error(self, body_pose: _Pose, tool_pose: _Pose) -> Optional[_F64]:
        """Position-level constraint error (d,) of the robot body at ``tool_pose`` (zero on the
        contact); None for a custom contact."""

@final
class Environment:
    """An environment body with its true dynamics aᵉ = Φᵉ fᶜ + bᵉ at P (the simulator's
    knowledge; the controller never sees it). State: fixed — none; free body — q = [o; w, x, y,
    z] (7,), v = [ȯ; ω] (6,) (world); passive — the mechanism's joint positions and rates.

    Pickles as the core's state (a passive mechanism with its model, as ``Arm`` pickles, so no
    file is needed): the copy is made again by the same constructors, bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    @staticmethod
    def fixed(pose: _Pose) -> "Environment":
        """A fixed body at pose (4, 4): Φᵉ = 0, bᵉ = 0."""
    @staticmethod
    def free_body(mass: float, com: _Vec, inertia: _Vec, gravity: Optional[_Vec] = None) -> "Environment":
        """One free rigid body: mass > 0, com (3,) and inertia (3, 3) SPD about the centre of
        mass (body frame), gravity (3,) (default [0, 0, −9.81]). ModelError for a bad body."""
    @staticmethod
    def passive(arm: Arm, stiffness: _Vec, rest: _Vec, damping: Optional[_Vec] = None) -> "Environment":
        """A passive URDF mechanism (its tool frame is the contact body) with joint springs
        τ = −K (q − rest) − B q̇: stiffness (n,) ≥ 0, rest (n,), damping (n,) ≥ 0 (default the
        URDF's <dynamics damping>). Φᵉ = X Jₑ Dₑ⁻¹ Jₑᵀ Xᵀ at P."""
    @staticmethod
    def free_body_state(pose: _Pose) -> _F64:
        """The free body's position state (7,) ``[o; w, x, y, z]`` for a pose (4, 4)."""
    @property
    def kind(self) -> str:
        """"fixed", "free_body" or "passive"."""
    @property
    def nq(self) -> int:
        """Length of the position state q."""
    @property
    def nv(self) -> int:
        """Length of the velocity state v."""
    def body_pose(self, q: Optional[_Vec] = None) -> _F64:
        """(4, 4) world pose of the contact body at position state q."""
    def terms(self, q: _Vec, v: _Vec, p: _Vec) -> Tuple[_F64, _F64, _F64, _F64]:
        """``(Phi_e (6, 6), b_e (6,), v_e (6,), body_pose (4, 4))`` at state ``(q, v)`` and the point
        ``p`` (3,): ``aᵉ = Φᵉ fᶜ + bᵉ`` at P, ``vᵉ`` the contact body's twist at P."""
    def derivative(self, q: _Vec, v: _Vec, p: _Vec, fc: _Vec) -> Tuple[_F64, _F64]:
        """State rates ``(q̇ (nq,), v̇ (nv,))`` under the wrench ``fc`` (6,) that the robot exerts at
        the point ``p`` (3,)."""

@final
class CompliantWrist:
    """An end effector on a 6-axis compliant wrist (the paper's Fig. 3(b)): the robot body is
    the end effector alone (frame E, P = E's origin), joined to the arm's flange F by a
    spring-damper fʳ = K [p_R − p_E; log(R_R R_Eᵀ)] + B (v_R − v_E), R = F ∘ rest.

    mass, com (3,), inertia (3, 3) of the end effector (frame E); stiffness (6, 6) SPD and
    damping (6, 6), world-aligned at E; rest (4, 4) the rest frame in the flange frame.

    Pickles as the core's state: the copy is made again by the same constructors, the same
    numbers bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(cls, mass: float, com: _Vec, inertia: _Vec, stiffness: _Vec, damping: _Vec,
                 rest: Optional[_Pose] = None, gravity: Optional[_Vec] = None) -> "CompliantWrist": ...
    def terms(self, pose: _Pose, twist: _Vec) -> Tuple[_F64, _F64]:
        """(Phi_r (6, 6) = I_E⁻¹, b_r (6,)) of the end effector at pose with twist [ṗ_E; ω]."""
    def wrench(self, flange: _Pose, flange_twist: _Vec, ee: _Pose, ee_twist: _Vec) -> _F64:
        """(6,) the spring-damper wrench on the end effector at E."""
    def flange_target(self, f_cmd: _Vec, ee: _Pose) -> _F64:
        """(4, 4) the flange pose at which the spring alone transmits f_cmd (6,) to the end
        effector at ee."""

@final
class Circle:
    """Constant speed along a circle of `radius` about `center` (3,) in the plane normal to
    `axis` (3,, default z), starting at center + radius u (u (3,) ⟂ axis, default x), turning
    positively about axis, period (s); a fixed orientation `rotation` (3, 3).

    Pickles as the core's state: the copy gives the same poses bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...
    def __new__(cls, center: _Vec, radius: float, period: float, rotation: Optional[_Vec] = None,
                 axis: Optional[_Vec] = None, u: Optional[_Vec] = None) -> "Circle": ...
    def sample(self, t: float) -> Tuple[_F64, _F64, _F64]:
        """(pose (4, 4), twist [ṗ; ω] (6,), classical acceleration [p̈; ω̇] (6,))."""

@final
class HybridController:
    """The hybrid controller, eq. (13), using only the robot's model and the contact geometry.
    Motion channel: a_des = [p̈_d + kd ė + kp e − ω × ṗ; ω̇_d + kd_rot ė_ω + kp_rot e_ω] from the
    pose error e = [p_d − p; log(R_d Rᵀ)], u_m = S_cᵀ a_des (errors in the constrained
    directions are left to the contact). Force channel: u_f = f2_d(t) + ki_force ∫ (f2_d − f₂ᶜ) dt
    with f2_d(t) = force + force_rate t (d,); ki_force = 0 regulates f₂ᶜ + Φ₂₂ʳ⁻¹a₂ʳ exactly
    (eq. (15)); the integral is the optional slow outer loop on f₂ᶜ (must be slow: see the core's
    stability bound).

    frame="surface": the trajectory is the robot body's pose relative to the contact frame C
    (fixed in the environment body, e.g. a circle drawn on a plate), tracked in C's coordinates;
    with constraint_feedforward=True the robot's constrained acceleration a₂ʳ = Φ₂₂ʳ(u_f − f₂ᶜ),
    from the f₂ᶜ measured by update_integral, is fed forward so that the relative motion obeys
    α̇ = α̇_des − S₁ᵀaᵉ (only the environment's own motion within the freedoms remains).

    trajectory: a Circle, a PoseReference or a fixed pose (4, 4); force (d,) the desired
    f₂ᶜ (its length is the contact's d); gains ≥ 0 (kp_rot, kd_rot default kp, kd); frame
    "world" or "surface"; constraint_feedforward needs frame="surface".

    Pickles as the core's state, with its run state (integral, measured_f2c,
    measured_transmission): the copy computes the same torques bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    def __new__(cls, trajectory: Union[Circle, PoseReference, _Pose], force: _Vec, kp: float, kd: float,
                 kp_rot: Optional[float] = None, kd_rot: Optional[float] = None, ki_force: float = 0.0,
                 force_rate: Optional[_Vec] = None, frame: str = "world",
                 constraint_feedforward: bool = False) -> "HybridController": ...
    @property
    def frame(self) -> str:
        """"world" or "surface": where the trajectory is expressed."""
    @property
    def constraint_feedforward(self) -> bool:
        """Whether the constraint-motion feedforward is on."""
    @property
    def measured_f2c(self) -> Optional[_F64]:
        """(d,) the last f₂ᶜ given to update_integral, or None."""
    @property
    def measured_transmission(self) -> _F64:
        """(6,) the last measured f_w − fʳ (zero for a rigid arm; the simulator sets it for a
        compliant wrist)."""
    @measured_transmission.setter
    def measured_transmission(self, value: _Vec) -> None: ...
    @property
    def d(self) -> int:
        """d, the number of force coordinates it regulates."""
    @property
    def integral(self) -> _F64:
        """(d,) the outer loop's integral."""
    @property
    def gains(self) -> Dict[str, float]:
        """The gains by name: kp, kd, kp_rot, kd_rot, ki_force."""
    def force_reference(self, t: float) -> _F64:
        """(d,) f2_d(t)."""
    def control(self, t: float, Phi_r: _Vec, b_r: _Vec, pose: _Pose, twist: _Vec, S_c: _Vec,
                T2: Optional[_Vec] = None, contact_frame: Optional[_Pose] = None,
                v_e: Optional[_Vec] = None) -> Dict[str, _F64]:
        """Eq. (13) at time ``t`` for the robot body's ``Phi_r`` (6, 6), ``b_r`` (6,), ``pose`` (4, 4) and
        twist ``[ṗ; ω]`` (6,) at P, and the contact's world ``S_c`` (6, 6 − d) and ``T2`` (6, d) (default:
        the fixed rule). For frame="surface": the contact frame's world pose ``contact_frame``
        (4, 4, default identity) and the environment body's twist ``v_e`` (6,) at P (default 0).
        Returns a dict: u_m (6 − d,), u_f (d,), f_r (6,), motion_error (6 − d,)."""
    def update_integral(self, t: float, dt: float, f2c: _Vec) -> None:
        """∫ += dt (f2_d(t) − f2c) for a measured f2c (d,), which is also kept for the
        constraint-motion feedforward."""

@final
class ContactRecord:
    """What a ContactSimulation recorded: a run of S steps has S + 1 rows, the initial state
    then the state after each step (the same convention as SimulationRecord); K below is the
    number of rows. Frozen; world coordinates, spatial 6-vectors at P.

    Pickles with every channel and its summary (kept as computed when the record was made),
    bit for bit."""

    def __reduce__(self) -> Tuple[object, ...]: ...

    d: int
    """d, the number of force coordinates f₂ᶜ."""
    t: _F64
    """(K,) time (s)."""
    q: _F64
    """(K, n) robot joint positions (rad or m)."""
    qd: _F64
    """(K, n) robot joint velocities (rad/s or m/s)."""
    env_q: _F64
    """(K, nq_e) environment positions: a free body's [p; quaternion w, x, y, z] (m, 1), a
    passive mechanism's joints (rad or m); none for a fixed environment."""
    env_v: _F64
    """(K, nv_e) environment velocities: a free body's twist [v; ω] (m/s, rad/s), a passive
    mechanism's joint velocities (rad/s or m/s)."""
    ee_q: _F64
    """(K, 7) compliant wrist: the end effector's [p_E; quaternion w, x, y, z] (m, 1); (K, 0)
    otherwise."""
    ee_v: _F64
    """(K, 6) compliant wrist: the end effector's twist [ṗ_E; ω_E] (m/s, rad/s); (K, 0)
    otherwise."""
    fc: _F64
    """(K, 6) fᶜ, the wrench of the robot on the environment at P (N, N·m; world)."""
    f2c: _F64
    """(K, d) f₂ᶜ, the contact's force coordinates (N or N·m)."""
    f_r: _F64
    """(K, 6) the commanded fʳ (eq. (13)) (N, N·m)."""
    applied: _F64
    """(K, 6) the wrench acting on the robot body (N, N·m): fʳ for a rigid arm, the wrist's
    spring-damper wrench for the compliant wrist."""
    motion_error: _F64
    """(K, 6 − d) the pose error within the freedoms, S_cᵀ e (m or rad)."""
    force_error: _F64
    """(K, d) f₂ᶜ − f2_d (N or N·m)."""
    drift: _F64
    """(K,) norm of the position-level contact error before each step's projection (m, rad)."""
    separated: npt.NDArray[np.bool_]
    """(K,) the unilateral condition fails at this step (pulls or tips)."""
    tipped: npt.NDArray[np.bool_]
    """(K,) a face with half-extents tips over at this step."""
    limits: npt.NDArray[np.uint8]
    """(K, n) per-joint limit flags, bits 1 = position outside [lower, upper], 2 = |q̇|
    beyond the velocity limit (4, torque clipped, is never set here)."""
    def limit_counts(self) -> Dict[str, npt.NDArray[np.int64]]:
        """Per-joint counts of the rows with each limit flag: a dict with the keys ``position``,
        ``velocity`` and ``torque``, each an (n,) int64 array (``torque`` stays zero: this
        simulator does not clip torques)."""
    def summary(self) -> Dict[str, Union[int, float, str, None]]:
        """The run in figures: a dict of peaks, RMS (sqrt of the mean square over the K rows) and
        final values, the same numbers as the core's ``ContactRunSummary`` and the summary that
        ``chaindyn simulate`` prints. The motion error is the norm of a row of ``motion_error``
        (m along translational freedoms, rad about rotational ones), the force error that of
        ``force_error`` (N, or N·m for moment coordinates).

        - ``steps`` (int): K, the rows summarised (row 0 the initial state); ``final_time_s`` (s).
        - ``max_motion_error``, ``rms_motion_error``, ``final_motion_error`` (m, rad).
        - ``max_force_error``, ``rms_force_error``, ``final_force_error`` (N, N·m).
        - ``max_force_ref`` (N, N·m): the peak commanded |f₂_d| (``f2c - force_error``).
        - ``max_drift`` (m, rad): the peak constraint error before projection.
        - ``separated_steps``, ``tipped_steps`` (int): rows with the contact separated / a face
          tipped; ``first_separation_s`` (s, or None): the time of the first separated row.
        - for ``X`` in ``position_limit``, ``velocity_limit``: ``X_steps`` (int): rows with a joint
          beyond that limit (the ``limits`` flags); ``X_joint`` (int or None): the column of the
          joint furthest beyond it, ``X_joint_name`` (str or None), ``X_joint_steps`` (int): its rows
          beyond, ``X_excess``: its largest excess (rad or m for a position, rad/s or m/s for a
          velocity; 0.0 when no joint was beyond).
        - ``robot_peak_velocity_pct`` (%), ``robot_peak_velocity_joint``,
          ``robot_min_position_margin`` (rad or m), ``robot_min_position_margin_joint``,
          ``robot_min_position_margin_unit``: how close the robot came to its limits, as
          ``SimulationRecord.summary()``'s ``arm1_…`` keys (no torque keys: the record holds no
          torque)."""
    def __len__(self) -> int: ...
    def to_dict(self) -> Dict[str, _F64]:
        """Every channel by name (the arrays themselves, not copies; e.g. for
        ``numpy.savez(path, **rec.to_dict())``)."""

@final
class ContactSimulation:
    """A rigid arm (its tool origin is P), or with `with_wrist` an arm carrying an end effector
    on a compliant wrist, in contact with an environment under a hybrid controller:
    fixed-step RK4 (or semi-implicit Euler) on [q; q̇; q_e; v_e], the robot body projected back
    onto the contact after each step (positions by Newton steps for point/face contacts and
    custom ones with a reference, velocities always).
    The simulation runs its own copy of the controller.

    q0, qd0 (n,); env_q0 (nq_e,) (required for a free body), env_v0 (nv_e,);
    integrator: "rk4" or "euler" (semi-implicit: v += h v̇, then q += h q̇(v));
    on_separation: "stop" (raise SeparationError) or "bilateral" (continue, marking the
    steps); posture: (q_rest (n,), kp, kd) null-space task for a redundant arm; limits:
    "report" (flag the rows with a joint beyond a limit in ``record.limits``) or "stop" (end
    the run at the first such row, raising LimitError); projection_iterations: the most
    Newton iterations of a projection, 1 to 10000. ValueError naming the argument;
    ModelError naming the joint, value and limit if q0 or qd0 (as given, or projected) is
    outside a position limit or beyond a velocity limit; DynamicsError if the initial state
    cannot be projected.

    Pickles, also mid-run, as the core's state: the arm, the wrist and its flange gains, the
    environment, the contact (with the reference a custom one was given here), the controller
    with its run state, the options, the state and the record; the copy continues bit for bit."""

    def __new__(cls, arm: Arm, environment: Environment, contact: Contact, controller: HybridController,
                 q0: _Vec, qd0: Optional[_Vec] = None, env_q0: Optional[_Vec] = None, env_v0: Optional[_Vec] = None,
                 dt: float = 1e-3, on_separation: str = "stop", project: bool = True,
                 posture: Optional[Tuple[_Vec, float, float]] = None, projection_tol: float = 1e-12,
                 projection_iterations: int = 10, integrator: str = "rk4", limits: str = "report") -> "ContactSimulation": ...
    def run(self, duration: float) -> ContactRecord:
        """Advance round(duration / dt) steps with the GIL released; returns the whole record.
        SeparationError (with .record, .time, .step, .force) when the contact separates;
        SimulationError (with .record, .time, the cause chained) on another failure. Refused
        before any step as ``Simulation.run`` refuses it: ValueError for a bad duration or
        more than 10¹² steps, MemoryError if the record would pass 8 GiB (run in shorter
        pieces, keeping what is needed of each record)."""
    def evaluate(self) -> Dict[str, _F64]:
        """Evaluate the current state without stepping: a dict with f2c (d,), fc (6,), a_r (6,),
        a_e (6,), u_m (6 − d,), u_f (d,), f_r (6,), motion_error (6 − d,), force_error (d,)."""
    @staticmethod
    def with_wrist(arm: Arm, wrist: CompliantWrist, environment: Environment, contact: Contact,
                   controller: HybridController, q0: _Vec, ee_pose: _Pose, qd0: Optional[_Vec] = None,
                   ee_twist: Optional[_Vec] = None, env_q0: Optional[_Vec] = None, env_v0: Optional[_Vec] = None,
                   flange_bandwidth: float = 100.0, flange_gains: Optional[_Vec] = None, dt: float = 1e-3,
                   on_separation: str = "stop", project: bool = True,
                   posture: Optional[Tuple[_Vec, float, float]] = None, projection_tol: float = 1e-12,
                   projection_iterations: int = 10, integrator: str = "rk4", limits: str = "report") -> "ContactSimulation":
        """An arm (its tool frame is the flange F) carrying an end effector on the compliant
        ``wrist``; the end effector (pose ``ee_pose`` (4, 4), twist ``ee_twist`` [ṗ_E; ω_E] (6,)) is
        the contacting body. The hybrid law commands the wrench on the end effector; the arm
        produces it with an operational-space controller of its flange tracking the wrist's
        flange target (critically damped, bandwidth ``flange_bandwidth`` rad/s, or
        ``flange_gains`` = (kp, kd, kp_rot, kd_rot)), measuring the wrist wrench. State
        [q; q̇; p_E; quaternion (w, x, y, z); v_E; q_e; v_e]. The arm starts at ``q0``, ``qd0``;
        use ``flange_reference()`` and ``set_arm_state()`` to start it at the flange target.
        Other arguments as for the rigid arm."""
    def flange_reference(self) -> Optional[Tuple[_F64, _F64, _F64]]:
        """The flange reference the arm behind the wrist tracks at the current state: (pose (4, 4),
        twist [ṗ; ω] (6,), classical acceleration (6,)); None for a rigid arm."""
    def set_arm_state(self, q: _Vec, qd: Optional[_Vec] = None) -> None:
        """Replace the arm's q, q̇ (n,) (a rigid arm is projected onto the contact); records nothing."""
    @property
    def integrator(self) -> str:
        """"rk4" or "euler" (semi-implicit)."""
    @property
    def has_wrist(self) -> bool:
        """True for the compliant-wrist robot (``with_wrist``)."""
    @property
    def time(self) -> float:
        """Simulated time (s)."""
    @property
    def steps(self) -> int:
        """Steps taken."""
    @property
    def dt(self) -> float:
        """The time step (s)."""
    @property
    def state(self) -> _F64:
        """(2n + nq_e + nv_e,) [q; q̇; q_e; v_e]; with a wrist (2n + 13 + nq_e + nv_e,)
        [q; q̇; p_E; quaternion; v_E; q_e; v_e]."""
    @property
    def record(self) -> ContactRecord:
        """The record so far (copied out on each access)."""
    @property
    def controller(self) -> HybridController:
        """A copy of the simulation's controller (with its integral)."""
    def __reduce__(self) -> Tuple[object, ...]: ...
