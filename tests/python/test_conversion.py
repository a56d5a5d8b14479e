"""Array-like inputs (lists, tuples, float32, ints, strided views) are converted; outputs
are fresh float64 numpy arrays of the documented shapes."""

import functools

import numpy as np
import pytest

import chaindyn
import robots

LOCKED = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03}


@functools.lru_cache(maxsize=None)
def panda():
    return chaindyn.Arm.from_urdf(str(robots.urdf_path(robots.PANDA)), "panda_hand", locked=LOCKED)


Q = np.array([0.1, -0.4, 0.3, -2.0, 0.2, 1.5, 0.7])
QD = np.array([0.5, -0.3, 0.2, 0.1, -0.6, 0.4, 0.9])
QDD = np.array([1.0, 0.5, -0.5, 0.2, 0.3, -1.0, 0.1])


def _forms(x):
    """The same vector as a list, a tuple, float32, a strided view and Fortran order."""
    f32 = x.astype(np.float32)
    wide = np.zeros(2 * x.size)
    wide[::2] = f32
    return {
        "list": [float(v) for v in f32],
        "tuple": tuple(float(v) for v in f32),
        "float32": f32,
        "strided": wide[::2],
        "float64": f32.astype(np.float64),
    }


@pytest.mark.parametrize("form", list(_forms(Q)))
def test_vector_forms(form):
    arm = panda()
    q, qd, qdd = (_forms(v)[form] for v in (Q, QD, QDD))
    q64, qd64, qdd64 = (np.asarray(_forms(v)["float64"]) for v in (Q, QD, QDD))
    for method, args, args64, shape in [
        ("fk", (q,), (q64,), (4, 4)),
        ("jacobian", (q,), (q64,), (6, 7)),
        ("jdot_qdot", (q, qd), (q64, qd64), (6,)),
        ("jdot_qdot_spatial", (q, qd), (q64, qd64), (6,)),
        ("rnea", (q, qd, qdd), (q64, qd64, qdd64), (7,)),
        ("mass_matrix", (q,), (q64,), (7, 7)),
        ("nonlinear_effects", (q, qd), (q64, qd64), (7,)),
        ("gravity_torques", (q,), (q64,), (7,)),
        ("forward_dynamics", (q, qd, qdd), (q64, qd64, qdd64), (7,)),
    ]:
        out = getattr(arm, method)(*args)
        assert isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == shape, method
        np.testing.assert_array_equal(out, getattr(arm, method)(*args64), err_msg=method)
    phi, b = arm.op_space(q, qd)
    assert phi.shape == (6, 6) and b.shape == (6,) and phi.dtype == b.dtype == np.float64
    assert isinstance(arm.kinetic_energy(q, qd), float)
    assert isinstance(arm.potential_energy(q), float)


def test_int_array():
    arm = panda()
    np.testing.assert_array_equal(arm.fk(np.zeros(7, dtype=np.int64)), arm.fk(np.zeros(7)))


def test_outputs_are_fresh_and_writable():
    arm = panda()
    M1 = arm.mass_matrix(Q)
    M1[:] = 0.0
    M2 = arm.mass_matrix(Q)
    assert np.all(np.diag(M2) > 0)
    np.testing.assert_array_equal(M2, M2.T)
    T = arm.fk(Q)
    T2 = arm.fk(np.zeros(7))
    assert not np.array_equal(T, T2)
    J1 = arm.jacobian(Q)
    J2 = arm.jacobian(np.zeros(7))
    assert not np.array_equal(J1, J2)


def test_pose_and_gravity_forms():
    path = str(robots.urdf_path(robots.PANDA))
    T = robots.pose((0.1, 0.2, 0.3), (0.3, -0.2, 0.1))
    a = chaindyn.Arm.from_urdf(path, "panda_hand", locked=LOCKED, base_pose=T,
                               tool_pose=np.asfortranarray(T), gravity=np.array([0.0, 0.0, -9.81]))
    b = chaindyn.Arm.from_urdf(path, "panda_hand", locked=LOCKED, base_pose=T.tolist(),
                               tool_pose=T, gravity=[0, 0, -9.81])
    np.testing.assert_array_equal(a.fk(Q), b.fk(Q))
    assert a.base_pose.shape == (4, 4) and a.base_pose.dtype == np.float64
    np.testing.assert_array_equal(a.base_pose, T)
    np.testing.assert_array_equal(a.gravity, [0.0, 0.0, -9.81])
    # An integer-valued locked value is accepted.
    chaindyn.Arm.from_urdf(path, "panda_hand", locked={"panda_finger_joint1": 0, "panda_finger_joint2": 0})


def test_attributes_and_repr():
    arm = panda()
    assert arm.dof == 7
    assert list(arm.joint_names) == [f"panda_joint{i}" for i in range(1, 8)]
    assert "panda_hand" in arm.link_names
    poses = arm.link_poses(Q)
    np.testing.assert_array_equal(poses["panda_hand"], arm.link_pose(Q, "panda_hand"))
    r = repr(arm)
    assert "Arm" in r and "dof=7" in r and "panda_hand" in r
