"""Run summaries from Python: ``SimulationRecord.summary()`` and ``ContactRecord.summary()``
against a numpy recomputation from the record's arrays (joint limits read from the URDF), the
documented keys, and ``chaindyn.cli.run`` with ``--strict`` (exit 3 on the too-fast example,
its log complete and readable with the mcap package; 0 on the default scenario)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import chaindyn
import chaindyn.cli
import twopandas
from test_contact_sim import SEED, TOOL_DOWN, ik, panda
from test_contact import PLATE, homogeneous

ROOT = Path(__file__).resolve().parents[2]
N = 14

HEADROOM = ("peak_torque_pct", "peak_torque_joint", "peak_velocity_pct", "peak_velocity_joint",
            "min_position_margin", "min_position_margin_joint", "min_position_margin_unit")

DUAL_KEYS = {
    "steps", "final_time_s",
    "max_pose_error_m", "rms_pose_error_m", "final_pose_error_m",
    "max_orientation_error_deg", "rms_orientation_error_deg", "final_orientation_error_deg",
    "max_eps_force_error_n", "rms_eps_force_error_n", "final_eps_force_error_n",
    "max_eps_moment_error_nm", "rms_eps_moment_error_nm", "final_eps_moment_error_nm",
    "max_eps_ref_force_n", "max_closure_error_m", "max_closure_error_rad",
    "saturated_steps", "saturated_joint", "saturated_joint_name", "saturated_joint_steps",
    "force_policy_solved_steps", "force_policy_fallback_steps", "force_policy_violated_steps",
} | {f"{x}_{y}" for x in ("position_limit", "velocity_limit") for y in ("steps", "joint", "joint_name", "joint_steps", "excess")} \
  | {f"{g}_{y}" for g in ("grasp1", "grasp2") for y in ("contact", "min_margin", "min_margin_time_s", "min_margin_binding", "slip_steps", "first_slip_s", "first_slip_binding", "final_slip_m")} \
  | {f"{a}_{y}" for a in ("arm1", "arm2") for y in HEADROOM}

CONTACT_KEYS = {
    "steps", "final_time_s",
    "max_motion_error", "rms_motion_error", "final_motion_error",
    "max_force_error", "rms_force_error", "final_force_error",
    "max_force_ref", "max_drift", "separated_steps", "tipped_steps", "first_separation_s",
} | {f"{x}_{y}" for x in ("position_limit", "velocity_limit") for y in ("steps", "joint", "joint_name", "joint_steps", "excess")} \
  | {f"robot_{y}" for y in HEADROOM[2:]}


def urdf_limits(names, attribute):
    """The URDF `<limit>` attribute (`velocity`, `effort`) of the Panda's joints `names` (inf
    where none)."""
    root = ET.parse(ROOT / "models" / "panda.urdf").getroot()
    by_name = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        x = float(lim.get(attribute, "0")) if lim is not None else 0.0
        by_name[j.get("name")] = x if x > 0 else math.inf
    return np.array([by_name[n] for n in names])


def mrl(x):
    return x.max(), math.sqrt(np.mean(x ** 2)), x[-1]


def close(a, b):
    assert a == pytest.approx(b, rel=1e-12, abs=1e-300)


def check_limits(s, prefix, flags, bit, excess):
    beyond = (flags & bit) != 0
    assert s[f"{prefix}_steps"] == int(beyond.any(axis=1).sum())
    per_joint = beyond.sum(axis=0)
    if not beyond.any():
        assert s[f"{prefix}_joint"] is None and s[f"{prefix}_joint_name"] is None
        assert s[f"{prefix}_joint_steps"] == 0 and s[f"{prefix}_excess"] == 0.0
        return None
    worst_excess = np.where(beyond, excess, -np.inf).max(axis=0)
    worst = int(np.argmax(np.where(per_joint > 0, worst_excess, -np.inf)))
    assert s[f"{prefix}_joint"] == worst
    assert s[f"{prefix}_joint_steps"] == per_joint[worst]
    close(s[f"{prefix}_excess"], worst_excess[worst])
    return worst


def check_dual(rec):
    s = rec.summary()
    assert set(s) == DUAL_KEYS
    assert s["steps"] == len(rec) and s["final_time_s"] == rec.t[-1]
    e, d, c = rec.pose_error, rec.eps - rec.eps_ref, rec.closure_error
    for name, x in [
        ("pose_error_m", np.linalg.norm(e[:, :3], axis=1)),
        ("orientation_error_deg", np.degrees(np.linalg.norm(e[:, 3:], axis=1))),
        ("eps_force_error_n", np.linalg.norm(d[:, :3], axis=1)),
        ("eps_moment_error_nm", np.linalg.norm(d[:, 3:], axis=1)),
    ]:
        m, r, f = mrl(x)
        close(s[f"max_{name}"], m)
        close(s[f"rms_{name}"], r)
        close(s[f"final_{name}"], f)
    close(s["max_eps_ref_force_n"], np.linalg.norm(rec.eps_ref[:, :3], axis=1).max())
    close(s["max_closure_error_m"], np.linalg.norm(c[:, :3], axis=1).max())
    close(s["max_closure_error_rad"], np.linalg.norm(c[:, 3:], axis=1).max())
    assert s["saturated_steps"] == int((rec.saturated > 0).sum())
    assert s["force_policy_solved_steps"] == int((rec.force_policy == 1).sum())
    assert s["force_policy_fallback_steps"] == int((rec.force_policy == 2).sum())
    assert s["force_policy_violated_steps"] == int((rec.force_policy == 3).sum())
    arm = twopandas.panda(0.0, 0.0)  # both arms are this Panda (names and limits)
    names = arm.joint_names * 2
    lower, upper = (np.tile(x, 2) for x in arm.joint_limits)
    vel = urdf_limits(names, "velocity")
    worst = check_limits(s, "position_limit", rec.limits, 1, np.maximum(rec.q - upper, lower - rec.q))
    if worst is not None:
        assert s["position_limit_joint_name"] == names[worst]
    worst = check_limits(s, "velocity_limit", rec.limits, 2, np.abs(rec.qd) - vel)
    if worst is not None:
        assert s["velocity_limit_joint_name"] == names[worst]
    for i in range(2):
        # Rigid grasps (this plant's): no margin, never lost.
        assert s[f"grasp{i + 1}_contact"] == "rigid" and s[f"grasp{i + 1}_min_margin"] == math.inf
        assert s[f"grasp{i + 1}_min_margin_time_s"] is None and s[f"grasp{i + 1}_first_slip_s"] is None
        assert s[f"grasp{i + 1}_slip_steps"] == 0 and s[f"grasp{i + 1}_first_slip_binding"] == "none"
    clipped = ((rec.limits & 4) != 0).sum(axis=0)
    if clipped.any():
        assert s["saturated_joint"] == int(np.argmax(clipped)) and s["saturated_joint_steps"] == clipped.max()
        assert s["saturated_joint_name"] == names[s["saturated_joint"]]
    else:
        assert s["saturated_joint"] is None
    return s


def lift(duration, move=None):
    plant = twopandas.system(0.5)
    q0 = twopandas.q0()
    start = plant.terms(q0, np.zeros(N)).object_pose
    target = start.copy()
    if move is None:
        target[2, 3] += 0.2
        pose = chaindyn.PoseReference.minimum_jerk(start, target, 0.0, 2.0)
    else:
        target[0, 3] += move
        pose = chaindyn.PoseReference.minimum_jerk(start, target, 0.0, 0.1)
    g = twopandas.grasps()
    ctrl = chaindyn.DecoupledController(plant, "object", q0=q0, pose=pose,
                                        eps=chaindyn.WrenchReference.squeeze(g[0][:3, 3], g[1][:3, 3], 20.0))
    sim = chaindyn.Simulation(plant, ctrl, dt=1e-3)
    try:
        rec = sim.run(duration)
    except chaindyn.SimulationError as e:
        rec = e.record
    return plant, rec


def test_a_gentle_lift_summary_matches_numpy():
    plant, rec = lift(0.5)
    s = check_dual(rec)
    assert 0 < s["max_pose_error_m"] < 1e-3 and s["saturated_steps"] == 0
    assert s["position_limit_steps"] == 0 and s["velocity_limit_steps"] == 0


def test_a_move_too_fast_summary_matches_numpy_and_names_the_worst_joint():
    plant, rec = lift(0.4, move=0.5)
    s = check_dual(rec)
    assert s["saturated_steps"] > 0 and s["velocity_limit_steps"] > 0 and s["max_pose_error_m"] > 0.05
    assert isinstance(s["velocity_limit_joint_name"], str) and s["velocity_limit_excess"] > 0


def test_every_key_is_documented_with_its_unit():
    for cls, keys in [(chaindyn.SimulationRecord, DUAL_KEYS), (chaindyn.ContactRecord, CONTACT_KEYS)]:
        doc = cls.summary.__doc__
        for k in keys:
            documented = f"``{k}``" in doc or any(f"``{k[len(x) + 1:]}``" in doc and f"``{x}``" in doc for x in ("position_limit", "velocity_limit") if k.startswith(x)) \
                or any(f"``X_{k[len(x) + 1:]}``" in doc for x in ("position_limit", "velocity_limit") if k.startswith(x)) \
                or any(f"``G_{k[len(x) + 1:]}``" in doc and f"``{x}``" in doc for x in ("grasp1", "grasp2") if k.startswith(x)) \
                or any(f"``A_{k[len(x) + 1:]}``" in doc and f"``{x}``" in doc for x in ("arm1", "arm2") if k.startswith(x))
            assert documented, f"{cls.__name__}.summary: `{k}` not in its docstring"


def test_a_contact_summary_matches_numpy_with_separations():
    """The table of test_contact_sim's separation test: the force ramps through zero and the run
    goes on bilaterally from step 167."""
    arm = panda()
    X = homogeneous(TOOL_DOWN, PLATE)
    q0 = ik(arm, X, SEED)
    table = chaindyn.Environment.fixed(homogeneous(p=PLATE))
    ctrl = chaindyn.HybridController(X, [10.0, 0.0, 0.0], kp=400.0, kd=40.0, force_rate=[-20.0, 0.0, 0.0])
    sim = chaindyn.ContactSimulation(arm, table, chaindyn.Contact.face(), ctrl, q0, dt=3e-3,
                                     on_separation="bilateral", posture=(q0, 20.0, 5.0))
    rec = sim.run(0.9)
    s = rec.summary()
    assert set(s) == CONTACT_KEYS
    assert s["steps"] == len(rec) == 301 and s["final_time_s"] == rec.t[-1]
    for name, x in [("motion_error", np.linalg.norm(rec.motion_error, axis=1)),
                    ("force_error", np.linalg.norm(rec.force_error, axis=1))]:
        m, r, f = mrl(x)
        close(s[f"max_{name}"], m)
        close(s[f"rms_{name}"], r)
        close(s[f"final_{name}"], f)
    close(s["max_force_ref"], np.linalg.norm(rec.f2c - rec.force_error, axis=1).max())
    close(s["max_drift"], rec.drift.max())
    assert s["separated_steps"] == int(rec.separated.sum()) == 301 - 167
    assert s["tipped_steps"] == int(rec.tipped.sum())
    assert s["first_separation_s"] == rec.t[167]
    lower, upper = arm.joint_limits
    check_limits(s, "position_limit", rec.limits, 1, np.maximum(rec.q - upper, lower - rec.q))
    check_limits(s, "velocity_limit", rec.limits, 2, np.abs(rec.qd) - urdf_limits(arm.joint_names, "velocity"))


def test_cli_run_strict_exits_3_on_the_too_fast_example_with_a_complete_log(tmp_path):
    from mcap.reader import make_reader

    out = tmp_path / "fast.mcap"
    code = chaindyn.cli.run(["simulate", str(ROOT / "examples" / "too_fast.toml"), "--out", str(out), "--strict", "--quiet"])
    assert code == 3
    assert out.exists() and not (tmp_path / "fast.mcap.partial").exists()
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "a finished, indexed log"
        counts = {}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts["/arm1/joint_states"] == 101  # 100 logged steps and the final state
    assert chaindyn.read_log(out).recovered is None
    assert chaindyn.cli.run(["simulate", "--out", str(tmp_path / "default.mcap"), "--strict", "--quiet"]) == 0


def check_headroom(s, prefix, names, q, qd, tau, lower, upper, velocity, effort):
    """The headroom keys of arm `prefix` against numpy over the record's rows: the joint with
    the largest 100 |τ| / effort and 100 |q̇| / velocity limit, the smallest distance to a
    position limit (joints whose limit is finite only)."""
    def pick(values, finite, largest):
        cols = [j for j in range(len(names)) if finite[j]]
        if not cols:
            return None, None
        per = [values[:, j].max() if largest else values[:, j].min() for j in cols]
        k = int(np.argmax(per) if largest else np.argmin(per))
        return per[k], names[cols[k]]
    for key, values, finite, largest in [
        ("peak_torque_pct", None if tau is None else 100 * np.abs(tau) / effort, np.isfinite(effort) & (effort > 0), True),
        ("peak_velocity_pct", 100 * np.abs(qd) / velocity, np.isfinite(velocity) & (velocity > 0), True),
        ("min_position_margin", np.minimum(q - lower, upper - q), np.isfinite(lower) | np.isfinite(upper), False),
    ]:
        if values is None:
            assert f"{prefix}_{key}" not in s
            continue
        want, joint = pick(values, finite, largest)
        close(s[f"{prefix}_{key}"], want)
        assert s[f"{prefix}_{key.replace('_pct', '')}_joint"] == joint, key
    assert s[f"{prefix}_min_position_margin_unit"] == "rad"


def test_the_headroom_figures_match_numpy_and_a_contact_record_has_no_torque_keys():
    plant, rec = lift(0.5, move=0.5)
    s = rec.summary()
    a = twopandas.panda(0.0, 0.0)  # both arms: the same joints and limits
    for i in range(2):
        cols = slice(7 * i, 7 * i + 7)
        lower, upper = a.joint_limits
        check_headroom(s, f"arm{i + 1}", a.joint_names, rec.q[:, cols], rec.qd[:, cols], rec.tau[:, cols],
                       lower, upper, urdf_limits(a.joint_names, "velocity"), urdf_limits(a.joint_names, "effort"))
    # The fast move drives a joint to its torque limit (the applied torque, the clipped
    # command minus the joint damping, a little beyond it).
    assert 99.9 < max(s["arm1_peak_torque_pct"], s["arm2_peak_torque_pct"]) < 102.0


def cli_block(capfd, args):
    """The summary block `chaindyn simulate` prints after its first line, and its exit code."""
    capfd.readouterr()
    code = chaindyn.cli.run(args)
    out = capfd.readouterr().out.splitlines()
    return code, "\n".join(out[1:])


def default_lift(duration, rotate):
    """The default scenario (examples/lift.toml) built through the API: the same plant, start
    state (Q_ARM projected as the scenario loader projects it), reference and squeeze."""
    plant = twopandas.system(0.5)
    q0 = plant.project(np.array(twopandas.Q_ARM * 2), tol=1e-12)
    start = plant.terms(q0, np.zeros(N)).object_pose
    target = start.copy()
    target[2, 3] += 0.2
    if rotate:
        target[:3, :3] = twopandas.rot_z(math.radians(30.0)) @ start[:3, :3]
    pose = chaindyn.PoseReference.minimum_jerk(start, target, 0.0, 2.0)
    g = twopandas.grasps()
    ctrl = chaindyn.DecoupledController(plant, "object", q0=q0, pose=pose,
                                        eps=chaindyn.WrenchReference.squeeze(g[0][:3, 3], g[1][:3, 3], 20.0))
    return chaindyn.Simulation(plant, ctrl, dt=1e-3).run(duration)


def test_format_summary_prints_the_clis_summary_text(tmp_path, capfd):
    default = (ROOT / "examples" / "lift.toml").read_text()
    # The default lift without its 30° turn, for 1 s: the same text, line for line.
    straight = default.replace("rotation = [0.0, 0.0, 30.0]", "rotation = [0.0, 0.0, 0.0]").replace("duration = 4.0 ", "duration = 1.0 ", 1)
    assert straight != default
    (tmp_path / "straight.toml").write_text(straight)
    code, block = cli_block(capfd, ["simulate", str(tmp_path / "straight.toml"), "--out", str(tmp_path / "s.mcap")])
    assert code == 0
    rec = default_lift(1.0, rotate=False)
    # The CLI evaluates the scenario's load warnings (none) and the reach of its reference
    # (within reach) as checks: load_warnings=[], reach=True.
    assert chaindyn.format_summary(rec.summary(), load_warnings=[], reach=True) == block
    assert block.splitlines()[-1] == "  checks: all 10 passed"
    assert chaindyn.format_summary(rec.summary(), load_warnings=[]).splitlines()[-1] == "  checks: all 9 passed"
    assert chaindyn.format_summary(rec.summary(), reach=False).splitlines()[-1] == "  checks: 1 of 9 failed (reach)"
    # Without a scenario there is no such check; other arm names name the arms.
    text = chaindyn.format_summary(rec.summary(), arm_names=("left", "right"))
    assert text.splitlines()[-1] == "  checks: all 8 passed"
    assert "  left peaks:       |τ| " in text and "grasps:           left rigid, no margin; right rigid" in text
    # A load warning fails its check.
    assert chaindyn.format_summary(rec.summary(), load_warnings=["dt too coarse"]).splitlines()[-1] == "  checks: 1 of 9 failed (scenario_warnings)"
    # The default scenario itself: every line the same but the closure error's, whose
    # figures (1e-13) are rounding noise of how the reference's rotation is composed.
    code, block = cli_block(capfd, ["simulate", "--out", str(tmp_path / "d.mcap")])
    assert code == 0
    mine = chaindyn.format_summary(default_lift(4.0, rotate=True).summary(), load_warnings=[], reach=True).splitlines()
    theirs = block.splitlines()
    assert len(mine) == len(theirs) == 8
    for a, b in zip(mine, theirs):
        if b.startswith("  closure:"):
            assert a.startswith("  closure:          max closure error ") and float(a.split()[4]) < 1e-12
        else:
            assert a == b
    # A failed run names its failed checks as the CLI does.
    _, fast = lift(0.4, move=0.5)
    last = chaindyn.format_summary(fast.summary()).splitlines()[-1]
    assert last.startswith("  checks: ") and "saturation" in last and "max_pose_error" in last, last


def test_format_summary_refuses_what_is_not_a_two_arm_summary():
    _, rec = lift(0.05)
    s = rec.summary()
    for bad, needle in [({k: v for k, v in s.items() if k != "steps"}, "'steps'"),
                        ({**s, "max_pose_error_m": "x"}, "'max_pose_error_m'"),
                        ({**s, "grasp1_contact": "glue"}, "glue"),
                        ({**s, "max_motion_error": 0.0}, "contact")]:
        with pytest.raises(ValueError, match=needle):
            chaindyn.format_summary(bad)
