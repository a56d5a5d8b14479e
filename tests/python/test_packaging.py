"""A lean package: the installed extension carries no debug information and no symbol table
(the release profile has `debug = 0`, maturin strips), so the wheel stays small. The figures
measured when this was written: extension 8.37 MB, wheel 3.1 MB (it was 63 MB and 15.8 MB with
debug info); 10.6 MB once the command line gained sweeps (the `parquet` crate's writer and
reader, about 2.2 MB); 11.96 MB later, 10.96 MB (wheel 4.11 MB) once the cold crates (Parquet,
MCAP, zstd, TOML, clap) were built for size and the extension linked with identical code
folding; 10.23 MB (wheel 3.97 MB) with fat LTO for the extension (pyproject.toml); 10.32 MB
with later work, 10.21 MB with the cold crates at opt-level z; 10.31 MB with later work, then
8.85 MB once the package wrote and read the sweeps' tables with pyarrow (the extension links
no Parquet code); 9.15 MB with the k-arm closed chain, 9.24 MB with the frictional arms' plant
and the step Jacobians. The goal of 8.0 MB is not reached (docs/performance.md)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

import chaindyn._chaindyn as ext

LIMIT = 9_800_000  # a regression guard (9.67 MB measured); debug info alone is ~55 MB


def _section_names(data: bytes) -> list[str]:
    """The section names of a 64-bit little-endian ELF file (Linux wheels)."""
    assert data[:4] == b"\x7fELF" and data[4] == 2 and data[5] == 1
    shoff = int.from_bytes(data[0x28:0x30], "little")
    shentsize = int.from_bytes(data[0x3A:0x3C], "little")
    shnum = int.from_bytes(data[0x3C:0x3E], "little")
    shstrndx = int.from_bytes(data[0x3E:0x40], "little")
    def header(i):
        h = data[shoff + i * shentsize: shoff + (i + 1) * shentsize]
        return int.from_bytes(h[0:4], "little"), int.from_bytes(h[0x18:0x20], "little"), int.from_bytes(h[0x20:0x28], "little")
    _, str_off, str_size = header(shstrndx)
    table = data[str_off:str_off + str_size]
    names = []
    for i in range(shnum):
        name_off = header(i)[0]
        names.append(table[name_off:table.index(b"\0", name_off)].decode())
    return names


def test_the_extension_is_stripped_and_small():
    path = Path(ext.__file__)
    data = path.read_bytes()
    if data[:4] != b"\x7fELF":
        pytest.skip("not an ELF extension")
    names = _section_names(data)
    assert ".text" in names
    assert not [n for n in names if n.startswith(".debug")], names
    assert ".symtab" not in names, "the extension keeps its symbol table (not stripped)"
    assert len(data) <= LIMIT, f"{path.name} is {len(data) / 1e6:.1f} MB"


# --- one feature set: every build of the workspace compiles each shared crate the same way ----

ROOT = Path(__file__).resolve().parents[2]
TREE_LINE = re.compile(r"^(\S+) (v\S+)(?: \([^)]*\))* \[([^\]]*)\]")


def _feature_sets(*args: str) -> dict[tuple[str, str], set[str]]:
    """(crate, version) -> the feature sets it is compiled with, in the build `cargo tree` shows
    for these arguments."""
    p = subprocess.run(["cargo", "tree", "--locked", "-q", "--prefix", "none", "-f", "{p} [{f}]", *args],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    sets: dict[tuple[str, str], set[str]] = {}
    for line in p.stdout.splitlines():
        m = TREE_LINE.match(line)
        if m:
            sets.setdefault((m[1], m[2]), set()).add(m[3])
    assert sets, p.stdout
    return sets


def test_the_test_build_compiles_every_crate_the_extension_and_the_binary_need():
    """`cargo test -p chaindyn -p chaindyn-cli` (with the dev-dependencies), the extension
    (maturin builds chaindyn-py) and the README's `cargo run -p chaindyn-cli` ask the same
    features of every crate they share, so that neither of the last two compiles a crate again
    (crates/chaindyn-cli/Cargo.toml, "One feature set")."""
    if shutil.which("cargo") is None:
        pytest.skip("no cargo on PATH")
    test = _feature_sets("-p", "chaindyn", "-p", "chaindyn-cli", "-e", "all")
    for name, args in (("the extension", ("-p", "chaindyn-py", "-e", "no-dev")),
                       ("cargo run -p chaindyn-cli", ("-p", "chaindyn-cli", "-e", "no-dev"))):
        other = _feature_sets(*args)
        differ = {k: (sorted(test[k]), sorted(v)) for k, v in other.items() if k in test and not v <= test[k]}
        assert not differ, f"{name} compiles these crates with other features than the tests: {differ}"
