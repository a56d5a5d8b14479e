"""A lean package: the installed extension carries no debug information and no symbol table
(the release profile has `debug = 0`, maturin strips), so the wheel stays small. The figures
measured when this was written: extension 8.37 MB, wheel 3.1 MB (it was 63 MB and 15.8 MB with
debug info); 10.6 MB once the command line gained sweeps (the `parquet` crate's writer and
reader, about 2.2 MB); 11.96 MB later, 10.96 MB (wheel 4.11 MB) once the cold crates (Parquet,
MCAP, zstd, TOML, clap) were built for size and the extension linked with identical code
folding."""

from __future__ import annotations

from pathlib import Path

import chaindyn._chaindyn as ext

LIMIT = 11 * 1024 * 1024  # a regression guard (10.96 MB measured); debug info alone is ~55 MB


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
        import pytest

        pytest.skip("not an ELF extension")
    names = _section_names(data)
    assert ".text" in names
    assert not [n for n in names if n.startswith(".debug")], names
    assert ".symtab" not in names, "the extension keeps its symbol table (not stripped)"
    assert len(data) <= LIMIT, f"{path.name} is {len(data) / 1e6:.1f} MB"
