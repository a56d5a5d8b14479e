"""Examples run as written: every Python block of README.md and docs/*.md (each file's blocks in
order, in one namespace, in a fresh folder where the README's main command has written
`run.mcap`), and every docstring example of the package (doctest). The documents' links to each
other (files and #anchors) resolve, and the user guide has an example of each task."""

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


def test_the_user_guide_covers_every_task():
    """docs/guide.md: runnable examples of each task, the guide's sections in order."""
    guide = ROOT / "docs" / "guide.md"
    text = guide.read_text(encoding="utf-8")
    code = "\n".join(block for _, block in python_blocks(guide))
    for call in ["chaindyn.models.panda(", ".inverse_kinematics(", ".jacobian(", ".forward_dynamics(",
                 ".grasp(", "DecoupledController(", "Simulation(", "_batch(", "run_simulations(",
                 "ContactSimulation(", "SeparationError", "read_log("]:
        assert call in code, f"docs/guide.md has no example of {call}"
    assert len(python_blocks(guide)) >= 10
    assert text.count("](theory.md#") >= 10, "the guide links into the theory guide"


FENCE = re.compile(r"^```(\S*)", re.M)


@pytest.mark.parametrize("doc", DOCS, ids=[p.name for p in DOCS])
def test_python_blocks_are_labelled_python(doc):
    """A block fenced as ```py or ```python3 would not be run: every Python block says `python`."""
    labels = set(FENCE.findall(doc.read_text(encoding="utf-8")))
    assert not labels & {"py", "python3", "pycon", "ipython"}, f"{doc.name}: fences {sorted(labels)}"


def anchor(heading: str) -> str:
    """The anchor a Markdown renderer gives a heading (GitHub's rule: lower case, punctuation
    other than hyphens and underscores dropped, spaces to hyphens)."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


LINK = re.compile(r"\]\(([^)\s]+\.md)?(#[^)\s]+)?\)")


@pytest.mark.parametrize("doc", DOCS, ids=[p.name for p in DOCS])
def test_links_between_the_documents_resolve(doc):
    """Every link to a Markdown file of the repository names an existing file, and its
    #anchor an existing heading of that file."""
    bad = []
    for target, frag in LINK.findall(doc.read_text(encoding="utf-8")):
        path = (doc.parent / target).resolve() if target else doc
        if target.startswith(("http:", "https:")):
            continue
        if not path.is_file():
            bad.append(f"{target}: no such file")
            continue
        if frag:
            headings = {anchor(h) for h in re.findall(r"^#+ (.*)$", path.read_text(encoding="utf-8"), re.M)}
            if frag[1:] not in headings:
                bad.append(f"{target}{frag}: no such heading")
    assert not bad, f"{doc.name}: " + "; ".join(bad)


def test_the_anchor_rule():
    assert anchor("2.4 Load distribution and the internal wrench") == "24-load-distribution-and-the-internal-wrench"
    assert anchor("8.3 The surface frame: trajectories drawn on a moving surface") == (
        "83-the-surface-frame-trajectories-drawn-on-a-moving-surface")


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
