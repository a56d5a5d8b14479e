"""The Ray backend of :func:`chaindyn.sweep` (the ``ray`` extra: ``pip install chaindyn[ray]``).

The driver (this process) builds and validates every variant, opens the output folder (the
same one the local backend writes, so a sweep started on one backend may be finished on the
other), and ships the variants still to run to the cluster in chunks: one Ray task runs a
chunk one variant after the other through the same Rust code as the local backend
(``_SweepPlan.run_chunk``) and returns its rows, plain tuples of numbers and strings, a few
hundred bytes each, and the bytes of the logs it was asked to keep. The driver appends each
chunk's rows to the folder as an append-only part as soon as it arrives, and merges the parts
into ``results.parquet`` at the end.

- The plan pickles to the texts of the sweep file and of its base scenario, so a worker reads
  no file of the driver's (a base that names URDF files by path needs them at that path on
  every node; the shipped models are compiled in).
- A worker killed mid-task (its process killed, its node lost) has its task retried by Ray
  (``max_retries``); the driver keeps the first row of each variant, so every row is in the
  table exactly once.
- Ctrl-C (or a lost driver) leaves the finished parts on disk; the same call finishes the
  sweep, on either backend.
- Joining a cluster at an address is bounded: a ``host:port`` address is first probed with a
  TCP connection (a closed port fails at once), then ``ray.init`` runs on a separate thread that
  the driver waits for at most ``connect_timeout`` seconds (``CONNECT_TIMEOUT``, 30 s, or the
  ``CHAINDYN_RAY_CONNECT_TIMEOUT`` environment variable), answering Ctrl-C while it waits.
  Either failure is a :class:`RayConnectError`; a task that fails for good (its retries spent)
  is a :class:`RaySweepFailed`, raised with the finished rows already on disk.
"""

from __future__ import annotations

import math
import os
import pathlib
import shutil
import socket
import sys
import tempfile
import threading
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ._chaindyn import _SweepDir, _SweepPlan

# Retries of a task whose worker died (Ray's default is 3).
MAX_RETRIES = 5
# Chunks per CPU of the cluster: enough to balance the load at the end of the sweep, few
# enough that Ray's per-task cost (about a millisecond) stays far below a chunk's run time.
CHUNKS_PER_CPU = 4
# The largest chunk: a retried chunk repeats at most this many runs.
MAX_CHUNK = 256
# Seconds to wait for a cluster at an address to answer (``CHAINDYN_RAY_CONNECT_TIMEOUT``
# overrides): ``ray.init`` itself retries an unreachable address for minutes.
CONNECT_TIMEOUT = 30.0


class RayConnectError(ConnectionError):
    """No Ray cluster answered at the address given (nothing was run or written)."""


class RaySweepFailed(RuntimeError):
    """A Ray task failed for good (its worker died more often than Ray retries it, or the
    cluster went away). The rows finished before it are on disk: ``done`` of ``total``
    variants, in the folder ``out``; running the same sweep again finishes it."""

    def __init__(self, message: str, done: int, total: int, out: pathlib.Path) -> None:
        super().__init__(message)
        self.done, self.total, self.out = done, total, out


def connect_timeout() -> float:
    """``CHAINDYN_RAY_CONNECT_TIMEOUT`` (seconds, positive), else ``CONNECT_TIMEOUT``."""
    text = os.environ.get("CHAINDYN_RAY_CONNECT_TIMEOUT")
    if text is None:
        return CONNECT_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"CHAINDYN_RAY_CONNECT_TIMEOUT: expected a positive number of seconds, got {text!r}")
    return value


def _host_port(address: str) -> Optional[Tuple[str, int]]:
    """The host and port of ``host:port``, ``[v6]:port`` or ``ray://host:port``; ``None`` for
    ``auto`` and anything else Ray resolves itself."""
    rest = address.split("://", 1)[1] if "://" in address else address
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit():
        return None
    return host.strip("[]"), int(port)


def _probe(address: str, timeout: float) -> None:
    """Open (and close) a TCP connection to the cluster's port, or raise RayConnectError."""
    hp = _host_port(address)
    if hp is None:
        return
    try:
        with socket.create_connection(hp, timeout=timeout):
            pass
    except ConnectionRefusedError:
        raise RayConnectError(f"cannot reach a Ray cluster at {address} (connection refused)") from None
    except socket.timeout:
        raise RayConnectError(f"cannot reach a Ray cluster at {address} (no answer within {timeout:g} s)") from None
    except OSError as e:
        raise RayConnectError(f"cannot reach a Ray cluster at {address} ({e.strerror or e})") from None


def _connect(ray: Any, address: str, options: Dict[str, Any], timeout: float) -> None:
    """``ray.init(address=address)`` within ``timeout`` seconds, interruptible: the call runs
    on a daemon thread, abandoned on a timeout or a KeyboardInterrupt."""
    deadline = time.monotonic() + timeout
    _probe(address, timeout)
    outcome: Dict[str, BaseException] = {}

    def init() -> None:
        try:
            ray.init(address=address, **options)
        except BaseException as e:  # handed to the waiting thread
            outcome["error"] = e

    # Ray's own notes while connecting (off the main thread it warns that it sets no SIGTERM
    # handler) would break the one error line: only its errors are shown meanwhile.
    import logging

    ray_logger = logging.getLogger("ray")
    level = ray_logger.level
    ray_logger.setLevel(logging.ERROR)
    thread = threading.Thread(target=init, name="chaindyn-ray-connect", daemon=True)
    thread.start()
    try:
        while thread.is_alive():
            left = deadline - time.monotonic()
            if left <= 0:
                raise RayConnectError(f"cannot reach a Ray cluster at {address} (no answer within {timeout:g} s)")
            thread.join(min(left, 0.1))
    finally:
        ray_logger.setLevel(level)
    if "error" in outcome:
        e = outcome["error"]
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise RayConnectError(f"cannot reach a Ray cluster at {address} ({first})") from e


def _run_chunk(plan: _SweepPlan, indices: List[int], keep_logs: bool) -> Tuple[List[Tuple[Any, ...]], Dict[int, bytes]]:
    """A Ray task: run the variants ``indices`` and return their rows and kept logs' bytes."""
    if not keep_logs:
        return plan.run_chunk(indices), {}
    tmp = tempfile.mkdtemp(prefix="chaindyn-sweep-")
    try:
        rows = plan.run_chunk(indices, tmp)
        logs = {}
        for name in os.listdir(tmp):
            if name.endswith(".mcap"):
                with open(os.path.join(tmp, name), "rb") as f:
                    logs[int(name[: -len(".mcap")])] = f.read()
        return rows, logs
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def chunks(todo: Sequence[int], cpus: int, chunk: Optional[int] = None) -> List[List[int]]:
    """``todo`` cut into consecutive chunks: of ``chunk`` variants if given, else about
    ``CHUNKS_PER_CPU`` chunks per CPU, at most ``MAX_CHUNK`` variants each."""
    if not todo:
        return []
    size = chunk if chunk is not None else min(MAX_CHUNK, max(1, math.ceil(len(todo) / (max(1, cpus) * CHUNKS_PER_CPU))))
    return [list(todo[k : k + size]) for k in range(0, len(todo), size)]


class _Progress:
    """One status line on a terminal: runs done, not ok, ETA."""

    def __init__(self, total: int, done: int, quiet: bool) -> None:
        self.total, self.done, self.bad = total, done, 0
        self.start_done = done
        self.t0 = time.monotonic()
        self.live = not quiet and sys.stderr.isatty()
        self.quiet = quiet

    def add(self, rows: List[Tuple[Any, ...]], status_index: int) -> None:
        self.done += len(rows)
        self.bad += sum(1 for r in rows if r[status_index] != "ok")
        if self.live:
            ran = self.done - self.start_done
            elapsed = time.monotonic() - self.t0
            eta = elapsed / ran * (self.total - self.done) if ran else float("nan")
            sys.stderr.write(f"\r{self.done}/{self.total} runs, {self.bad} not ok, {elapsed:.0f} s elapsed, ETA {eta:.0f} s ")
            sys.stderr.flush()

    def close(self) -> None:
        if self.live:
            sys.stderr.write("\n")


def run(plan: _SweepPlan, out: pathlib.Path, address: Optional[str], chunk: Optional[int], quiet: bool) -> Dict[str, Any]:
    """Run ``plan`` on a Ray cluster into ``out``; the counts of the statuses, with
    ``resumed`` (rows found done) and ``wall_time`` (s, cluster start excluded)."""
    try:
        import ray
    except ImportError:
        raise ValueError("backend='ray' needs Ray: pip install 'chaindyn[ray]' (or pip install ray)") from None
    if chunk is not None and (not isinstance(chunk, int) or isinstance(chunk, bool) or chunk < 1):
        raise ValueError(f"chunk: expected a positive integer (or None), got {chunk!r}")
    started = False
    if not ray.is_initialized():
        options: Dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            ray.init(**options)
        else:
            import logging

            _connect(ray, address, dict(options, logging_level=logging.ERROR), connect_timeout())
        started = True
    folder: Optional[_SweepDir] = None
    try:
        t0 = time.monotonic()
        plan.validate(os.cpu_count() or 1)
        # The folder is locked (one sweep at a time, on either backend) until folder.close().
        folder = _SweepDir.open(str(out), plan)
        done = set(folder.done())
        todo = [i for i in range(len(plan)) if i not in done]
        cpus = int(ray.cluster_resources().get("CPU", 1))
        keep = plan.keep_logs != "none"
        task = ray.remote(_run_chunk).options(num_cpus=1, max_retries=MAX_RETRIES)
        plan_ref = ray.put(plan)
        pending = [task.remote(plan_ref, c, keep) for c in chunks(todo, cpus, chunk)]
        status_index = len(plan.columns()) - 3
        progress = _Progress(len(plan), len(done), quiet)
        runs = out / "runs"
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    try:
                        rows, logs = ray.get(ref)
                    except ray.exceptions.RayError as e:
                        first = (str(e).strip().splitlines() or [""])[0]
                        raise RaySweepFailed(
                            f"a Ray task failed for good ({type(e).__name__}{': ' + first if first else ''}); "
                            f"the {len(done)} finished rows of {len(plan)} are kept in '{out}'",
                            len(done),
                            len(plan),
                            out,
                        ) from e
                    fresh = [r for r in rows if r[0] not in done]
                    for r in fresh:
                        done.add(r[0])
                        log = logs.get(r[0])
                        if log is not None:
                            tmp = runs / f"{r[0]}.mcap.partial"
                            tmp.write_bytes(log)
                            tmp.replace(runs / f"{r[0]}.mcap")
                    folder.append(fresh)
                    progress.add(fresh, status_index)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        finally:
            progress.close()
        counts: Dict[str, Any] = dict(folder.merge())
        counts["resumed"] = len(plan) - len(todo)
        counts["wall_time"] = time.monotonic() - t0
        return counts
    finally:
        if folder is not None:
            folder.close()
        if started:
            ray.shutdown()
