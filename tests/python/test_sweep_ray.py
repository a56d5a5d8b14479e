"""The Ray backend of `chaindyn.sweep` on a local cluster of two CPUs: the same table as the local
backend row for row (apart from the timings), a worker killed mid-task, a sweep begun on one
backend and finished on the other, the plan's pickling, bad options."""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

import chaindyn
from chaindyn._chaindyn import _SweepDir, _SweepPlan
from sweeptables import same_cell, same_table

ray = pytest.importorskip("ray")
pq = pytest.importorskip("pyarrow.parquet")

ROOT = Path(__file__).resolve().parents[2]
LIFT = ROOT / "examples" / "lift.toml"
TIMINGS = ["wall_time", "real_time_factor"]


@pytest.fixture(scope="module")
def cluster():
    """One local cluster of two CPUs for the module (a sweep joins a running one)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def spec(duration=0.1, masses=(1.5, 2.0, 2.5), c1=(0.3, 0.5, 0.7), **extra):
    s = {
        "base": str(LIFT),
        "set": {"simulation.duration": duration},
        "axis": [{"key": "object.mass", "values": list(masses)}, {"key": "load_distribution.c1", "values": list(c1)}],
    }
    s.update(extra)
    return s


def table(path):
    return pq.read_table(path).drop_columns(TIMINGS)


def test_the_ray_backend_gives_the_local_backends_table(cluster, tmp_path):
    s = spec(axis=spec()["axis"] + [{"key": "controller.posture_kp", "values": [25.0, -1.0e4]}])
    # The negative gain is refused at validation: nothing runs on either backend.
    with pytest.raises(ValueError, match=r"variant 1 .*controller.posture_kp"):
        chaindyn.sweep(s, tmp_path / "bad", backend="ray")
    assert not (tmp_path / "bad").exists()
    local = chaindyn.sweep(spec(), tmp_path / "local", threads=2)
    on_ray = chaindyn.sweep(spec(), tmp_path / "ray", backend="ray", chunk=2)
    assert on_ray == tmp_path / "ray" / "results.parquet"
    a, b = table(local), table(on_ray)
    assert b.num_rows == 9 and b.column("variant").to_pylist() == list(range(9))
    assert same_table(b, a)
    assert (tmp_path / "ray" / "sweep.toml").read_text() == (tmp_path / "local" / "sweep.toml").read_text()
    assert not any((tmp_path / "ray" / "parts").iterdir())


def test_kept_logs_come_back_from_the_workers(cluster, tmp_path):
    out = chaindyn.sweep(spec(masses=(2.0,), c1=(0.5,), keep_logs="all"), tmp_path / "o", backend="ray")
    log = tmp_path / "o" / "runs" / "0.mcap"
    assert pq.read_table(out).num_rows == 1
    read = chaindyn.read_log(log)
    assert "/object/pose" in read.topics or len(read.topics) > 3


def _kill_one_chunk_worker(killed: list, stop: threading.Event) -> None:
    """Kill (SIGKILL) the first worker process seen running a chunk."""
    while not stop.is_set():
        for pid in os.listdir("/proc"):
            if not pid.isdigit() or int(pid) == os.getpid():
                continue
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    cmd = f.read()
            except OSError:
                continue
            if b"ray::_run_chunk" in cmd:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except ProcessLookupError:
                    continue
                killed.append(int(pid))
                return
        time.sleep(0.02)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the worker through /proc")
def test_a_killed_worker_has_its_runs_retried_and_every_row_is_there_once(cluster, tmp_path):
    s = spec(duration=2.0)
    killed: list = []
    stop = threading.Event()
    killer = threading.Thread(target=_kill_one_chunk_worker, args=(killed, stop))
    killer.start()
    try:
        out = chaindyn.sweep(s, tmp_path / "ray", backend="ray", chunk=3)
    finally:
        stop.set()
        killer.join()
    assert killed, "no worker was seen running a chunk"
    t = table(out)
    assert t.column("variant").to_pylist() == list(range(9))
    assert same_table(t, table(chaindyn.sweep(s, tmp_path / "local")))


def test_a_sweep_begun_locally_is_finished_on_ray(cluster, tmp_path):
    plan = _SweepPlan.load(None, __import__("json").dumps(spec()), os.getcwd())
    out = tmp_path / "o"
    folder = _SweepDir.open(str(out), plan)
    first = plan.run_chunk([0, 4, 8])
    folder.append(first)
    assert folder.done() == [0, 4, 8]
    del folder
    chaindyn.sweep(spec(), out, backend="ray")
    t = pq.read_table(out / "results.parquet")
    assert t.column("variant").to_pylist() == list(range(9))
    # The rows found done are kept as they were (their wall times too).
    kept = [t.column("wall_time")[i].as_py() for i in (0, 4, 8)]
    assert kept == [r[-1] for r in first]
    assert same_table(table(out / "results.parquet"), table(chaindyn.sweep(spec(), tmp_path / "local")))


def test_a_plan_pickles_to_one_that_runs_the_same_rows(tmp_path):
    plan = _SweepPlan.load(None, __import__("json").dumps(spec(duration=0.05)), os.getcwd())
    for protocol in range(2, pickle.HIGHEST_PROTOCOL + 1):
        copy = pickle.loads(pickle.dumps(plan, protocol=protocol))
        assert len(copy) == len(plan) == 9
        assert copy.columns() == plan.columns()
        names = [n for n, _ in plan.columns()]
        a, b = plan.run_chunk([3])[0], copy.run_chunk([3])[0]
        same = [n for n, x, y in zip(names, a, b) if n in TIMINGS or same_cell(x, y)]
        assert same == names and a[names.index("variant")] == 3
    with pytest.raises(ValueError, match="variant 9"):
        plan.run_chunk([9])


def test_bad_backend_options(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="backend"):
        chaindyn.sweep(spec(), tmp_path / "a", backend="dask")
    with pytest.raises(ValueError, match="chunk"):
        chaindyn.sweep(spec(), tmp_path / "a", backend="ray", chunk=0)
    with pytest.raises(ValueError, match="threads"):
        chaindyn.sweep(spec(), tmp_path / "a", backend="ray", threads=2)
    with pytest.raises(ValueError, match="address and chunk"):
        chaindyn.sweep(spec(), tmp_path / "a", chunk=4)
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"pip install 'chaindyn\[ray\]'"):
        chaindyn.sweep(spec(), tmp_path / "a", backend="ray")
    assert not (tmp_path / "a").exists()
