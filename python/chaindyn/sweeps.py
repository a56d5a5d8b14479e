"""Sweeps: many variants of one two-arm scenario, one row of figures per variant.

``chaindyn.sweep(path_or_spec, out)`` runs what ``chaindyn sweep SWEEP.toml --out DIR`` runs
(the same Rust code, on every core, the GIL released) and returns the path of the results
table, ``DIR/results.parquet``, which pandas (``pandas.read_parquet``), polars and pyarrow read
directly. The package writes it with pyarrow (the ``sweep`` extra: ``pip install
'chaindyn[sweep]'`` or ``pip install pyarrow``); without pyarrow a sweep raises ``ImportError``
before it runs anything.
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any, Dict, Optional, Union

from . import _tables
from ._chaindyn import _sweep


def sweep(
    path_or_spec: Union[str, "os.PathLike[str]", Dict[str, Any]],
    out: Union[str, "os.PathLike[str]"],
    threads: Optional[int] = None,
    quiet: bool = True,
    backend: str = "local",
    address: Optional[str] = None,
    chunk: Optional[int] = None,
) -> pathlib.Path:
    """Run every variant of a sweep on this machine's cores and return ``out/results.parquet``.

    ``path_or_spec`` is a sweep file (TOML, see ``examples/sweeps/mass.toml``) or the same keys
    as a dict, e.g. ``{"base": "lift.toml", "axis": [{"key": "object.mass", "values": [1.0,
    2.0]}]}`` (a ``base`` path is then relative to the current folder; ``base`` may also be a
    scenario dict). ``out`` is the output folder: created, or the folder of an earlier run of
    the same sweep, whose finished rows are kept (an interrupted sweep is finished this way).
    ``threads``: worker threads (``None``: every core). ``quiet=False`` shows the progress bar
    (on a terminal) and the summary line.

    ``backend="ray"`` runs the same variants on a Ray cluster (the ``ray`` extra) and writes
    the same table, row for row (apart from ``wall_time`` and ``real_time_factor``):
    ``address=None`` starts a local cluster for the sweep (and stops it after), ``"auto"`` joins
    the running cluster, ``"ray://host:10001"`` a remote one; if Ray is already initialised in
    this process, its cluster is used. The variants go out in chunks (``chunk`` variants per
    task; ``None``: about four tasks per CPU of the cluster, at most 256 variants each), each
    chunk's rows are appended to ``out`` as they arrive, and a task whose worker dies is run
    again; one whose retries are spent raises ``chaindyn._sweep_ray.RaySweepFailed`` with the
    finished rows kept. A cluster that does not answer at ``address`` within 30 s
    (``CHAINDYN_RAY_CONNECT_TIMEOUT``) raises ``chaindyn._sweep_ray.RayConnectError`` (a
    closed port at once). ``threads`` is the local backend's only; the Ray backend validates
    on this machine's cores.

    Every variant is built before any runs: a bad one raises ``ValueError`` naming the variant,
    its axis values and the key, and nothing is written. A run that fails, diverges or stops
    at a joint limit is a row with that ``status``, not an error; one that completed but failed
    a check has ``status`` ``"checks"`` and the failed checks' keys in ``failed_checks``. Ctrl-C stops the sweep with
    its finished rows on disk and raises ``KeyboardInterrupt``.

    Example (``lift.toml`` from ``chaindyn default-scenario > lift.toml``)::

        table = chaindyn.sweep({"base": "lift.toml",
                                "set": {"simulation.duration": 1.0},
                                "axis": [{"key": "object.mass", "values": [1.0, 2.0, 3.0]}]},
                               "mass_sweep")
        df = pandas.read_parquet(table)       # one row per variant
    """
    outp = pathlib.Path(os.fspath(out))
    if backend not in ("local", "ray"):
        raise ValueError(f"backend: expected 'local' or 'ray', got {backend!r}")
    _tables.require()
    if isinstance(path_or_spec, dict):
        try:
            text: Optional[str] = json.dumps(path_or_spec, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ValueError(f"sweep spec: {e}") from None
        path: Optional[str] = None
    else:
        text, path = None, os.fspath(path_or_spec)
    if backend == "ray":
        if threads is not None:
            raise ValueError("threads: the local backend's option; the Ray backend uses the cluster's CPUs")
        from . import _sweep_ray
        from ._chaindyn import _SweepPlan

        plan = _SweepPlan.load(path, text, os.getcwd())
        counts = _sweep_ray.run(plan, outp, address, chunk, quiet)
        if not quiet:
            print(
                f"{counts['variants']} variants in {counts['wall_time']:.2f} s on Ray: {counts['ok']} ok, {counts['checks']} checks, {counts['failed']} failed, "
                f"{counts['diverged']} diverged, {counts['limit']} stopped at a limit, {counts['slip']} at a lost grasp, {counts['lost']} dropped; results: {outp / 'results.parquet'}"
            )
        return outp / "results.parquet"
    if address is not None or chunk is not None:
        raise ValueError("address and chunk: options of backend='ray'")
    done = _sweep(path, text, os.getcwd(), str(outp), threads, quiet)
    if done["interrupted"]:
        raise KeyboardInterrupt(f"sweep interrupted: {done['rows']} of {done['variants']} rows done and kept in {outp}; run it again to finish")
    return outp / "results.parquet"
