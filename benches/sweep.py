"""Sweep throughput: N variants of the default lift shortened to 1 s, on the local backend and on
a local Ray cluster, against the ideal (N × one run's time) / cores.

    python benches/sweep.py [--variants 512] [--cores 2] [--no-ray]

One run's time is the median of single-variant sweeps' rows (`wall_time`, the run alone: its
scenario built, simulated and summarised), measured in this process before the sweeps, so the
three figures come from one run of this script on one machine state. The Ray cluster is started
before its sweep and its start is not counted (it is printed). Prints one line per backend:
wall time, ratio to the ideal, and (Ray) ratio to the local backend.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import chaindyn
from chaindyn._chaindyn import _SweepPlan

ROOT = Path(__file__).resolve().parents[1]
LIFT = ROOT / "examples" / "lift.toml"


def spec(n: int) -> dict:
    # n distinct variants: object masses spread over ±20 % of the lift's 2 kg.
    return {
        "base": str(LIFT),
        "set": {"simulation.duration": 1.0},
        "axis": [{"key": "object.mass", "linspace": [1.6, 2.4, n]}],
    }


def one_run_time(repeats: int) -> float:
    import json

    plan = _SweepPlan.load(None, json.dumps(spec(repeats)), os.getcwd())
    names = [c for c, _ in plan.columns()]
    w = names.index("wall_time")
    rows = plan.run_chunk(list(range(repeats)))
    return statistics.median(r[w] for r in rows)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--variants", type=int, default=512)
    p.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    p.add_argument("--no-ray", action="store_true")
    a = p.parse_args()
    n, cores = a.variants, a.cores
    t1 = one_run_time(16)
    ideal = n * t1 / cores
    print(f"one run (1 s of the lift): {t1 * 1e3:.2f} ms median of 16; ideal for {n} variants on {cores} cores: {ideal:.2f} s")
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        chaindyn.sweep(spec(n), Path(tmp) / "local", threads=cores)
        local = time.perf_counter() - t
        print(f"local backend: {local:.2f} s, {local / ideal:.3f}x the ideal")
        if a.no_ray:
            return 0
        try:
            import ray
        except ImportError:
            print("ray: not installed (pip install 'chaindyn[ray]'); skipped")
            return 0
        t = time.perf_counter()
        ray.init(num_cpus=cores, include_dashboard=False, log_to_driver=False)
        start = time.perf_counter() - t
        try:
            # A first small sweep starts the workers (part of the cluster's start).
            chaindyn.sweep(spec(cores), Path(tmp) / "warm", backend="ray")
            t = time.perf_counter()
            chaindyn.sweep(spec(n), Path(tmp) / "ray", backend="ray")
            on_ray = time.perf_counter() - t
        finally:
            ray.shutdown()
        print(f"ray backend (local cluster, {cores} CPUs; its start, {start:.1f} s, excluded): {on_ray:.2f} s, {on_ray / ideal:.3f}x the ideal, {on_ray / local:.3f}x the local backend")
    return 0


if __name__ == "__main__":
    sys.exit(main())
