"""The ``chaindyn`` console command (installed by ``pip install .``).

    chaindyn simulate [SCENARIO.toml] --out run.mcap [--quiet]
    chaindyn recover run.mcap.partial [--out run.mcap]
    chaindyn default-scenario

It runs the same code as the Rust binary (``cargo run --release -p chaindyn-cli -- …``).
"""

import sys

from ._chaindyn import cli_main


def main() -> None:
    sys.exit(cli_main(["chaindyn", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
