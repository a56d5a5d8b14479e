"""chaindyn: rigid-body dynamics of robot arms loaded from URDF.

Conventions (MODEL.md §1): 6-vectors are ordered [linear; angular]; Jacobians are
world-aligned at the frame origin (Pinocchio's LOCAL_WORLD_ALIGNED); J̇q̇ is the classical
acceleration bias unless a name says "spatial". Arrays are float64 numpy arrays; poses are
4×4 homogeneous matrices.

>>> arm = chaindyn.Arm.from_urdf("panda.urdf", "panda_hand",
...                              locked={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
>>> arm.mass_matrix(q)          # (7, 7)
"""

from ._chaindyn import Arm, ChaindynError, DynamicsError, ModelError, __version__

__all__ = ["Arm", "ChaindynError", "ModelError", "DynamicsError", "__version__"]
