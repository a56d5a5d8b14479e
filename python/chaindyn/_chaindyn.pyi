"""Type stubs of the compiled module ``chaindyn._chaindyn`` (re-exported by ``chaindyn``).

n is ``Arm.dof``; for a ``DualArm``, N12 = N1 + N2 is ``DualArm.dof`` and k = N12 − 6 its
``chain_dof``. Every array argument accepts any float64-convertible array-like (lists,
tuples, float32 or integer arrays); a wrong shape or length, or a non-finite entry, raises
``ValueError`` naming the argument (``"q: expected length 7, got 6"``). Results are fresh
float64 numpy arrays.
"""

from os import PathLike
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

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
    singular in a common direction) or a projection onto the closed chain that does not
    converge (the message gives the closure error and the iterations)."""

class Arm:
    """A serial chain from a base link to a tip link of a URDF: revolute, continuous and
    prismatic joints; fixed and locked joints folded into their parent body; everything
    rigidly attached to a moving body (a hand, locked fingers) carried along.

    Holds the immutable model and its workspace; methods are not re-entrant."""

    @classmethod
    def from_urdf(
        cls,
        path: Union[str, PathLike[str]],
        tip_link: str,
        base_link: Optional[str] = None,
        base_pose: Optional[_Pose] = None,
        tool_pose: Optional[_Pose] = None,
        locked: Optional[Mapping[str, float]] = None,
        gravity: Optional[_Vec] = (0.0, 0.0, -9.81),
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
        gravity: Optional[_Vec] = (0.0, 0.0, -9.81),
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
    def base_link(self) -> str: ...
    @property
    def tip_link(self) -> str: ...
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
        """(6,) spatial bias at the tool origin, world-aligned: [p̈ − ω × ṗ; ω̇] at q̈ = 0."""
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
    def op_space(self, q: _Vec, qd: _Vec) -> Tuple[_F64, _F64]:
        """Operational space at the tool origin (MODEL.md §6, spatial, world-aligned):
        Φ = J D⁻¹ Jᵀ (6, 6) and b = (J̇q̇)_spatial − J D⁻¹ C (6,), so that the tool's spatial
        acceleration under τ = C + Jᵀ f is Φ f + b. Raises DynamicsError if D is singular."""
    def kinetic_energy(self, q: _Vec, qd: _Vec) -> float:
        """½ q̇ᵀ D q̇."""
    def potential_energy(self, q: _Vec) -> float:
        """−Σ mᵢ gᵀ cᵢ over the moving bodies (zero at the world origin)."""


# --- closed chain: two arms holding one rigid object (MODEL.md §2–§4, §7) -----------------

class RigidObject:
    """A rigid object held by two arms. Frozen.

    mass: kg, > 0. inertia: (3, 3) rotational inertia about the centre of mass in the object
    frame (whose origin is the centre of mass): symmetric positive definite, principal
    moments satisfying the triangle inequality. grasp_poses: a sequence of two (4, 4) poses
    of the grasp frames in the object frame; arm i's tool frame coincides with grasp frame i.

    A wrong shape or a non-finite entry raises ValueError naming the argument
    (``inertia``, ``grasp_poses[1]``); a non-physical mass or inertia, or a grasp pose that
    is not a rigid transform, raises ModelError (a ValueError) with the core's message."""

    def __init__(self, mass: float, inertia: npt.ArrayLike, grasp_poses: Sequence[_Pose]) -> None: ...
    @property
    def mass(self) -> float: ...
    @property
    def inertia(self) -> _F64:
        """(3, 3) about the centre of mass, object frame."""
    @property
    def grasp_poses(self) -> List[_F64]:
        """The two (4, 4) grasp poses in the object frame."""

class DualArmTerms:
    """The closed-chain terms at a state (``DualArm.terms``). Frozen; world coordinates,
    6-vectors [linear; angular], object quantities about its centre of mass."""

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

class DualArmDynamics:
    """Closed-chain forward dynamics at a state (``DualArm.forward_dynamics``). Frozen."""

    qdd: _F64
    """(N12,) joint accelerations."""
    eps: _F64
    """(6,) internal wrench ε at the centre of mass: ε = L2 f2 − c2 Y."""
    Y: _F64
    """(6,) object wrench Λ v̇_c + h_c = L1 f1 + L2 f2."""
    f1: _F64
    """(6,) wrench arm 1's tool exerts on the object, at the tool origin, world
    coordinates [force; torque]: f1 = L1⁻¹ (c1 Y − ε)."""
    f2: _F64
    """(6,) the same for arm 2: f2 = L2⁻¹ (c2 Y + ε)."""

class DualArmReduction:
    """A choice of pseudovelocities ν = B q̇ evaluated at a state (``DualArm.reduction``),
    MODEL.md §4. Frozen. Pass it to ``DualArm.reduced_forward_dynamics``."""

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

class DualArm:
    """Two arms rigidly holding one rigid object (Unseren's closed chain, MODEL.md §2–§4):
    q = [q1; q2] (N12,), load distribution c1 ∈ [0, 1], c2 = 1 − c1. Holds copies of both
    arms' models and of the object; methods are not re-entrant.

    Array arguments are checked as for ``Arm`` (ValueError naming the argument). Errors of
    the core: ModelError (a ValueError) for a bad description or input (c1 outside [0, 1],
    arms with different gravity, a B that does not complement A*), DynamicsError at a state
    where A* has rank < 6 (message names the rank), an arm's mass matrix is singular, or the
    projection does not converge."""

    def __init__(self, arm1: Arm, arm2: Arm, obj: RigidObject, c1: float = 0.5) -> None:
        """arm1, arm2: their tool frames are the object's grasp frames 1 and 2 (both arms
        must have the same gravity). Raises ModelError if c1 is outside [0, 1]."""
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
    def inertia_matrix(self, q: _Vec, qd: _Vec, d: _Vec = (1.0, 0.0)) -> _F64:
        """(N12, N12) eq. (8) for weights d = (d1, d2) (normally d1 + d2 = 1): block (i, j)
        = Dᵢ δᵢⱼ + cᵢ dⱼ J'ᵢᵀ Λ J'ⱼ. Symmetric only for d = (c1, c2) (then D_star); the default
        d = (1, 0) is the asymmetric matrix of eq. (4)."""
    def forward_dynamics(self, q: _Vec, qd: _Vec, tau: _Vec) -> DualArmDynamics:
        """Given τ (N12,), q̈ and ε from the KKT system of MODEL.md §3 (Schur complement), and
        Y, f1, f2. The state should be consistent (closed chain, A* q̇ = 0). Raises
        DynamicsError if A* has rank < 6 or an arm's mass matrix is singular."""
    def reduction(
        self,
        q: _Vec,
        qd: _Vec,
        kind: Optional[str] = None,
        B: Optional[npt.ArrayLike] = None,
        B_dot_qd: Optional[_Vec] = None,
        selection: Optional[Sequence[int]] = None,
    ) -> DualArmReduction:
        """Pseudovelocities at (q, q̇) (MODEL.md §4):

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
    def closure_error(self, q: _Vec) -> _F64:
        """(6,) arm 2's tool pose against its grasp frame on the object carried by arm 1:
        [p_E2 − p_d; log(R_E2 R_dᵀ)], world coordinates. Zero on the closed chain."""
    def project(self, q: _Vec, tol: float = 1e-12, max_iterations: int = 50) -> _F64:
        """(N12,) q moved onto the closed chain by Newton iterations (minimum-norm steps)
        until ‖closure_error‖ ≤ tol; a new array (q is not modified). Raises DynamicsError if
        it does not converge in max_iterations or A* loses rank on the way."""
    def project_velocity(self, q: _Vec, qd: _Vec) -> _F64:
        """(N12,) minimum-norm projection of q̇ onto A* q̇ = 0 at q; a new array. Raises
        DynamicsError if A* has rank < 6."""
