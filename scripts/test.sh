#!/usr/bin/env bash
# The whole test suite (Rust + Python) on a fresh machine:
#   1. a venv at .venv (created if missing) with the Python test dependencies: numpy,
#      pytest, maturin, the Pinocchio oracle (pin, example-robot-data), mcap, matplotlib and
#      hypothesis, and mypy (pinned: tests/python/test_stubs_mypy.py runs `mypy --strict` on the
#      type stubs and `mypy.stubtest` against the built module). The performance-comparison
#      peers (mujoco, dynibo, cmeel-eigen: the `compare` extra) are installed only with
#      CHAINDYN_COMPARE=1; without them
#      benches/compare.py (and its test) skips them and says so;
#   2. cargo test --release -p chaindyn -p chaindyn-cli (the core crate's unit, integration
#      and doc tests, including the check that every file of tests/rust/ is registered, and
#      the CLI's tests);
#   3. the core's API documentation: cargo doc (release, no dependencies) with every rustdoc
#      warning an error, so that a broken or private intra-doc link, or a public item without
#      documentation (the crate's `#![warn(missing_docs)]`), fails the suite;
#   4. pip install . (the chaindyn-py bindings through maturin, release) and pytest
#      tests/python; a run that collects no test fails.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT="$(pwd)"

VENV="$ROOT/.venv"
if [[ ! -x "$VENV/bin/python" ]]; then
    echo "== creating venv at $VENV"
    python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
export PATH="$VENV/bin:$PATH"
export PYO3_PYTHON="$PY"
export VIRTUAL_ENV="$VENV"

echo "== installing Python test dependencies"
"$PY" -m pip install --quiet --disable-pip-version-check \
    "numpy>=1.21" pytest "maturin>=1.7,<2" "pin==4.1.*" "example-robot-data==6.0.*" "mcap>=1.1,<2" "matplotlib>=3.7,<4" "hypothesis>=6,<7" "mypy==2.4.1" "scipy>=1.7"
# Peers of the performance comparison, only when asked for (benches/compare.py skips, and says
# so, any that is missing).
if [[ "${CHAINDYN_COMPARE:-0}" == 1 ]]; then
    "$PY" -m pip install --quiet --disable-pip-version-check "mujoco==4.0.*" "dynibo==0.5.*" "cmeel-eigen==3.4.*" \
        || echo "warning: a comparison peer (mujoco, dynibo, cmeel-eigen) did not install; benches/compare.py will skip it"
fi

echo "== cargo test --release -p chaindyn -p chaindyn-cli"
cargo test --release -p chaindyn -p chaindyn-cli

echo "== cargo doc --release -p chaindyn --no-deps (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --release -p chaindyn --no-deps

echo "== pip install . (maturin, release)"
"$PY" -m pip install --quiet --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps .

echo "== pytest tests/python"
# Run from tests/python's parent with the installed package (not ./python) on the path.
set +e
"$PY" -m pytest tests/python -q -p no:cacheprovider
rc=$?
set -e
if [[ $rc -eq 5 ]]; then
    echo "pytest collected no tests: failing" >&2
    exit 1
fi
exit $rc
