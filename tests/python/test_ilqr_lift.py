"""The worked optimisation of docs/derivatives.md §10, run as the example runs it
(examples/ilqr_lift.py): iLQR on the step Jacobians finds a minimum-effort lift of the default
box by 0.2 m in 1.5 s, and its replay on the simulator passes the run's checks.

Asserted: the solver converged (every accepted iteration lowers the cost, the last by less than
the example's tolerance, and the gradient on the torques not held at a bound fell below 1 % of
the first linearisation's); the box ends within 2 mm and 0.1° of the goal pose and at rest
(below 5 mm/s); every torque stays inside its effort limit (none clipped, none above the
solver's bound of 95 %); the replay passes every check of its summary (the internal-wrench
check against the plan's internal wrench, docs/derivatives.md §10), and its effort is reported
against the decoupled minimum-jerk lift's, well below it.
"""

from __future__ import annotations

import importlib.util
import pathlib
import re
import sys

import numpy as np

import chaindyn

EXAMPLE = pathlib.Path(__file__).resolve().parents[2] / "examples" / "ilqr_lift.py"


def _example():
    spec = importlib.util.spec_from_file_location("ilqr_lift", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # the example's dataclass looks its module up
    spec.loader.exec_module(module)
    return module


def test_the_minimum_effort_lift_converges_and_its_replay_passes_the_checks(capsys):
    ex = _example()
    lift, reference, result, rec = ex.main(verbose=False)
    K, dt = lift.steps, lift.dt
    assert (K, dt) == (300, 0.005)
    # Converged.
    costs = np.array(result.costs)
    assert np.all(np.diff(costs) < 0), costs
    assert (costs[-2] - costs[-1]) / costs[-2] < ex.TOLERANCE
    assert result.iterations < ex.MAX_ITERATIONS
    assert result.gradient < 1e-2, result.gradient
    # The replay is the solution: the box at the goal, at rest.
    final = rec.object_pose[-1]
    assert np.linalg.norm(final[:3, 3] - result.goal[:3, 3]) < 2e-3
    angle = np.degrees(np.linalg.norm(ex.log3(final[:3, :3] @ result.goal[:3, :3].T)))
    assert angle < 0.1, angle
    assert np.linalg.norm(rec.object_twist[-1][:3]) < 5e-3
    assert abs(final[2, 3] - reference.object_pose[0][2, 3] - 0.2) < 2e-3
    # Torques inside the limits: the commands within the solver's bounds, none clipped.
    assert np.all(np.abs(result.u) <= result.bounds * (1 + 1e-9))
    summary = rec.summary()
    assert summary["saturated_steps"] == 0
    assert summary["position_limit_steps"] == 0 and summary["velocity_limit_steps"] == 0
    for arm in ("arm1", "arm2"):
        # The record's torque is the command less the joint damping (0.003 N·m·s/rad).
        assert summary[f"{arm}_peak_torque_pct"] <= 95.5
    # The run's checks, as `chaindyn simulate --strict` makes them: all pass. The replay
    # reports the plan's internal wrench as its ε_d, so that max_eps_error bounds how far the
    # run's is from the plan's; without it (ε_d = 0) that check fails, as the least-effort
    # lift squeezes the box to keep joint 6 inside its bound.
    text = chaindyn.format_summary(summary)
    checks = text.strip().splitlines()[-1]
    assert re.fullmatch(r"\s*checks: all 8 passed", checks), text
    assert np.max(np.abs(rec.eps - rec.eps_ref)) < 0.05  # N, N·m: the replay is not the rollout bit for bit
    assert 20.0 < np.max(np.linalg.norm(rec.eps[:, :3], axis=1)) < 200.0
    assert summary["max_closure_error_m"] < 1e-6 and summary["max_closure_error_rad"] < 1e-6
    assert reference.summary()["saturated_steps"] == 0
    assert "checks: all 8 passed" in chaindyn.format_summary(reference.summary())
    # The effort against the decoupled minimum-jerk lift's (the same measure).
    ours, theirs = ex.effort(rec, K, dt), ex.effort(reference, K, dt)
    print(f"effort: iLQR {ours:.1f}, decoupled minimum-jerk lift {theirs:.1f} (N²·m²·s)")
    assert ours < 0.25 * theirs
    # The solver's own effort term, of the commands (the record's torques are the commands
    # less the joint damping): the same figure within 1 %.
    assert abs(ours - dt * np.sum(result.u * result.u)) < 1e-2 * ours
