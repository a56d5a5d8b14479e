"""Source rules that keep input from reaching a panic.

Every `.unwrap()` / `.expect(` / `panic!` / `unreachable!` / `todo!` / `unimplemented!` left in
library code (outside `#[cfg(test)]` items and comments) must state the invariant that makes it
unreachable from input, in a comment starting with `invariant:` on the same line or one of the
two lines above it. Run this file as a script
to list the remaining sites with their invariants.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CRATES = ROOT / "crates"
PATTERN = re.compile(r"\.unwrap\(\)|\.expect\(|\.unwrap_unchecked\(|\b(panic|unreachable|todo|unimplemented)!\(")


def library_sources() -> list[Path]:
    return sorted(p for p in CRATES.glob("*/src/**/*.rs"))


def sites(path: Path) -> list[tuple[int, str, str | None]]:
    """(line number, line, invariant or None) of every unwrap/expect outside tests and comments."""
    out = []
    lines = path.read_text(encoding="utf-8").splitlines()
    skip_to = -1
    for i, line in enumerate(lines):
        if i <= skip_to:
            continue
        if line.lstrip().startswith("#[cfg(test)]"):
            skip_to = end_of_item(lines, i + 1)  # the test item (a module, a function) only
            continue
        code = line.split("//", 1)[0]
        if not PATTERN.search(code):
            continue
        invariant = None
        for j in range(i, max(i - 3, -1), -1):
            m = re.search(r"//\s*invariant:\s*(.*)", lines[j])
            if m:
                invariant = m.group(1).strip()
                break
        out.append((i + 1, line.strip(), invariant))
    return out


def end_of_item(lines: list[str], start: int) -> int:
    """The index of the line that closes the braced item starting at `start` (or its last line
    when the item has no braces, e.g. `mod tests;`)."""
    depth, opened = 0, False
    for j in range(start, len(lines)):
        code = lines[j].split("//", 1)[0]
        depth += code.count("{") - code.count("}")
        opened = opened or "{" in code
        if (opened and depth <= 0) or (not opened and code.rstrip().endswith(";")):
            return j
    return len(lines) - 1


def test_a_test_item_in_the_middle_of_a_file_is_skipped_and_code_after_it_checked(tmp_path):
    src = tmp_path / "x.rs"
    src.write_text("fn a() { x.unwrap(); }\n#[cfg(test)]\nmod tests {\n    fn t() { y.unwrap(); }\n}\n"
                   "fn b() {\n    panic!(\"no\");\n}\n// invariant: checked\nfn c() { z.expect(\"ok\"); }\n")
    found = [(n, inv) for n, _, inv in sites(src)]
    assert found == [(1, None), (7, None), (10, "checked")]


def test_sources_are_found():
    files = library_sources()
    assert any(p.name == "lib.rs" for p in files)
    assert len(files) > 30


def test_every_unwrap_states_its_invariant():
    missing = []
    for path in library_sources():
        for lineno, line, invariant in sites(path):
            if not invariant:
                missing.append(f"{path.relative_to(ROOT)}:{lineno}: {line}")
    assert not missing, "unwrap/expect without an `// invariant:` comment:\n" + "\n".join(missing)


def test_detector_flags_a_bare_unwrap(tmp_path):
    src = tmp_path / "x.rs"
    src.write_text(
        "fn a() { let x = f().unwrap(); }\n"
        "// invariant: g never fails\n"
        "fn b() { g().expect(\"g\"); }\n"
        "// f().unwrap() in a comment\n"
        "#[cfg(test)]\n"
        "mod tests { fn c() { h().unwrap(); } }\n"
    )
    found = sites(src)
    assert [(n, inv) for n, _, inv in found] == [(1, None), (3, "g never fails")]


if __name__ == "__main__":
    for path in library_sources():
        for lineno, line, invariant in sites(path):
            print(f"{path.relative_to(ROOT)}:{lineno}: {invariant or 'NO INVARIANT'}\n    {line}")
    sys.exit(0)
