"""The ``chaindyn`` console command (installed by ``pip install .``).

    chaindyn simulate [SCENARIO.toml] --out run.mcap [--quiet]
    chaindyn recover run.mcap.partial [--out run.mcap]
    chaindyn default-scenario
    chaindyn plot run.mcap [--out DIR] [--times T1,T2,…]

It runs the same code as the Rust binary (``cargo run --release -p chaindyn-cli -- …``), except
``plot``, which is Python's (``chaindyn.plot``, the ``plot`` extra: matplotlib).
"""

import sys

from ._chaindyn import cli_main


def main() -> None:
    args = sys.argv[1:]
    if args[:1] == ["plot"]:
        from .plot import main as plot_main

        sys.exit(plot_main(args[1:]))
    sys.exit(cli_main(["chaindyn", *args]))


if __name__ == "__main__":
    main()
