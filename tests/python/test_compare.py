"""``benches/compare.py --quick``: it runs with the venv's python, checks that
chaindyn agrees with Pinocchio, and prints the whole table. The timings themselves are read
from a full run, never asserted here."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benches" / "compare.py"
TOL = 1e-8
ARM_OPS = ["rnea", "crba", "fd", "jacobian", "jminvjt", "rnea_deriv", "fd_deriv"]
K_ROW = "three Pandas + box/cfd"
ROWS = [f"{arm}/{op}" for arm in ("Panda", "UR5") for op in ARM_OPS] + ["two Pandas + box/cfd", "two Pandas + box/cfd_deriv", K_ROW]
# The dynamics derivatives and the three-arm chain are compared with Pinocchio only (MuJoCo and
# dynibo have no derivatives; the harness builds no MuJoCo model of three arms).
PEER_ROWS = [key for key in ROWS if not key.endswith("_deriv") and key != K_ROW]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "tmp.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--json", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path_factory.getbasetemp())
    report = json.loads(out.read_text()) if out.is_file() else None
    return proc, report


def test_exits_zero_and_writes_json(run):
    proc, report = run
    assert proc.returncode == 0, f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    assert report is not None and report["quick"] is True


def test_header_names_machine_and_date(run):
    proc, report = run
    head = proc.stdout.splitlines()[:3]
    assert head[0].startswith("# chaindyn comparison — ") and report["machine"]["date"] in head[0]
    assert head[1].startswith("machine: ") and f"{report['machine']['cores']} cores" in head[1]


def test_table_has_every_row(run):
    proc, report = run
    assert report["rows"] == ROWS
    table = report["table"].splitlines()
    assert table[0].startswith("| operation | chaindyn (Python) | Pinocchio (Python) | ratio | MuJoCo (Python)")
    body = table[2:]
    assert len(body) == len(ROWS)
    for key, line in zip(ROWS, body):
        assert line.startswith(f"| {report['row_labels'][key]} |")
        assert line in proc.stdout
    for key in ROWS:
        for lib in ("chaindyn", "pinocchio"):
            t = report["timings"][key][lib]
            assert 0 < t["min_ns"] <= t["median_ns"] <= t["max_ns"] and math.isfinite(t["max_ns"])


def test_agreement_with_pinocchio_below_tolerance(run):
    _, report = run
    assert report["tolerance"] == TOL
    assert sorted(report["agreement"]) == sorted(ROWS)
    for key, errs in report["agreement"].items():
        assert errs["pinocchio"] <= TOL, (key, errs)
    assert report["failures"] == []


def test_single_arm_peers_agree_too(run):
    # MuJoCo and dynibo are only reported by compare.py; on a single arm they must still be
    # the same model (catches a wrong URDF → MJCF / URDF conversion).
    _, report = run
    for key in PEER_ROWS[:-1]:
        for peer in ("mujoco", "dynibo"):
            if peer in report["agreement"][key]:
                assert report["agreement"][key][peer] <= TOL, (key, peer)


def test_three_arm_row_is_pinocchio_only(run):
    # the k = 3 chain against Pinocchio's constraintDynamics with three welds: timed side by side
    # on both, reported against no other peer
    proc, report = run
    assert report["row_labels"][K_ROW] == "three Pandas + box, constrained forward dynamics"
    assert sorted(report["timings"][K_ROW]) == ["chaindyn", "pinocchio"]
    assert sorted(report["agreement"][K_ROW]) == ["pinocchio"]
    assert f"| {K_ROW} | " in proc.stdout


def test_mujoco_present_or_skipped_with_reason(run):
    proc, report = run
    if "mujoco" in report["skipped"]:
        reason = report["skipped"]["mujoco"]
        assert reason and f"MuJoCo skipped: {reason}" in proc.stdout
        for key in ROWS:
            assert "mujoco" not in report["timings"][key]
        return
    for key in PEER_ROWS:
        assert "mujoco" in report["timings"][key], key
        assert "mujoco" in report["agreement"][key], key
    # soft welds: reported, finite, and much closer once stiffened (the same system)
    cfd = report["agreement"]["two Pandas + box/cfd"]
    assert math.isfinite(cfd["mujoco"]) and cfd["mujoco_stiff_welds"] < 0.1


def test_dynibo_present_or_skipped_with_reason(run):
    proc, report = run
    if "dynibo" in report["skipped"]:
        assert report["skipped"]["dynibo"] in proc.stdout
        return
    for key in PEER_ROWS[:-1]:
        if not key.endswith("jminvjt"):
            assert "dynibo" in report["timings"][key], key


def test_native_columns_measured_or_explained(run):
    proc, report = run
    native = report["native"]
    if native["pinocchio_skip"]:
        assert f"Pinocchio C++ not measured: {native['pinocchio_skip']}" in proc.stdout
    else:
        assert sorted(native["pinocchio"]) == sorted(ROWS)
        for r in native["pinocchio"].values():
            assert r["check_rel_err_vs_python"] <= 1e-10
    if not native["criterion"]:
        assert "chaindyn native not measured" in proc.stdout
