"""The repository documents itself: no file points to material a user of the package does not
have — a specification outside the repository, a development machine's paths, internal file
names of the papers, or bare issue numbers. The theory guide is `docs/theory.md`; code and docs
cite it by section (`docs/theory.md §2.4`) or by anchor (`docs/theory.md#24-load-distribution-and-the-internal-wrench`).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Patterns that must not occur in any tracked text file, with the reason. They are assembled
# from pieces so that this file does not match them itself.
_SPEC = "MODEL" + r"\.md"
_NOTES = "STACK" + r"\.md|" + "STYLE" + r"\.md"
_FOLDER = r"\.\./" + "shared|" + "shared/" + "seeds|" + "shared " + "folder"
_MACHINE = "/" + "work/|/" + r"home/\w|/tmp/" + "bash_jobs|/" + "root/"
FORBIDDEN = [
    (re.compile(_SPEC), "an outside specification (cite docs/theory.md)"),
    (re.compile(_NOTES), "an outside development note"),
    (re.compile(_FOLDER), "an outside folder"),
    (re.compile(_MACHINE), "a development machine's path"),
    (re.compile(r"\b0\d\d_[0-9a-f]{16}\b"), "a paper by an internal file name (cite its title)"),
    (re.compile(r"\bissues?\s+" + r"#?\d+", re.IGNORECASE), "a bare issue number"),
    # A hash and digits as an issue reference; anchors like "theory.md#24-load-distribution-and-the-internal-wrench" or
    # "#1-conventions" and colours like "#1f77b4" are fine.
    (re.compile(r"(?<![\w/.\-#&])#\d+\b(?![\-\w])"), "a bare issue number"),
]

TEXT_SUFFIXES = {".rs", ".py", ".pyi", ".md", ".toml", ".txt", ".sh", ".cfg", ".yml", ".yaml",
                 ".urdf", ".xml", ".json", ""}


def tracked_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    files = []
    for name in out.stdout.splitlines():
        p = ROOT / name
        if p.suffix in TEXT_SUFFIXES and p.is_file() and name != "Cargo.lock":
            files.append(p)
    return files


def offences(path: Path) -> list[str]:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return []
    found = []
    for no, line in enumerate(text.splitlines(), 1):
        if path.suffix == ".rs":
            # Rust attributes and raw strings use '#' followed by brackets or quotes, never a digit,
            # but `#[...]`/`#![...]` lines are skipped outright to keep the rule simple.
            if re.match(r"\s*#!?\[", line):
                continue
        for pattern, why in FORBIDDEN:
            if pattern.search(line):
                found.append(f"{path.relative_to(ROOT)}:{no}: {why}: {line.strip()[:100]}")
    return found


def test_no_file_points_outside_the_repository():
    files = tracked_files()
    assert len(files) > 50
    bad = [o for f in files for o in offences(f)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("line, ok", [
    ("see " + "MODEL" + ".md §2", False),
    ("see docs/theory.md §2.4", True),
    ("docs/theory.md#24-load-distribution-and-the-internal-wrench", True),
    ("- [1. Conventions](theory.md#1-conventions-and-single-arm-dynamics)", True),
    ("fixed in " + "iss" + "ue 7", False),
    ("as in " + "#" + "12.", False),
    ("colour #1f77b4", True),
    ("the paper 001" + "_3f63866fab809bff", False),
    ("/" + "work/main/models", False),
    ("../" + "sha" + "red/seeds", False),
])
def test_the_rule_itself(line, ok):
    found = [why for pattern, why in FORBIDDEN if pattern.search(line)]
    assert (not found) == ok, found


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped, spaces to '-'."""
    text = heading.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def test_links_into_the_theory_guide_resolve():
    guide = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    anchors = {_anchor(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", guide, re.M)}
    assert "24-load-distribution-and-the-internal-wrench" in anchors
    sections = {m.group(1) for m in re.finditer(r"^#{2,3} (\d+(?:\.\d+)?)[. ]", guide, re.M)}
    bad = []
    for f in tracked_files():
        text = f.read_text(encoding="utf-8", errors="replace")
        for m in re.finditer(r"theory\.md#([\w\-]+)", text):
            if m.group(1) not in anchors:
                bad.append(f"{f.relative_to(ROOT)}: unknown anchor #{m.group(1)}")
        for m in re.finditer(r"theory\.md §(\d+(?:\.\d+)?)", text):
            if m.group(1) not in sections:
                bad.append(f"{f.relative_to(ROOT)}: no section §{m.group(1)} in the guide")
    assert not bad, "\n".join(sorted(set(bad)))
