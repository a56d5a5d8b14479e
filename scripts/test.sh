#!/usr/bin/env bash
# The whole test suite (Rust + Python) on a fresh machine:
#   1. a venv at .venv (created if missing) with the Python test dependencies: numpy,
#      pytest and pytest-xdist (the Python tests run on every core), maturin, the Pinocchio
#      oracle (pin, example-robot-data), mcap, matplotlib and
#      hypothesis, pyarrow (the package writes and reads the sweeps' Parquet tables with it), Ray (the sweeps' Ray backend, on a local cluster), and mypy (pinned: tests/python/test_stubs_mypy.py runs `mypy --strict` on the
#      type stubs and `mypy.stubtest` against the built module). The performance-comparison
#      peers (mujoco, dynibo, cmeel-eigen: the `compare` extra) are installed only with
#      CHAINDYN_COMPARE=1; without them
#      benches/compare.py (and its test) skips them and says so. This install (mostly
#      downloads) runs in the background while the cargo steps compile; step 4 waits for it;
#   2. cargo test --release -p chaindyn -p chaindyn-cli (the core crate's unit, integration
#      and doc tests, and the CLI's): one integration-test binary per crate, tests/rust/main.rs
#      and crates/chaindyn-cli/tests/main.rs, whose `registered` module fails when a file of
#      either test folder is not one of their modules;
#   3. the core's API documentation: cargo doc (release, no dependencies) with every rustdoc
#      warning an error, so that a broken or private intra-doc link, or a public item without
#      documentation (the crate's `#![warn(missing_docs)]`), fails the suite;
#   4. pip install . (the chaindyn-py bindings through maturin, release) and pytest
#      tests/python, spread over the cores by pytest-xdist (one test file per worker at a
#      time, so a file's module fixtures are built once); a run that collects no test fails.
#
# The cargo steps and maturin share one target directory (CARGO_TARGET_DIR, or ./target), the
# release profile and one feature set of every crate (crates/chaindyn-cli/Cargo.toml, "One
# feature set"), so each crate is compiled once: maturin compiles only the bindings and pyo3,
# and the README's `cargo run --release -p chaindyn-cli` after the suite compiles nothing.
#
# The fuzzers and property tests run a small count of every kind of case; CHAINDYN_LONG=1
# runs the long counts (tests/rust/support/fuzz.rs `cases`, tests/python/counts.py `cases`).
#
# Usage: bash scripts/test.sh [--quick]
#   --quick  reruns only what changed since the last run that passed, judged by hashes of the
#            inputs kept in <target dir>/suite-stamps (and .venv for the install):
#            - the pip install of the test dependencies is skipped when their list is the
#              one installed last;
#            - cargo test and cargo doc run only when a Rust input changed (Cargo.toml,
#              Cargo.lock, crates/, tests/rust/, models/, examples/, benches/); cargo then
#              rebuilds only what changed;
#            - pip install . is skipped when the extension's inputs (Cargo.toml, Cargo.lock,
#              crates/ but the CLI's integration tests, python/, pyproject.toml) are those of
#              the last install (a change to the tests alone does not relink the extension);
#            - pytest runs every test when the package, a shared helper of tests/python, a
#              model or an example changed; otherwise only the test files that changed, plus
#              those that read the documentation when a Markdown file changed; nothing when
#              nothing changed. A run that fails records nothing, so the next one reruns it.
#   Without --quick every step runs (CI: .ci/run). Either way each phase's wall and CPU
#   time is printed at the end, one line per phase.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT="$(pwd)"

QUICK=0
for arg in "$@"; do
    case "$arg" in
        --quick) QUICK=1 ;;
        *) echo "usage: bash scripts/test.sh [--quick]" >&2; exit 2 ;;
    esac
done

VENV="$ROOT/.venv"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
STAMPS="$TARGET/suite-stamps"
mkdir -p "$STAMPS"

# ---- Phase timing: wall time from the clock, CPU time (user + sys of the commands run) from
# the shell's `times`.
PHASES=()
# (`times` runs in this shell, not in a subshell, whose counts would start from zero.)
_CPU=0
_cpu() {
    # (one file per shell: the dependencies' install times itself in a background subshell)
    local file="$STAMPS/.times.$BASHPID"
    times > "$file"
    _CPU=$(awk 'NR == 2 { n = split($0, f, " "); s = 0; for (i = 1; i <= n; i++) { split(f[i], p, "m"); sub("s", "", p[2]); s += p[1] * 60 + p[2] } print s }' "$file")
    rm -f "$file"
}
_phase_name=""
_phase_t0=0
_phase_c0=0
phase_begin() {
    _phase_name="$1"
    _phase_t0=$(date +%s.%N)
    _cpu
    _phase_c0=$_CPU
    echo "== $1"
}
phase_end() {
    local note="${1:-}"
    [[ -z "$_phase_name" ]] && return 0
    local t1 c1
    t1=$(date +%s.%N)
    _cpu
    c1=$_CPU
    PHASES+=("$(awk -v n="$_phase_name" -v a="$_phase_t0" -v b="$t1" -v c="$_phase_c0" -v d="$c1" -v x="$note" \
        'BEGIN { printf "%-50s %7.1f s wall %7.1f s cpu%s", n, b - a, d - c, (x == "" ? "" : "  (" x ")") }')")
    _phase_name=""
}
report() {
    local rc=$?
    [[ -n "$_phase_name" ]] && phase_end "failed"
    # A step failed while the dependencies install in the background: let the install finish
    # (a half-written venv would be reused by the next run).
    if [[ -n "${DEPS_PID:-}" ]]; then
        wait "$DEPS_PID" 2> /dev/null || true
        [[ -f "$STAMPS/.deps-phase" ]] && mapfile -t -O "${#PHASES[@]}" PHASES < "$STAMPS/.deps-phase"
        rm -f "$STAMPS/.deps-phase"
    fi
    echo "== phase times"
    local p
    for p in "${PHASES[@]}"; do echo "   $p"; done
    exit $rc
}
trap report EXIT

# ---- Input hashes for --quick: the content of the files (tracked or not, unless ignored)
# under the given paths; a symbolic link by its target.
hash_of() {
    (cd "$ROOT" && git ls-files -co --exclude-standard -z -- "$@" | python3 -c '
import hashlib, os, sys
h = hashlib.sha1()
for name in sorted(n for n in sys.stdin.buffer.read().split(b"\0") if n):
    h.update(name + b"\0")
    if os.path.islink(name):
        h.update(b"link " + os.readlink(name))
    elif os.path.isfile(name):
        with open(name, "rb") as f:
            h.update(hashlib.sha1(f.read()).digest())
print(h.hexdigest())')
}
if ! git -C "$ROOT" rev-parse --is-inside-work-tree > /dev/null 2>&1; then
    # Not a git checkout: no file list, so nothing counts as unchanged.
    hash_of() { date +%s%N; }
fi
stamp_is() { [[ -f "$STAMPS/$1" && "$(cat "$STAMPS/$1")" == "$2" ]]; }

PY="$VENV/bin/python"
export PATH="$VENV/bin:$PATH"
export PYO3_PYTHON="$PY"
export VIRTUAL_ENV="$VENV"

if [[ ! -x "$PY" ]]; then
    echo "== creating venv at $VENV"
    python3 -m venv "$VENV"
fi
DEPS=("numpy>=1.21" pytest "pytest-xdist>=3,<4" "maturin>=1.7,<2" "pin==4.1.*" "example-robot-data==6.0.*" "mcap>=1.1,<2" "matplotlib>=3.7,<4" "hypothesis>=6,<7" "mypy==2.4.1" "scipy>=1.7" "pyarrow>=14" "ray>=2.9,<3")
DEPS_HASH=$(printf '%s\n' "${DEPS[@]}" "compare=${CHAINDYN_COMPARE:-0}" | sha1sum | cut -d' ' -f1)
DEPS_PID=""
if [[ $QUICK == 1 && -f "$VENV/.chaindyn-deps" && "$(cat "$VENV/.chaindyn-deps")" == "$DEPS_HASH" ]]; then
    phase_begin "python test dependencies"
    phase_end "skipped: unchanged"
else
    # In the background, beside the cargo steps (the install is mostly downloads); its phase
    # line is written to a file and added to the others when it is waited for.
    rm -f "$VENV/.chaindyn-deps" "$STAMPS/.deps-phase"
    (
        phase_begin "python test dependencies (beside the cargo steps)"
        "$PY" -m pip install --quiet --disable-pip-version-check "${DEPS[@]}"
        # Peers of the performance comparison, only when asked for (benches/compare.py skips,
        # and says so, any that is missing).
        if [[ "${CHAINDYN_COMPARE:-0}" == 1 ]]; then
            "$PY" -m pip install --quiet --disable-pip-version-check "mujoco==4.0.*" "dynibo==0.5.*" "cmeel-eigen==3.4.*" \
                || echo "warning: a comparison peer (mujoco, dynibo, cmeel-eigen) did not install; benches/compare.py will skip it"
        fi
        echo "$DEPS_HASH" > "$VENV/.chaindyn-deps"
        phase_end
        printf '%s\n' "${PHASES[@]}" > "$STAMPS/.deps-phase"
    ) &
    DEPS_PID=$!
fi
# Waits for the background install; fails the suite if it failed.
wait_for_deps() {
    [[ -z "$DEPS_PID" ]] && return 0
    local rc=0
    wait "$DEPS_PID" || rc=$?
    DEPS_PID=""
    if [[ -f "$STAMPS/.deps-phase" ]]; then
        local line
        while IFS= read -r line; do PHASES+=("$line"); done < "$STAMPS/.deps-phase"
        rm -f "$STAMPS/.deps-phase"
    fi
    if [[ $rc -ne 0 ]]; then
        echo "error: installing the Python test dependencies failed (exit $rc)" >&2
        exit 1
    fi
}

RUST_HASH=$(hash_of Cargo.toml Cargo.lock crates tests/rust models examples benches)
phase_begin "cargo test --release -p chaindyn -p chaindyn-cli"
if [[ $QUICK == 1 ]] && stamp_is rust-tests "$RUST_HASH"; then
    phase_end "skipped: unchanged"
else
    rm -f "$STAMPS/rust-tests"
    cargo test --release -p chaindyn -p chaindyn-cli
    echo "$RUST_HASH" > "$STAMPS/rust-tests"
    phase_end
fi

phase_begin "cargo doc --release -p chaindyn --no-deps"
if [[ $QUICK == 1 ]] && stamp_is rust-doc "$RUST_HASH"; then
    phase_end "skipped: unchanged"
else
    rm -f "$STAMPS/rust-doc"
    # Warnings are errors.
    RUSTDOCFLAGS="-D warnings" cargo doc --release -p chaindyn --no-deps
    echo "$RUST_HASH" > "$STAMPS/rust-doc"
    phase_end
fi

wait_for_deps
PKG_HASH=$(hash_of Cargo.toml Cargo.lock crates python pyproject.toml ':(exclude,glob)crates/*/tests/**')
phase_begin "pip install . (maturin, release)"
if [[ $QUICK == 1 && -f "$VENV/.chaindyn-install" && "$(cat "$VENV/.chaindyn-install")" == "$PKG_HASH" ]]; then
    phase_end "skipped: unchanged"
else
    rm -f "$VENV/.chaindyn-install"
    "$PY" -m pip install --quiet --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps .
    echo "$PKG_HASH" > "$VENV/.chaindyn-install"
    phase_end
fi

phase_begin "pytest tests/python"
# What the Python tests read besides their own files: the package, the shared helpers, the
# models and examples (any change: every test reruns), and the Markdown files (the tests that
# read the documentation rerun).
mapfile -t TEST_FILES < <(cd "$ROOT" && git ls-files -co --exclude-standard -- 'tests/python/test_*.py' | LC_ALL=C sort)
PY_SHARED_HASH=$(printf '%s\n' "$PKG_HASH" "$(hash_of models examples scripts ':(glob)tests/python/*' ':(exclude,glob)tests/python/test_*.py')")
DOCS_HASH=$(hash_of ':(glob)**/*.md')
SELECT=()
if [[ $QUICK == 1 ]] && stamp_is pytest-shared "$PY_SHARED_HASH"; then
    for f in "${TEST_FILES[@]}"; do
        key="pytest-$(basename "$f")"
        if ! stamp_is "$key" "$(sha1sum "$f" | cut -d' ' -f1)"; then
            SELECT+=("$f")
        elif ! stamp_is pytest-docs "$DOCS_HASH" && grep -qE 'README|docs/|\.md\b' "$f"; then
            SELECT+=("$f")
        fi
    done
    if [[ ${#SELECT[@]} -eq 0 ]]; then
        phase_end "skipped: unchanged"
        exit 0
    fi
    echo "   (only ${#SELECT[@]} of ${#TEST_FILES[@]} test files changed or read what changed: ${SELECT[*]})"
    for f in "${SELECT[@]}"; do rm -f "$STAMPS/pytest-$(basename "$f")"; done
else
    SELECT=(tests/python)
    rm -f "$STAMPS"/pytest-*
fi
# Run from tests/python's parent with the installed package (not ./python) on the path.
set +e
"$PY" -m pytest "${SELECT[@]}" -q -p no:cacheprovider -n auto --dist loadfile
rc=$?
set -e
if [[ $rc -eq 5 ]]; then
    echo "pytest collected no tests: failing" >&2
    exit 1
fi
if [[ $rc -eq 0 ]]; then
    echo "$PY_SHARED_HASH" > "$STAMPS/pytest-shared"
    echo "$DOCS_HASH" > "$STAMPS/pytest-docs"
    for f in "${TEST_FILES[@]}"; do sha1sum "$f" | cut -d' ' -f1 > "$STAMPS/pytest-$(basename "$f")"; done
    phase_end
else
    phase_end "failed"
fi
exit $rc
