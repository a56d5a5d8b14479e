"""Sweep backends against the ideal: `variants` runs of the default task (examples/lift.toml)
shortened to `duration` s, on `threads` threads (local backend) and on a local Ray cluster of as
many CPUs, against (variants × one run's time) / threads, one run's time measured in the same
process as the mean of a serial sweep of `serial` variants (one thread: no contention). Also the
table's size per row.

    python benches/sweep.py [--variants 512] [--threads 2] [--duration 1.0] [--serial 32] [--no-ray]

Prints the figures; the goals: the local backend within 1.15× of the ideal, the Ray backend
within 1.5× of the local backend (its cluster's start, printed, is not counted; a first small
sweep starts its workers).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Dict

import chaindyn

ROOT = Path(__file__).resolve().parents[1]


def sweep(out: Path, n: int, threads: int, duration: float, **options: Any) -> float:
    spec = {
        "base": str(ROOT / "examples" / "lift.toml"),
        "set": {"simulation.duration": duration},
        # Masses around the default's 2 kg: every variant does the same work.
        "axis": [{"key": "object.mass", "linspace": [1.9, 2.1, n]}],
    }
    t = time.perf_counter()
    if options.get("backend") == "ray":
        chaindyn.sweep(spec, out, **options)
    else:
        chaindyn.sweep(spec, out, threads=threads)
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", type=int, default=512)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--serial", type=int, default=32)
    p.add_argument("--no-ray", action="store_true")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        one = sweep(Path(d) / "serial", a.serial, 1, a.duration) / a.serial
        wall = sweep(Path(d) / "parallel", a.variants, a.threads, a.duration)
        size = os.path.getsize(Path(d) / "parallel" / "results.parquet")
        ideal = a.variants * one / a.threads
        print(f"one run ({a.duration} s simulated, serial sweep of {a.serial}): {one * 1e3:.1f} ms")
        print(f"local: {a.variants} variants on {a.threads} threads: {wall:.2f} s; ideal {ideal:.2f} s; ratio {wall / ideal:.3f}")
        print(f"results.parquet: {size} bytes, {size / a.variants:.0f} bytes per row")
        if a.no_ray:
            return
        try:
            import ray
        except ImportError:
            print("ray: not installed (pip install 'chaindyn[ray]'); skipped")
            return
        t = time.perf_counter()
        ray.init(num_cpus=a.threads, include_dashboard=False, log_to_driver=False)
        start = time.perf_counter() - t
        try:
            options: Dict[str, Any] = {"backend": "ray"}
            warm = sweep(Path(d) / "warm", 2 * a.threads, a.threads, a.duration, **options)
            on_ray = sweep(Path(d) / "ray", a.variants, a.threads, a.duration, **options)
        finally:
            ray.shutdown()
        print(f"ray: local cluster of {a.threads} CPUs (start {start:.1f} s, first sweep {warm:.1f} s, not counted): {on_ray:.2f} s; ratio to local {on_ray / wall:.3f}, to ideal {on_ray / ideal:.3f}")


if __name__ == "__main__":
    main()
