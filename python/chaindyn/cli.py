"""The ``chaindyn`` console command (installed by ``pip install .``).

    chaindyn simulate [SCENARIO.toml] --out run.mcap [--quiet] [--strict]
    chaindyn recover run.mcap.partial [--out run.mcap]
    chaindyn default-scenario
    chaindyn plot run.mcap [--out DIR] [--times T1,T2,…]
    chaindyn plot SWEEP_DIR [--metric M] [--x KEY] [--y KEY] [--lines]
    chaindyn sweep SWEEP.toml --out DIR [--threads N] [--quiet]
    chaindyn sweep SWEEP.toml --out DIR --ray [ADDRESS] [--chunk N] [--quiet]

It runs the same code as the Rust binary (``cargo run --release -p chaindyn-cli -- …``), except
``plot``, which is Python's (``chaindyn.plot``, the ``plot`` extra: matplotlib), and ``sweep
--ray``, the Ray backend of :func:`chaindyn.sweep` (the ``ray`` extra).
"""

from __future__ import annotations

import sys

from ._chaindyn import cli_main


def run(args: "list[str]") -> int:
    """Run ``chaindyn`` with the command-line arguments ``args`` (without the program name) in
    this process, as the console command would, and return its exit status: 0 done, 1 a
    failure (a bad scenario, a diverged run), 2 a usage error, 3 a check of the scenario's
    ``[checks]`` table failed under ``--strict`` (the log is complete), 130 interrupted."""
    if args[:1] == ["plot"]:
        from .plot import main as plot_main

        return plot_main(args[1:])
    if args[:1] == ["sweep"] and any(a == "--ray" or a.startswith("--ray=") for a in args[1:]):
        return _sweep_on_ray(args[1:])
    return int(cli_main(["chaindyn", *args]))


def _sweep_on_ray(args: "list[str]") -> int:
    """``chaindyn sweep SWEEP.toml --out DIR --ray [ADDRESS]``: the Ray backend."""
    import argparse

    from .sweeps import sweep

    p = argparse.ArgumentParser(prog="chaindyn sweep", description="Run every variant of a sweep file on a Ray cluster.")
    p.add_argument("sweep", help="sweep file (TOML)")
    p.add_argument("-o", "--out", required=True, help="output folder")
    p.add_argument("--ray", nargs="?", const="", metavar="ADDRESS", help="no ADDRESS: a local cluster; 'auto': the running one")
    p.add_argument("--chunk", type=int, help="variants per Ray task")
    p.add_argument("-q", "--quiet", action="store_true")
    a = p.parse_args(args)
    try:
        sweep(a.sweep, a.out, quiet=a.quiet, backend="ray", address=a.ray or None, chunk=a.chunk)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted: the finished rows are kept in '{a.out}'; run the same command again to finish", file=sys.stderr)
        return 130
    return 0


def main() -> None:
    """The console command's entry point: ``run(sys.argv[1:])``, its status as the exit code."""
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
