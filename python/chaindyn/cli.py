"""The ``chaindyn`` console command (installed by ``pip install .``).

    chaindyn simulate [SCENARIO.toml] --out run.mcap [--quiet] [--strict]
    chaindyn recover run.mcap.partial [--out run.mcap]
    chaindyn default-scenario
    chaindyn plot run.mcap [--out DIR] [--times T1,T2,…]

It runs the same code as the Rust binary (``cargo run --release -p chaindyn-cli -- …``), except
``plot``, which is Python's (``chaindyn.plot``, the ``plot`` extra: matplotlib).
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
    return int(cli_main(["chaindyn", *args]))


def main() -> None:
    """The console command's entry point: ``run(sys.argv[1:])``, its status as the exit code."""
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
