"""Type stubs of the compiled module ``chaindyn._chaindyn`` (re-exported by ``chaindyn``).

n is ``Arm.dof``. Every array argument accepts any float64-convertible array-like (lists,
tuples, float32 or integer arrays); a wrong shape or length, or a non-finite entry, raises
``ValueError`` naming the argument (``"q: expected length 7, got 6"``). Results are fresh
float64 numpy arrays.
"""

from os import PathLike
from typing import Dict, List, Mapping, Optional, Tuple, Union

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
    (massless chain). The message names the offending element."""

class DynamicsError(ChaindynError):
    """A numerical failure at a given state (a mass matrix that is not positive definite)."""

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
