"""Comparison of chaindyn against the Pinocchio reference (:mod:`pinref`)."""

from __future__ import annotations

from typing import Dict, List, Tuple

import numpy as np

RTOL = 1e-9   # relative to the reference array's norm
ATOL = 1e-10  # absolute

# quantity -> (max abs error, max of error / tolerance, where)
MAX_ERRORS: Dict[str, Tuple[float, float, str]] = {}

QUANTITIES = [
    "fk", "link_poses", "jacobian", "jdot_qdot", "jdot_qdot_spatial", "rnea", "mass_matrix",
    "nonlinear_effects", "gravity_torques", "forward_dynamics", "op_space_phi", "op_space_b",
    "kinetic_energy", "potential_energy",
]


def _record(qty: str, abs_err: float, rel_err: float, where: str) -> None:
    old = MAX_ERRORS.get(qty)
    if old is None or rel_err > old[1]:
        MAX_ERRORS[qty] = (abs_err, rel_err, where)


def close(qty: str, got, ref, where: str, rtol: float = RTOL, atol: float = ATOL) -> str:
    """'' if ``got`` matches ``ref`` within tolerance (max abs error ≤ max(rtol ‖ref‖, atol)),
    else a description of the mismatch."""
    got = np.asarray(got, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if got.shape != ref.shape:
        return f"{qty} at {where}: shape {got.shape}, expected {ref.shape}"
    if not np.all(np.isfinite(got)):
        return f"{qty} at {where}: non-finite output {got}"
    err = float(np.max(np.abs(got - ref))) if got.size else 0.0
    scale = float(np.linalg.norm(ref))
    tol = max(rtol * scale, atol)
    _record(qty, err, err / tol, where)
    if err <= tol:
        return ""
    return (f"{qty} at {where}: max abs error {err:.3e} (reference norm {scale:.3e}, "
            f"tolerance {tol:.1e})\n  got {got.tolist()}\n  ref {ref.tolist()}")


def random_states(rng: np.random.Generator, lower, upper, n: int):
    """``n`` states (q, qd, qdd, tau): q uniform within the limits clipped to [-π, π]."""
    lo = np.maximum(np.asarray(lower, dtype=float), -np.pi)
    hi = np.minimum(np.asarray(upper, dtype=float), np.pi)
    dof = lo.size
    out = []
    for _ in range(n):
        q = rng.uniform(lo, hi)
        qd = rng.normal(scale=1.5, size=dof)
        qdd = rng.normal(scale=3.0, size=dof)
        tau = rng.normal(scale=10.0, size=dof)
        out.append((q, qd, qdd, tau))
    return out


def compare(qty: str, arm, ref, states, label: str) -> List[str]:
    """Compare one quantity over all states; the list of mismatches (empty if all agree)."""
    failures: List[str] = []
    for k, (q, qd, qdd, tau) in enumerate(states):
        where = f"{label} state {k}"
        if qty == "fk":
            pairs = [(arm.fk(q), ref.fk(q))]
        elif qty == "link_poses":
            poses = arm.link_poses(q)
            assert set(poses) == set(arm.link_names)
            pairs = []
            for name, T in poses.items():
                assert ref.has_link(name), f"chaindyn link {name!r} is not a link of the URDF"
                pairs.append((T, ref.link_pose(q, name)))
                pairs.append((arm.link_pose(q, name), ref.link_pose(q, name)))
        elif qty == "jacobian":
            pairs = [(arm.jacobian(q), ref.jacobian(q))]
        elif qty == "jdot_qdot":
            pairs = [(arm.jdot_qdot(q, qd), ref.jdot_qdot(q, qd))]
        elif qty == "jdot_qdot_spatial":
            pairs = [(arm.jdot_qdot_spatial(q, qd), ref.jdot_qdot_spatial(q, qd))]
        elif qty == "rnea":
            pairs = [(arm.rnea(q, qd, qdd), ref.rnea(q, qd, qdd))]
        elif qty == "mass_matrix":
            pairs = [(arm.mass_matrix(q), ref.mass_matrix(q))]
        elif qty == "nonlinear_effects":
            pairs = [(arm.nonlinear_effects(q, qd), ref.nonlinear_effects(q, qd))]
        elif qty == "gravity_torques":
            pairs = [(arm.gravity_torques(q), ref.gravity_torques(q))]
        elif qty == "forward_dynamics":
            pairs = [(arm.forward_dynamics(q, qd, tau), ref.forward_dynamics(q, qd, tau))]
        elif qty == "op_space_phi":
            pairs = [(arm.op_space(q, qd)[0], ref.op_space(q, qd)[0])]
        elif qty == "op_space_b":
            pairs = [(arm.op_space(q, qd)[1], ref.op_space(q, qd)[1])]
        elif qty == "kinetic_energy":
            pairs = [(arm.kinetic_energy(q, qd), ref.kinetic_energy(q, qd))]
        elif qty == "potential_energy":
            pairs = [(arm.potential_energy(q), ref.potential_energy(q))]
        else:
            raise KeyError(qty)
        for got, want in pairs:
            msg = close(qty, got, want, where)
            if msg:
                failures.append(msg)
    return failures
