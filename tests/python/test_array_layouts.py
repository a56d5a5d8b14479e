"""Array layouts at every kind of entry point that takes arrays.

The bindings read a float64 ndarray in place where they can (a fast path that reads numpy's
array struct directly: native byte order, one dimension, the right length, any stride) and
convert anything else through numpy. Each layout below — byte-swapped (`>f8`), reversed
(negative strides), broadcast (stride 0), strided slices, Fortran order, unaligned data,
read-only, an ndarray subclass — must give exactly what a C-contiguous float64 copy of the
same values gives: the same output bytes, or the same exception with the same message. A 0-d
array or an empty one where a vector is expected is a clear `ValueError`.

Entry points, one of each kind: single-state vectors (`Arm.rnea`, `Arm.fk`,
`Arm.forward_dynamics`, `Environment.derivative`), (B, n) batches (`Arm.*_batch`), 4 × 4
poses (`Contact.geometry`, `Environment.fixed`, `CompliantWrist.flange_target`, `Arm` base
pose), (6,) wrenches and twists (`ChangeOfBasis.force_coords`, `Contact.sdot_alpha`,
`CompliantWrist.terms`), 6 × 6 matrices and (6, k) bases (`ChangeOfBasis`,
`contact_force`).
"""

from __future__ import annotations

import functools
import struct

import numpy as np
import pytest

import chaindyn
import robots

LOCKED = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03}
Q = np.array([0.1, -0.4, 0.3, -2.0, 0.2, 1.5, 0.7])
QD = np.array([0.5, -0.3, 0.2, 0.1, -0.6, 0.4, 0.9])
QDD = np.array([1.0, 0.5, -0.5, 0.2, 0.3, -1.0, 0.1])


@functools.lru_cache(maxsize=None)
def panda():
    return chaindyn.Arm.from_urdf(str(robots.urdf_path(robots.PANDA)), "panda_hand", locked=LOCKED)


class Sub(np.ndarray):
    """An ndarray subclass (the fast path's exact-type test fails; the subclass test passes)."""


def c_copy(x):
    """A C-contiguous, native, writable float64 copy of the same values (any dimension)."""
    return np.array(x, dtype=np.float64, order="C", copy=True)


def unaligned(x):
    """The same values in a buffer that starts one byte past an 8-byte boundary."""
    x = c_copy(x)
    buf = np.zeros(x.nbytes + 1, dtype=np.uint8)
    out = np.frombuffer(buf.data, dtype=np.float64, count=x.size, offset=1).reshape(x.shape)
    out[...] = x
    assert not out.flags.aligned
    return out


def reversed_view(x):
    """A view with negative strides on every axis whose values are those of `x`."""
    flip = (slice(None, None, -1),) * x.ndim
    return np.ascontiguousarray(x[flip])[flip]


def strided_view(x):
    """A view of every other element on every axis of a larger array."""
    big = np.zeros(tuple(2 * s for s in x.shape))
    every_other = (slice(None, None, 2),) * x.ndim
    big[every_other] = x
    return big[every_other]


def read_only(x):
    out = c_copy(x)
    out.setflags(write=False)
    return out


LAYOUTS = {
    "byteswapped": lambda x: c_copy(x).astype(">f8"),
    "reversed": reversed_view,
    "strided": strided_view,
    "fortran": lambda x: np.asfortranarray(c_copy(x)),
    "broadcast_view": lambda x: np.broadcast_to(c_copy(x)[None], (3,) + np.shape(x))[1],
    "unaligned": unaligned,
    "read_only": read_only,
    "subclass": lambda x: c_copy(x).view(Sub),
    "float32_exact": lambda x: c_copy(x).astype(np.float32),
}


def exact_in_float32(x):
    return np.array_equal(np.asarray(x, dtype=np.float32).astype(np.float64), np.asarray(x))


def fingerprint(result):
    """What must match bit for bit: arrays by dtype, shape, C order and bytes."""
    if isinstance(result, np.ndarray):
        assert result.dtype == np.float64 and result.flags.c_contiguous and result.flags.writeable
        return ("array", result.shape, result.tobytes())
    if isinstance(result, (tuple, list)):
        return tuple(fingerprint(r) for r in result)
    if isinstance(result, dict):
        return tuple((k, fingerprint(v)) for k, v in sorted(result.items()))
    if isinstance(result, float):
        return ("float", struct.pack("<d", result))
    if result is None:
        return None
    raise TypeError(f"no fingerprint for {type(result)}")


def outcome(call, args):
    """The fingerprint of `call(*args)`, or the exception's type and message."""
    try:
        return ("ok", fingerprint(call(*args)))
    except Exception as e:  # noqa: BLE001 (the exception is what is compared)
        return ("raised", type(e), str(e))


def assert_same_as_c_copy(call, args, layout):
    """`call` on the arguments in `layout` (every array argument) gives exactly what it gives
    on C-contiguous copies."""
    want = outcome(call, [c_copy(a) for a in args])
    got = outcome(call, [LAYOUTS[layout](a) for a in args])
    assert got == want, f"{layout}: {got[:2]} != {want[:2]}"
    return want


# --- the entry points: (name, call, argument arrays, whether they succeed) ---------------

GRAVITY = np.array([0.0, 0.0, -9.81])
K_WRIST = np.diag([3e4, 3e4, 5e4, 300.0, 300.0, 200.0])
I_WRIST = np.array([[2e-3, 1e-4, 0], [1e-4, 2.5e-3, 0], [0, 0, 1.5e-3]])


def rot_z(a, p=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    T[:3, 3] = p
    return T


POSE = rot_z(0.3, (0.5, -0.1, 0.25))
POSE_EXACT = np.array([[0.0, -1.0, 0.0, 0.5], [1.0, 0.0, 0.0, -0.125], [0.0, 0.0, 1.0, 0.25], [0.0, 0.0, 0.0, 1.0]])
WRENCH = np.array([1.5, -2.0, 30.0, 0.1, -0.2, 0.05])
TWIST = np.array([0.1, 0.2, -0.3, 0.5, -0.4, 0.25])
PHI = np.diag([2.0, 3.0, 4.0, 50.0, 60.0, 70.0]) + 0.1
SC = np.eye(6)[:, [0, 1, 3, 4, 5]]


def wrist():
    return chaindyn.CompliantWrist(0.8, [0.0, 0.01, -0.03], I_WRIST, K_WRIST, 0.01 * K_WRIST, rot_z(0.0, (0, 0, 0.05)), GRAVITY)


def free_body():
    return chaindyn.Environment.free_body(2.0, np.zeros(3), np.eye(3) * 0.1, GRAVITY)


def base_pose_fk(pose, q):
    arm = chaindyn.Arm.from_urdf(str(robots.urdf_path(robots.PANDA)), "panda_hand", locked=LOCKED, base_pose=pose)
    return arm.fk(q)


ENV_Q = chaindyn.Environment.free_body_state(POSE)

ENTRY_POINTS = {
    # single-state vectors
    "Arm.rnea": (lambda q, qd, qdd: panda().rnea(q, qd, qdd), (Q, QD, QDD)),
    "Arm.fk": (lambda q: panda().fk(q), (Q,)),
    "Arm.forward_dynamics": (lambda q, qd, tau: panda().forward_dynamics(q, qd, tau), (Q, QD, QDD)),
    "Environment.derivative": (lambda q, v, p, fc: free_body().derivative(q, v, p, fc), (ENV_Q, TWIST, np.array([0.5, 0.0, 0.3]), WRENCH)),
    # (B, n) batches
    "Arm.rnea_batch": (lambda q, qd, qdd: panda().rnea_batch(q, qd, qdd), (np.stack([Q, QD, QDD]), np.stack([QD, QDD, Q]), np.stack([QDD, Q, QD]))),
    "Arm.mass_matrix_batch": (lambda q: panda().mass_matrix_batch(q), (np.stack([Q, QD]),)),
    "Arm.forward_dynamics_batch": (lambda q, qd, tau: panda().forward_dynamics_batch(q, qd, tau, threads=1), (np.stack([Q, QD]), np.stack([QD, Q]), np.stack([QDD, QDD]))),
    # 4 x 4 poses
    "Contact.geometry": (lambda x: chaindyn.Contact.face(surface=rot_z(0.1)).geometry(x), (POSE,)),
    "Environment.fixed": (lambda x: chaindyn.Environment.fixed(x).body_pose(), (POSE,)),
    "CompliantWrist.flange_target": (lambda f, x: wrist().flange_target(f, x), (WRENCH, POSE)),
    "Arm(base_pose)": (base_pose_fk, (POSE, Q)),
    # (6,) wrenches and twists
    "ChangeOfBasis.force_coords": (lambda f: chaindyn.ChangeOfBasis(PHI, SC).force_coords(f), (WRENCH,)),
    "Contact.sdot_alpha": (lambda x, v_r, v_e: chaindyn.Contact.point().sdot_alpha(x, v_r, v_e), (POSE, TWIST, WRENCH)),
    "CompliantWrist.terms": (lambda x, v: wrist().terms(x, v), (POSE, TWIST)),
    # (6, 6) matrices and (6, k) bases
    "ChangeOfBasis": (lambda phi, sc: chaindyn.ChangeOfBasis(phi, sc).Xf, (PHI, SC)),
    "contact_force": (lambda phi_r, b_r, f_r, phi_e, sc, sa: chaindyn.contact_force(phi_r, b_r, f_r, phi_e, b_r, sc, sa), (PHI, TWIST, WRENCH, 2.0 * PHI, SC, np.zeros(6))),
}


@pytest.mark.parametrize("layout", list(LAYOUTS))
@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
def test_layout_gives_the_c_copy_result(entry, layout):
    call, args = ENTRY_POINTS[entry]
    if layout == "float32_exact":
        # float32 converts exactly only values that float32 holds exactly (and a rounded
        # rotation is no longer orthonormal: poses take a quarter turn).
        args = tuple(POSE_EXACT if np.shape(a) == (4, 4) else np.asarray(a, dtype=np.float32).astype(np.float64) for a in args)
        assert all(exact_in_float32(a) for a in args)
    want = assert_same_as_c_copy(call, args, layout)
    # The reference itself succeeds: the layouts are compared on real results.
    assert want[0] == "ok", want


# --- stride 0 (np.broadcast_to from fewer elements) --------------------------------------


def test_broadcast_scalar_to_a_state_vector():
    arm = panda()
    q = np.broadcast_to(0.3, (7,))
    qd = np.broadcast_to(-0.2, (7,))
    assert q.strides == (0,)
    for method, args in [("rnea", (q, qd, qd)), ("fk", (q,)), ("forward_dynamics", (q, qd, q)), ("mass_matrix", (q,))]:
        want = fingerprint(getattr(arm, method)(*[c_copy(a) for a in args]))
        assert fingerprint(getattr(arm, method)(*args)) == want, method


def test_broadcast_row_to_a_batch():
    arm = panda()
    q = np.broadcast_to(Q, (4, 7))
    qd = np.broadcast_to(QD, (4, 7))
    assert q.strides == (0, 8)
    for method, args in [("rnea_batch", (q, qd, qd)), ("mass_matrix_batch", (q,)), ("forward_dynamics_batch", (q, qd, q))]:
        want = fingerprint(getattr(arm, method)(*[c_copy(a) for a in args]))
        assert fingerprint(getattr(arm, method)(*args)) == want, method
    # And a column broadcast (stride 0 along the joints).
    col = np.broadcast_to(np.array([[0.1], [0.2], [-0.3]]), (3, 7))
    assert fingerprint(arm.rnea_batch(col, col, col)) == fingerprint(arm.rnea_batch(*[c_copy(col)] * 3))


def test_broadcast_wrench_and_pose():
    cb = chaindyn.ChangeOfBasis(PHI, SC)
    f = np.broadcast_to(2.5, (6,))
    assert fingerprint(cb.force_coords(f)) == fingerprint(cb.force_coords(c_copy(f)))
    # A pose whose rows are one row repeated is not a rigid transform: the same error.
    bad = np.broadcast_to(POSE[0], (4, 4))
    for call in (lambda x: chaindyn.Environment.fixed(x), lambda x: chaindyn.Contact.point().geometry(x)):
        assert outcome(call, [bad]) == outcome(call, [c_copy(bad)])
        with pytest.raises(ValueError, match="not a rigid transform"):
            call(bad)


# --- 0-d and empty arrays ----------------------------------------------------------------


@pytest.mark.parametrize("layout", ["c", "byteswapped", "read_only"])
def test_zero_d_and_empty_vectors_are_clear_errors(layout):
    arm = panda()
    make = (lambda x: c_copy(x)) if layout == "c" else LAYOUTS[layout]
    with pytest.raises(ValueError, match=r"^q: expected a 1-D array of length 7, got shape \(\) \(a scalar\)$"):
        arm.rnea(make(np.array(0.3)), QD, QDD)
    with pytest.raises(ValueError, match=r"^qd: expected length 7, got 0$"):
        arm.rnea(Q, make(np.zeros(0)), QDD)
    with pytest.raises(ValueError, match=r"^f: expected length 6, got 0$"):
        chaindyn.ChangeOfBasis(PHI, SC).force_coords(make(np.zeros(0)))
    with pytest.raises(ValueError, match=r"^body_pose: expected a 4x4 homogeneous matrix, got shape \(\) \(a scalar\)$"):
        chaindyn.Contact.point().geometry(make(np.array(1.0)))
    with pytest.raises(ValueError, match=r"^body_pose: expected a 4x4 homogeneous matrix, got shape \(0, 4\)$"):
        chaindyn.Contact.point().geometry(make(np.zeros((0, 4))))
    with pytest.raises(ValueError, match=r"^q: expected shape \(B, 7\), got \(\) \(a scalar\)$"):
        arm.rnea_batch(make(np.array(0.3)), make(np.array(0.3)), make(np.array(0.3)))


@pytest.mark.parametrize("layout", ["byteswapped", "fortran", "reversed", "read_only"])
def test_empty_batches(layout):
    arm = panda()
    empty = LAYOUTS[layout](np.zeros((0, 7)))
    for method, args, shape in [("rnea_batch", (empty,) * 3, (0, 7)), ("mass_matrix_batch", (empty,), (0, 7, 7)), ("forward_dynamics_batch", (empty,) * 3, (0, 7))]:
        out = getattr(arm, method)(*args)
        assert out.shape == shape and out.dtype == np.float64, method
    with pytest.raises(ValueError, match=r"^q: expected shape \(B, 7\), got \(0, 6\)$"):
        arm.rnea_batch(LAYOUTS[layout](np.zeros((0, 6))), empty, empty)


# --- the fast path's refusals go to the generic conversion ---------------------------------


def test_wrong_length_and_dimension_in_every_layout():
    arm = panda()
    for layout, make in LAYOUTS.items():
        if layout == "float32_exact":
            continue
        with pytest.raises(ValueError, match=r"^q: expected length 7, got 6$"):
            arm.rnea(make(Q[:6]), QD, QDD)
        with pytest.raises(ValueError, match=r"^q: expected a 1-D array of length 7, got shape \(1, 7\)$"):
            arm.rnea(make(Q[None]), QD, QDD)


def test_non_finite_entry_named_in_every_layout():
    arm = panda()
    bad = QD.copy()
    bad[3] = np.nan
    for layout, make in LAYOUTS.items():
        if layout == "float32_exact":
            continue
        with pytest.raises(ValueError, match=r"^qd contains a non-finite value \(NaN at index 3\)$"):
            arm.rnea(Q, make(bad), QDD)
        rows = np.stack([Q, bad])
        with pytest.raises(ValueError, match=r"^qd contains a non-finite value \(NaN at row 1, column 3\)$"):
            arm.rnea_batch(np.stack([Q, Q]), make(rows), np.stack([Q, Q]))


def test_inputs_are_not_modified():
    arm = panda()
    for layout, make in LAYOUTS.items():
        q = make(Q)
        before = np.array(q, copy=True)
        arm.rnea(q, q, q)
        arm.rnea_batch(make(np.stack([Q, QD])), make(np.stack([Q, QD])), make(np.stack([Q, QD])))
        assert np.array_equal(q, before) and q.dtype == before.dtype, layout
