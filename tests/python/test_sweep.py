"""`chaindyn.sweep` and `chaindyn sweep`: the results table read by pyarrow (an independent
Parquet reader), a dict spec equal to the same sweep file, bad specs as ValueError, the
console command. (The rows against single runs: crates/chaindyn-cli/tests/sweep.rs.)"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import chaindyn
from chaindyn.cli import run as cli
from sweeptables import same_table

pq = pytest.importorskip("pyarrow.parquet")

ROOT = Path(__file__).resolve().parents[2]
LIFT = ROOT / "examples" / "lift.toml"


def spec(**extra):
    s = {
        "base": str(LIFT),
        "set": {"simulation.duration": 0.05},
        "axis": [{"key": "object.mass", "values": [1.5, 2.5]}, {"key": "reference.squeeze.newtons", "values": [10.0, 30.0]}],
    }
    s.update(extra)
    return s


def toml_text(s) -> str:
    axes = "".join(f'\n[[axis]]\nkey = "{a["key"]}"\nvalues = {a["values"]}\n' for a in s["axis"])
    sets = "".join(f'"{k}" = {v}\n' for k, v in s["set"].items())
    return f'base = "{s["base"]}"\n[set]\n{sets}{axes}'


def timings_dropped(t):
    return t.drop_columns(["wall_time", "real_time_factor"])


def test_a_dict_spec_and_a_sweep_file_give_one_table(tmp_path):
    table = chaindyn.sweep(spec(), tmp_path / "a", threads=2)
    assert table == tmp_path / "a" / "results.parquet"
    t = pq.read_table(table)
    assert t.num_rows == 4
    assert t.column("variant").to_pylist() == [0, 1, 2, 3]
    assert t.column("object.mass").to_pylist() == [1.5, 1.5, 2.5, 2.5]
    assert t.column("reference.squeeze.newtons").to_pylist() == [10.0, 30.0, 10.0, 30.0]
    assert set(t.column("status").to_pylist()) == {"ok"}
    assert t.schema.field("status").type == "string" and t.schema.field("steps").type == "int64"
    f = tmp_path / "sweep.toml"
    f.write_text(toml_text(spec()))
    assert cli(["sweep", str(f), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert same_table(timings_dropped(pq.read_table(tmp_path / "b" / "results.parquet")), timings_dropped(t))


def test_bad_specs_are_value_errors_and_write_nothing(tmp_path):
    out = tmp_path / "bad"
    with pytest.raises(ValueError, match=r"variant 1 \(object.mass = -1\): object.mass"):
        chaindyn.sweep({"base": str(LIFT), "axis": [{"key": "object.mass", "values": [1.0, -1.0]}]}, out)
    with pytest.raises(ValueError, match="unknown field `colour`"):
        chaindyn.sweep({"base": str(LIFT), "colour": 1}, out)
    with pytest.raises(ValueError, match="sweep spec"):
        chaindyn.sweep({"base": str(LIFT), "seed": None}, out)
    with pytest.raises(ValueError, match="threads"):
        chaindyn.sweep(spec(), out, threads=0)
    assert not out.exists()


def test_the_console_command_runs_a_sweep(tmp_path):
    f = tmp_path / "one.toml"
    f.write_text(f'base = "{LIFT}"\n[set]\n"simulation.duration" = 0.02\n')
    r = subprocess.run([sys.executable, "-m", "chaindyn.cli", "sweep", str(f), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "1 variants" in r.stdout and "1 ok" in r.stdout
    assert pq.read_table(tmp_path / "o" / "results.parquet").num_rows == 1


def test_one_sweep_per_folder_on_either_backend(tmp_path):
    from chaindyn._chaindyn import _SweepDir, _SweepPlan

    plan = _SweepPlan.load(None, __import__("json").dumps(spec()), str(tmp_path))
    out = tmp_path / "out"
    held = _SweepDir.open(str(out), plan)
    # The Ray backend's folder and the local backend take the same lock.
    with pytest.raises(ValueError, match=rf"is in use by another sweep \(pid {__import__('os').getpid()}\)"):
        _SweepDir.open(str(out), plan)
    with pytest.raises(ValueError, match="in use by another sweep"):
        chaindyn.sweep(spec(), out)
    r = subprocess.run([sys.executable, "-m", "chaindyn.cli", "sweep", str(out / "sweep.toml"), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 1 and "in use by another sweep" in r.stderr, r.stderr
    held.close()
    with pytest.raises(ValueError, match="closed"):
        held.done()
    assert chaindyn.sweep(spec(), out) == out / "results.parquet"
    assert pq.read_table(out / "results.parquet").num_rows == 4


def test_too_many_threads_are_a_value_error(tmp_path):
    with pytest.raises(ValueError, match=rf"at most {chaindyn.MAX_THREADS} threads"):
        chaindyn.sweep(spec(), tmp_path / "o", threads=chaindyn.MAX_THREADS + 1)
    assert not (tmp_path / "o").exists()


def test_a_variant_that_fails_a_check_has_status_checks_and_names_it(tmp_path):
    s = {"base": str(LIFT), "set": {"simulation.duration": 0.05},
         "axis": [{"key": "checks.max_pose_error", "values": [1.0, 0.0]}]}
    t = pq.read_table(chaindyn.sweep(s, tmp_path / "c", threads=2))
    assert t.column("status").to_pylist() == ["ok", "checks"]
    assert t.column("failed_checks").to_pylist() == ["", "max_pose_error"]
    assert t.column("checks_failed").to_pylist() == [0, 1]
    assert t.schema.field("failed_checks").type == "string"
    for arm in ("arm1", "arm2"):
        assert all(0 < x < 100 for x in t.column(f"{arm}_peak_torque_pct").to_pylist())
        assert set(t.column(f"{arm}_peak_velocity_joint").to_pylist()) <= {f"panda_joint{i}" for i in range(1, 8)}
    f = tmp_path / "c.toml"
    f.write_text(f'base = "{LIFT}"\n[set]\n"simulation.duration" = 0.05\n[[axis]]\nkey = "checks.max_pose_error"\nvalues = [1.0, 0.0]\n')
    r = subprocess.run([sys.executable, "-m", "chaindyn.cli", "sweep", str(f), "--out", str(tmp_path / "d")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "2 variants" in r.stdout and ": 1 ok, 1 checks, 0 failed" in r.stdout, r.stdout
