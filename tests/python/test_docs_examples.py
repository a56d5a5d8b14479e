"""Examples run as written: every Python block of README.md and docs/*.md (each file's blocks in
order, in one namespace, in a fresh folder where the README's main command has written
`run.mcap`), and every docstring example of the package (doctest)."""

from __future__ import annotations

import doctest
import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
MODULES = ["chaindyn", "chaindyn.models", "chaindyn.log", "chaindyn.plot", "chaindyn.cli"]


def python_blocks(path: Path) -> list[tuple[int, str]]:
    text = path.read_text(encoding="utf-8")
    return [(text[: m.start()].count("\n") + 1, m.group(1)) for m in BLOCK.finditer(text)]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder with the log of the README's main command (`chaindyn simulate --out run.mcap`)."""
    d = tmp_path_factory.mktemp("docs")
    from chaindyn.cli import run

    assert run(["simulate", "--out", str(d / "run.mcap"), "--quiet"]) == 0
    return d


def test_the_readme_has_python_examples():
    assert len(python_blocks(ROOT / "README.md")) >= 3


@pytest.mark.parametrize("doc", DOCS, ids=[p.name for p in DOCS])
def test_every_python_block_runs(doc, workdir, monkeypatch, capsys):
    blocks = python_blocks(doc)
    if not blocks:
        pytest.skip(f"{doc.name} has no Python block")
    monkeypatch.chdir(workdir)
    namespace: dict = {"__name__": "__readme__"}
    for line, code in blocks:
        try:
            exec(compile(code, f"{doc.name}:{line}", "exec"), namespace)
        except Exception as e:  # noqa: BLE001 - report which block failed
            raise AssertionError(f"{doc.name}, the Python block at line {line} fails: {type(e).__name__}: {e}") from e
    capsys.readouterr()


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS, verbose=False)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} docstring examples fail (run python -m doctest -v)"
    if name in ("chaindyn", "chaindyn.models"):
        assert result.attempted >= 5
