#!/usr/bin/env bash
# Instruction counts (callgrind) of the hot paths, for one or more git revisions, in one run:
#
#   bash scripts/callgrind.sh [REV ...]        # default: HEAD and the working tree
#
# For each revision, builds `examples/profile_step.rs` in release (in a temporary worktree under
# target/callgrind/src-<rev>, removed at the end, sharing this checkout's target directory for
# the dependencies) and counts, per call, the instructions of one RK4 step of the default two-Panda task, the
# decoupled controller, the constrained forward dynamics, and the Panda CRBA and RNEA.
# The special revision `WORKTREE` is the current working tree, uncommitted changes included.
# Needs valgrind. Instruction counts do not depend on the machine's load.
#
# Every revision is built with ONE codegen unit (CALLGRIND_CODEGEN_UNITS, default 1; `profile`
# keeps the release profile's 4). With 4 units the counts follow how the compiler happens to
# split the crate, not the code: between revisions that do not touch the measured functions,
# RNEA's count moved by -1.3 % and +1.7 %, CRBA's by +1.3 %; with one unit the same revisions
# gave identical counts (the step within 7 instructions of 127,420). A change of the code
# itself shows in both.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT="$(pwd)"
K="${CALLGRIND_K:-1000}"
CGU="${CALLGRIND_CODEGEN_UNITS:-1}"
if [[ "$CGU" != profile ]]; then
    export CARGO_PROFILE_RELEASE_CODEGEN_UNITS="$CGU"
fi
revs=("$@")
[[ ${#revs[@]} -eq 0 ]] && revs=(HEAD WORKTREE)
command -v valgrind >/dev/null || { echo "error: valgrind is not installed" >&2; exit 1; }

OUT="$ROOT/target/callgrind"
mkdir -p "$OUT"
declare -A per_call=([step]=$((2 * K)) [controller]=$K [fd]=$K [crba]=$K [rnea]=$K)

# The revisions' source trees this run checked out, removed (with their git worktree entries)
# when it ends, however it ends.
made=()
cleanup() {
    local d
    for d in "${made[@]}"; do git worktree remove --force "$d" 2>/dev/null || true; done
    git worktree prune 2>/dev/null || true
}
trap cleanup EXIT

echo "instructions per call; codegen units: $CGU"
printf '%-12s %12s %12s %12s %12s %12s\n' revision step controller fd crba rnea
for rev in "${revs[@]}"; do
    if [[ "$rev" == WORKTREE ]]; then
        src="$ROOT"
        tag=worktree
    else
        sha="$(git rev-parse --short=12 "$rev^{commit}")"
        tag="$sha"
        src="$OUT/src-$sha"
        if [[ ! -d "$src" ]]; then
            git worktree add --detach -q "$src" "$sha"
            made+=("$src")
        fi
    fi
    # Each source tree gets its own target dir, seeded from this checkout's so that the
    # dependencies are not rebuilt (cargo keys them by version, not by path).
    # CALLGRIND_TARGET: one target dir for every revision (the dependencies are built once;
    # each revision's binary is measured right after it is built).
    tgt="${CALLGRIND_TARGET:-$OUT/target-$tag}"
    if [[ ! -d "$tgt" && -d "$ROOT/target/release" ]]; then
        mkdir -p "$tgt" && cp -r "$ROOT/target/release" "$tgt/release"
    fi
    CARGO_TARGET_DIR="$tgt" cargo build --quiet --release --manifest-path "$src/Cargo.toml" -p chaindyn --example profile_step
    bin="$tgt/release/examples/profile_step"
    row=()
    for f in step controller fd crba rnea; do
        cg="$OUT/cg-$tag-$f.out"
        valgrind --tool=callgrind --callgrind-out-file="$cg" --toggle-collect="profile_step::$f*" \
            "$bin" "$K" >/dev/null 2>&1
        total="$(grep -E '^(summary|totals):' "$cg" | head -1 | awk '{print $2}')"
        row+=("$(awk -v t="$total" -v n="${per_call[$f]}" 'BEGIN { printf "%.1f", t / n }')")
    done
    printf '%-12s %12s %12s %12s %12s %12s\n' "$tag" "${row[@]}"
done
