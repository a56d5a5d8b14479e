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


# --- Layers: no file imports one above it --------------------------------------------------
#
# The file-level graph of a crate: file A uses file B when A's code names an item of B through a
# path (`use crate::…`, `crate::…`, `super::…`, a child module's `name::…`). A re-export (`pub use`)
# is followed to the file that defines the item and is no use of its own, so a module's `mod.rs`
# may re-export its children while they take helpers from it. Comments (doc links too) and
# `#[cfg(test)]` items are not looked at. For the CLI and the bindings, LAYERS is the order (bottom
# first, the same order as ARCHITECTURE.md): a file may use only files listed before it, and every
# file of the crate is listed; so neither has a cycle between files. (The core's rule is one of
# modules, not files: a module's `mod.rs` and its children may use each other.)

LAYERS = {
    "chaindyn-cli": [
        ["limits.rs"],
        ["files.rs", "pipe.rs", "reach.rs", "terminal.rs"],
        ["log.rs", "contact_log.rs", "read.rs"],
        ["scenario.rs", "contact_scenario.rs"],
        ["resolve.rs", "run.rs"],
        ["sweep/table.rs", "sweep/spec.rs", "sweep/mod.rs"],
        ["cli.rs"],
        ["lib.rs"],
    ],
    "chaindyn-py": [
        ["errors.rs"],
        ["convert.rs"],
        ["pickle.rs", "summary.rs"],
        ["ik.rs", "arm.rs", "dual_arm.rs", "control.rs"],
        ["contact/args.rs", "contact/model.rs", "contact/hybrid.rs", "contact/sim.rs", "contact/mod.rs"],
        ["sim.rs"],
        ["cli.rs", "sweep.rs"],
        ["lib.rs"],
    ],
}

_IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def rust_code(text: str) -> str:
    """`text` without comments, with string and character literals blanked (their length
    kept) and `#[cfg(test)]` items removed."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(" ")
            i = j
        elif (m := re.match(r'b?r(#*)"', text[i:])) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            end = text.find('"' + m.group(1), i + m.end())
            end = n if end < 0 else end + 1 + len(m.group(1))
            out.append('""')
            i = end
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append('""')
            i = j + 1
        elif c == "'" and (m := re.match(r"'(\\.[^']*|[^\\'])'", text[i:])):
            out.append("' '")
            i += m.end()
        else:
            out.append(c)
            i += 1
    code = "".join(out)
    while (m := re.search(r"#\[cfg\(test\)\]", code)):
        j = m.end()
        while j < len(code) and code[j] not in "{;":
            j += 1
        if j < len(code) and code[j] == "{":
            depth = 0
            while j < len(code):
                depth += {"{": 1, "}": -1}.get(code[j], 0)
                if depth == 0:
                    break
                j += 1
        code = code[: m.start()] + code[j + 1:]
    return code


def _use_paths(tree: str) -> list[list[str]]:
    """The paths of a `use` tree (`a::{b, c::d as e}` → [a, b], [a, c, d]); `self` in braces is
    the prefix itself."""
    tree = re.sub(r"\s+", "", tree)
    def split(s: str) -> list[str]:
        parts, depth, cur = [], 0, ""
        for ch in s:
            if ch == "," and depth == 0:
                parts.append(cur)
                cur = ""
                continue
            depth += {"{": 1, "}": -1}.get(ch, 0)
            cur += ch
        return [p for p in parts + [cur] if p]
    def walk(s: str, prefix: list[str]) -> list[list[str]]:
        if "{" in s and (s.index("{") < s.index("as") if "as" in s else True):
            head, rest = s.split("{", 1)
            head = [x for x in head.split("::") if x]
            inner = rest[: rest.rindex("}")]
            return [p for part in split(inner) for p in walk(part, prefix + head)]
        s = re.sub(r"as" + _IDENT + "$", "", s) if re.search(r"::" + _IDENT + "as" + _IDENT + "$", s) else s
        segs = [x for x in s.split("::") if x]
        if segs == ["self"]:
            return [prefix]
        return [prefix + segs]
    return walk(tree, [])


class CrateGraph:
    """The file-level graph of the crate whose sources are under `src`."""

    def __init__(self, src: Path):
        self.src = src
        self.files = {p.relative_to(src).as_posix(): rust_code(p.read_text(encoding="utf-8")) for p in sorted(src.rglob("*.rs")) if "bin" not in p.relative_to(src).parts}
        self.modules = {self.module_of(f): f for f in self.files}
        self.reexports: dict[tuple[tuple[str, ...], str], list[str]] = {}
        self.uses: dict[str, list[tuple[list[str], bool]]] = {}
        for f, code in self.files.items():
            self.uses[f] = self._paths(f, code)
        self.edges = {f: sorted({t for path, reexport in self.uses[f] if not reexport and (t := self.resolve(path)) and t != f}) for f in self.files}

    @staticmethod
    def module_of(rel: str) -> tuple[str, ...]:
        parts = rel[:-3].split("/")
        if parts[-1] in ("mod", "lib"):
            parts = parts[:-1]
        return tuple(parts)

    def _inline_module(self, code: str, pos: int) -> list[str]:
        """The inline modules (`mod name { … }`) around `pos`."""
        out = []
        for m in re.finditer(r"\bmod\s+(" + _IDENT + r")\s*\{", code[:pos]):
            depth, j = 0, m.end() - 1
            while j < len(code):
                depth += {"{": 1, "}": -1}.get(code[j], 0)
                if depth == 0:
                    break
                j += 1
            if j >= pos:
                out.append(m.group(1))
        return out

    def _absolute(self, segs: list[str], here: list[str]) -> list[str] | None:
        """`segs` as a path from the crate root, seen from the module `here`; None for a path
        into another crate."""
        if not segs:
            return None
        if segs[0] == "crate":
            return segs[1:]
        if segs[0] in ("super", "self"):
            base = list(here)
            while segs and segs[0] in ("super", "self"):
                if segs[0] == "super":
                    base = base[:-1]
                segs = segs[1:]
            return base + segs
        if tuple(here) + (segs[0],) in self.modules:
            return list(here) + segs
        return None

    def _paths(self, f: str, code: str) -> list[tuple[list[str], bool]]:
        """Every crate path that `f` names, and whether it is named by a re-export."""
        out = []
        file_module = list(self.module_of(f))
        spans = []
        for m in re.finditer(r"(\bpub(?:\([^)]*\))?\s+)?\buse\s+([^;]+);", code):
            here = file_module + self._inline_module(code, m.start())
            spans.append((m.start(), m.end()))
            for segs in _use_paths(m.group(2)):
                path = self._absolute(segs, here)
                if path is None:
                    continue
                if m.group(1):
                    if len(path) > 0:
                        self.reexports[(tuple(here), path[-1] if segs[-1] != "self" else path[-1])] = path
                out.append((path, bool(m.group(1))))
        for m in re.finditer(r"(?<![A-Za-z0-9_:])(" + _IDENT + r")((?:::" + _IDENT + r")+)", code):
            if any(a <= m.start() < b for a, b in spans):
                continue
            here = file_module + self._inline_module(code, m.start())
            segs = [m.group(1)] + m.group(2).split("::")[1:]
            path = self._absolute(segs, here)
            if path is not None:
                out.append((path, False))
        return out

    def resolve(self, path: list[str], depth: int = 0) -> str | None:
        """The file that defines what `path` names (through re-exports)."""
        for k in range(len(path), -1, -1):
            f = self.modules.get(tuple(path[:k]))
            if f is not None:
                break
        else:
            return None
        if k < len(path) and depth < 16:
            target = self.reexports.get((tuple(path[:k]), path[k]))
            if target is not None and target != path[: k + 1]:
                return self.resolve(target + path[k + 1:], depth + 1)
        return f

    def cycle(self) -> list[str] | None:
        """A cycle of files (the first file repeated at the end), if there is one."""
        state: dict[str, int] = {}
        stack: list[str] = []
        def visit(f: str) -> list[str] | None:
            state[f] = 1
            stack.append(f)
            for t in self.edges.get(f, []):
                if state.get(t) == 1:
                    return stack[stack.index(t):] + [t]
                if t not in state and (c := visit(t)):
                    return c
            stack.pop()
            state[f] = 2
            return None
        for f in sorted(self.files):
            if f not in state and (c := visit(f)):
                return c
        return None


def upward_uses(graph: CrateGraph, layers: list[list[str]]) -> list[str]:
    """Each use of a file listed later in `layers` (or of a file not listed), and each file of
    the crate that `layers` does not list."""
    order = [f for layer in layers for f in layer]
    rank = {f: i for i, f in enumerate(order)}
    bad = [f"{f}: not in the layer order" for f in graph.files if f not in rank]
    for f, targets in graph.edges.items():
        for t in targets:
            if f in rank and rank.get(t, len(order)) >= rank[f]:
                bad.append(f"{f} uses {t}, which is not below it")
    return bad


def test_the_cli_and_the_bindings_import_only_downwards():
    for name, layers in LAYERS.items():
        graph = CrateGraph(CRATES / name / "src")
        assert sum(map(len, graph.edges.values())) > 20, name
        assert graph.cycle() is None, f"{name}: a cycle of files: {' -> '.join(graph.cycle() or [])}"
        bad = upward_uses(graph, layers)
        assert not bad, f"{name}:\n" + "\n".join(bad)


def test_the_layer_check_sees_uses_through_every_kind_of_path(tmp_path):
    src = tmp_path / "src"
    (src / "sub").mkdir(parents=True)
    # lib.rs: a child module's path in code.
    (src / "lib.rs").write_text("mod a;\nmod b;\nmod c;\nmod sub;\nmod x;\npub use b::Thing;\nfn top() { x::y(); }\n")
    # a: a `use` tree with braces and a rename.
    (src / "a.rs").write_text("use crate::{b::{self, Thing as T}, c};\npub fn f() {}\n")
    # b: a full path in code; a comment, a string and a test item name `crate::a` but do not count.
    (src / "b.rs").write_text(
        "pub struct Thing;\nfn g() { crate::c::h(); }\n// crate::a::f\nconst S: &str = \"crate::a::f\";\n"
        "#[cfg(test)]\nmod tests { use crate::a::f; }\n"
    )
    (src / "c.rs").write_text("pub fn h() { let _ = '{'; }\nmod inner { use super::h; }\n")
    # sub/mod.rs re-exports its child, which takes a helper from it: no cycle; x uses the child.
    (src / "sub" / "mod.rs").write_text("mod child;\npub use child::Item;\npub fn helper() {}\n")
    (src / "sub" / "child.rs").write_text("use super::helper;\npub struct Item;\n")
    (src / "x.rs").write_text("pub fn y() {}\n")
    g = CrateGraph(src)
    assert g.edges["lib.rs"] == ["x.rs"]
    assert g.edges["a.rs"] == ["b.rs", "c.rs"]
    assert g.edges["b.rs"] == ["c.rs"]
    assert g.edges["c.rs"] == []
    assert g.edges["sub/mod.rs"] == []
    assert g.edges["sub/child.rs"] == ["sub/mod.rs"]
    assert g.resolve(["Thing"]) == "b.rs" and g.resolve(["sub", "Item"]) == "sub/child.rs"
    assert g.cycle() is None
    layers = [["c.rs"], ["b.rs", "a.rs"], ["sub/mod.rs", "sub/child.rs"], ["x.rs", "lib.rs"]]
    assert upward_uses(g, layers) == []
    # A use of a file above, a file left out, and a cycle are each found.
    assert upward_uses(g, [["b.rs"], ["c.rs"], ["a.rs"], ["sub/mod.rs", "sub/child.rs"], ["x.rs", "lib.rs"]]) == ["b.rs uses c.rs, which is not below it"]
    assert upward_uses(g, [["c.rs"], ["b.rs", "a.rs"], ["sub/mod.rs", "sub/child.rs"], ["lib.rs"]]) == ["x.rs: not in the layer order", "lib.rs uses x.rs, which is not below it"]
    (src / "c.rs").write_text("pub fn h() { crate::a::f(); }\n")
    assert CrateGraph(src).cycle() == ["a.rs", "b.rs", "c.rs", "a.rs"]


if __name__ == "__main__":
    for path in library_sources():
        for lineno, line, invariant in sites(path):
            print(f"{path.relative_to(ROOT)}:{lineno}: {invariant or 'NO INVARIANT'}\n    {line}")
    sys.exit(0)
