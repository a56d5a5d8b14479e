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


def sweep_file(tmp_path, durations=(0.1,)):
    """A sweep file of the lift over the durations given."""
    path = tmp_path / "sweep.toml"
    values = ", ".join(repr(d) for d in durations)
    path.write_text(f'base = "{LIFT}"\n\n[[axis]]\nkey = "simulation.duration"\nvalues = [{values}]\n')
    return path


def chaindyn_cmd():
    import shutil

    exe = shutil.which("chaindyn", path=str(Path(sys.executable).parent))
    assert exe, "pip install . puts a `chaindyn` command beside the interpreter"
    return exe


def test_a_closed_port_is_one_error_line_at_once(tmp_path):
    import subprocess

    t0 = time.monotonic()
    r = subprocess.run([chaindyn_cmd(), "sweep", str(sweep_file(tmp_path)), "--out", str(tmp_path / "o"), "--ray", "127.0.0.1:1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip() == "error: cannot reach a Ray cluster at 127.0.0.1:1 (connection refused)"
    assert time.monotonic() - t0 < 30
    assert not (tmp_path / "o").exists()


CONNECT_HANGS = """
import socket, sys, threading
from chaindyn import _sweep_ray

class Hanging:
    # ``ray.init`` retrying an address that never answers.
    def init(self, **kwargs):
        threading.Event().wait()

server = socket.socket()
server.bind(("127.0.0.1", 0))
server.listen(16)
address = "127.0.0.1:%d" % server.getsockname()[1]
print("waiting", flush=True)
try:
    _sweep_ray._connect(Hanging(), address, {}, float(sys.argv[1]))
except _sweep_ray.RayConnectError as e:
    print(e.args[0].replace(address, "ADDRESS"), flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def test_a_cluster_that_never_answers_is_given_up_and_ctrl_c_is_honoured():
    """``ray.init`` that never returns (it retries an unreachable address for minutes): the
    connection is given up after the timeout, and SIGINT while it waits ends it at once."""
    import subprocess

    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", CONNECT_HANGS, "2"], capture_output=True, text=True, timeout=60)
    assert r.stdout.splitlines() == ["waiting", "cannot reach a Ray cluster at ADDRESS (no answer within 2 s)"], r.stdout + r.stderr
    assert time.monotonic() - t0 < 30
    p = subprocess.Popen([sys.executable, "-c", CONNECT_HANGS, "600"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline() == "waiting\n"
    time.sleep(0.5)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert out.strip() == "interrupted", out + err
    assert time.monotonic() - t0 < 10


def test_a_port_that_is_not_a_ray_cluster_is_one_error_line(tmp_path):
    """A listening socket that is no Ray cluster: one line, within the connect timeout (1 s:
    given up while Ray still retries, whose later notes stay off the error line)."""
    import socket
    import subprocess

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    address = f"127.0.0.1:{server.getsockname()[1]}"
    try:
        env = dict(os.environ, CHAINDYN_RAY_CONNECT_TIMEOUT="1")
        t0 = time.monotonic()
        cmd = [chaindyn_cmd(), "sweep", str(sweep_file(tmp_path)), "--out", str(tmp_path / "o"), "--ray", address]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
        assert r.returncode == 1, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith(f"error: cannot reach a Ray cluster at {address} ("), r.stderr
        assert time.monotonic() - t0 < 60
    finally:
        server.close()


def test_a_failure_is_one_line_and_verbose_adds_the_traceback(tmp_path, monkeypatch, capsys):
    from chaindyn import _sweep_ray, cli, sweeps

    def failing(*args, **kwargs):
        try:
            raise RuntimeError("worker died")
        except RuntimeError as e:
            raise _sweep_ray.RaySweepFailed("a Ray task failed for good (WorkerCrashedError); the 1 finished rows of 3 are kept in 'o'", 1, 3, Path("o")) from e

    monkeypatch.setattr(sweeps, "sweep", failing)
    args = ["sweep", "s.toml", "--out", "o", "--ray", "auto"]
    assert cli.run(args) == 1
    err = capsys.readouterr().err
    assert err.strip() == "error: a Ray task failed for good (WorkerCrashedError); the 1 finished rows of 3 are kept in 'o'; run `chaindyn sweep s.toml --out o --ray auto` to finish it"
    assert cli.run(args + ["--verbose"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "worker died" in err and err.strip().splitlines()[-1].startswith("error: a Ray task failed")
    # The one parser: --threads and --ray together, and --verbose without --ray, are usage errors.
    assert cli.run(["sweep", "s.toml", "--out", "o", "--ray", "--threads", "2"]) == 2
    assert "cannot be used with" in capsys.readouterr().err
    assert cli.run(["sweep", "s.toml", "--out", "o", "--verbose"]) == 2
    capsys.readouterr()


def _kill_chunk_workers(stop: threading.Event, after: Path, killed: list) -> None:
    """Once a part is on disk under ``after``, kill (SIGKILL) every worker seen running a chunk."""
    while not stop.is_set():
        if after.is_dir() and any(after.iterdir()):
            for pid in os.listdir("/proc"):
                if not pid.isdigit():
                    continue
                try:
                    with open(f"/proc/{pid}/cmdline", "rb") as f:
                        cmd = f.read()
                except OSError:
                    continue
                if b"ray::_run_chunk" in cmd:
                    try:
                        os.kill(int(pid), signal.SIGKILL)
                        killed.append(int(pid))
                    except ProcessLookupError:
                        pass
        time.sleep(0.02)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the workers through /proc")
def test_workers_killed_past_their_retries_end_in_one_line_with_the_rows_kept(cluster, tmp_path, capsys):
    from chaindyn import cli

    out = tmp_path / "o"
    # The first variant is done at once; the others run long enough to be killed each time.
    path = sweep_file(tmp_path, durations=(0.1, 60.0, 60.0))
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_chunk_workers, args=(stop, out / "parts", killed))
    killer.start()
    try:
        code = cli.run(["sweep", str(path), "--out", str(out), "--ray", "--chunk", "1", "--quiet"])
    finally:
        stop.set()
        killer.join()
    err = capsys.readouterr().err.strip()
    assert code == 1, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("error: a Ray task failed for good (") and f"are kept in '{out}'" in err, err
    assert f"run `chaindyn sweep {path} --out {out} --ray` to finish it" in err
    assert len(killed) > 5
    plan = _SweepPlan.load(str(path), None, os.getcwd())
    done = _SweepDir.open(str(out), plan).done()
    assert 1 <= len(done) < 3 and f"the {len(done)} finished rows of 3" in err
