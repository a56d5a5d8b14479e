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
# path (`use crate::…`, `crate::…`, `super::…`, a child module's `name::…`). A path through a
# re-export (`pub use`) is followed to the file that defines the item. In a module's root file
# (`mod.rs`, `lib.rs`) a re-export is no use of its own, so a `mod.rs` may re-export its children
# while they take helpers from it; in any other file re-exporting an item uses its file (a file
# that re-exports the items of one that takes helpers from it is a cycle). Comments (doc links
# too), `#[cfg(test)]` items and `#[cfg(doc)]` imports are not looked at. For the CLI and the
# bindings, LAYERS is the order (bottom first, the same order as ARCHITECTURE.md): a file may use
# only files listed before it, and every file of the crate is listed; so neither has a cycle
# between files. The core has no cycle between files either, and its modules follow
# CORE_LAYERS: a file uses only files of its own top-level module or of one in a layer at or
# below its own.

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
        ["errors.rs", "defaults.rs"],
        ["convert.rs"],
        ["pickle.rs", "summary.rs"],
        ["ik.rs", "arm.rs", "dual_arm.rs", "control.rs"],
        ["contact/args.rs", "contact/model.rs", "contact/hybrid.rs", "contact/sim.rs", "contact/mod.rs"],
        ["sim.rs"],
        ["cli.rs", "sweep.rs"],
        ["lib.rs"],
    ],
}

# The core's top-level modules (a file `x.rs` or a folder `x/`), bottom first, in the order of
# ARCHITECTURE.md; the modules of one layer may use each other (without a cycle of files).
CORE_LAYERS = [
    ["num", "trig", "spatial", "linalg", "names"],
    ["model"],
    ["data"],
    ["algorithms", "load", "models", "kinematics"],
    ["closed_chain", "contact", "frictional"],
    ["control"],
    ["sim"],
    ["batch", "tasks", "state", "scenarios"],
    ["error", "prelude", "lib"],
]

_IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def rust_code(text: str) -> str:
    """`text` without comments, with string and character literals blanked (their length
    kept) and `#[cfg(test)]` and `#[cfg(doc)]` items (tests, doc links' imports) removed."""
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
    while (m := re.search(r"#\[cfg\((?:test|doc)\)\]", code)):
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
    tree = re.sub(r"\s+", "", re.sub(r"\s+as\s+", "@", tree))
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
        if "{" in s and (s.index("{") < s.index("@") if "@" in s else True):
            head, rest = s.split("{", 1)
            head = [x for x in head.split("::") if x]
            inner = rest[: rest.rindex("}")]
            return [p for part in split(inner) for p in walk(part, prefix + head)]
        s = re.sub(r"@" + _IDENT + "$", "", s)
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
        self.edges = {f: sorted({t for path, reexport in self.uses[f] if (not reexport or not self.is_root(f)) and (t := self.resolve(path)) and t != f}) for f in self.files}

    @staticmethod
    def is_root(rel: str) -> bool:
        """Whether `rel` is a module's root file (`mod.rs`, `lib.rs`), whose re-exports are free."""
        return rel.rsplit("/", 1)[-1] in ("mod.rs", "lib.rs")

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


def top_module(rel: str) -> str:
    """The core's top-level module of the file `rel` (`sim/contact/mod.rs` → `sim`)."""
    return rel.split("/", 1)[0].removesuffix(".rs")


def upward_module_uses(graph: CrateGraph, layers: list[list[str]]) -> list[str]:
    """Each use of a file of a top-level module in a layer above the user's (or of a module
    not listed), and each top-level module of the crate that `layers` does not list."""
    rank = {m: i for i, layer in enumerate(layers) for m in layer}
    bad = sorted({f"{m}: not in the core's layers" for m in map(top_module, graph.files) if m not in rank})
    for f, targets in graph.edges.items():
        for t in targets:
            a, b = top_module(f), top_module(t)
            if a in rank and rank.get(b, len(layers)) > rank[a]:
                bad.append(f"{f} uses {t}, which is in a layer above it")
    return bad


def cycles(graph: CrateGraph) -> list[list[str]]:
    """The strongly connected sets of two or more files (each a cycle or a knot of cycles)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out = []
    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.edges.get(v, []):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))
    for v in sorted(graph.files):
        if v not in index:
            visit(v)
    return sorted(out)


def test_the_core_has_no_cycle_between_files_and_imports_only_downwards():
    graph = CrateGraph(CORE)
    assert sum(map(len, graph.edges.values())) > 300
    found = cycles(graph)
    assert not found, "the core's cycles of files:\n" + "\n".join(" ".join(c) for c in found)
    bad = upward_module_uses(graph, CORE_LAYERS)
    assert not bad, "\n".join(bad)


def test_the_core_check_finds_a_cycle_through_a_re_export_and_an_upward_use(tmp_path):
    src = tmp_path / "src"
    (src / "sim").mkdir(parents=True)
    (src / "control").mkdir()
    (src / "lib.rs").write_text("pub mod control;\npub mod sim;\n")
    # A summary file that re-exports a child's type while the child takes a helper from it.
    (src / "sim" / "mod.rs").write_text("pub mod part;\npub mod summary;\npub use part::Run;\npub fn integrate() {}\n")
    (src / "sim" / "summary.rs").write_text("pub use super::part::Run;\npub fn helper() {}\n")
    (src / "sim" / "part.rs").write_text("use super::summary::helper;\npub struct Run;\nfn f() { super::integrate(); }\n")
    # The controller takes a rule of the simulator above it; a doc-only import does not count.
    (src / "control" / "mod.rs").write_text("pub mod law;\n")
    (src / "control" / "law.rs").write_text("use crate::sim::summary::helper;\n#[cfg(doc)]\nuse crate::sim::Run;\n")
    g = CrateGraph(src)
    assert cycles(g) == [["sim/part.rs", "sim/summary.rs"]]
    assert g.edges["sim/mod.rs"] == [] and g.edges["control/law.rs"] == ["sim/summary.rs"]
    assert upward_module_uses(g, [["control"], ["sim"], ["lib"]]) == ["control/law.rs uses sim/summary.rs, which is in a layer above it"]
    assert upward_module_uses(g, [["sim"], ["control", "lib"]]) == []
    assert upward_module_uses(g, [["sim"], ["lib"]]) == ["control: not in the core's layers"]
    # A name that holds the letters `as` is not a rename.
    assert _use_paths("crate::closed_chain::{GraspContactError, grasp::GraspWorkspace as W}") == [
        ["crate", "closed_chain", "GraspContactError"], ["crate", "closed_chain", "grasp", "GraspWorkspace"]]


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


# --- option rules live in the core ------------------------------------------------------------
#
# The defaults, ranges and name tables of the options (simulation, contact simulation, IK,
# controllers, force policy, grasp contacts, run length) are written once, in the core
# (`SimOptions::DEFAULT`, `ContactSimOptions::DEFAULT`, `IkOptions::DEFAULT`, `HybridGains::DEFAULT`,
# `internal_force::DEFAULT_MARGIN`, the `named!` / `kinds!` tables, each type's `check()`).
# The CLI and the bindings convert their input and call the core; these tests fail when one of
# them writes such a rule again.

FRONT_ENDS = [CRATES / "chaindyn-cli" / "src", CRATES / "chaindyn-py" / "src"]
CORE = CRATES / "chaindyn" / "src"


def rel(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def front_end_sources() -> list[Path]:
    return sorted(p for d in FRONT_ENDS for p in d.glob("**/*.rs"))


def code_lines(path: Path) -> list[tuple[int, str]]:
    """(line number, code) of the lines outside `#[cfg(test)]` items, comments removed."""
    lines = path.read_text(encoding="utf-8").splitlines()
    out, skip_to = [], -1
    for i, line in enumerate(lines):
        if i <= skip_to:
            continue
        if line.lstrip().startswith("#[cfg(test)]"):
            skip_to = end_of_item(lines, i + 1)
            continue
        code = re.sub(r'"(?:[^"\\]|\\.)*"', lambda m: m.group(0).replace("//", "\0"), line)
        code = code.split("//", 1)[0].replace("\0", "//")
        if code.strip():
            out.append((i + 1, code))
    return out


NAMED = re.compile(r"names::(?:named|kinds)!\(\s*([\w:]+)\s*\{(.*?)\}\s*\);", re.S)


CONST_NAMES = re.compile(r"pub const (NAMES|[A-Z_]*KINDS)\s*:[^=]*=\s*&?\[(.*?)\];", re.S)


def core_kind_tables() -> set[str]:
    """The tables of enums whose variants carry data (`kinds!`, `NAMES` constants): a front end
    builds such a value itself from the name and the figures (`"patch" => GraspContact::Patch
    { … }`), so only the other direction and lists count as a table written again."""
    kinds = set()
    for path in CORE.glob("**/*.rs"):
        text = path.read_text(encoding="utf-8")
        kinds.update(m.group(1) for m in NAMED.finditer(text) if "kinds!" in m.group(0))
        for m in CONST_NAMES.finditer(text):
            impls = re.findall(r"\nimpl(?:<[^>]*>)?\s+(\w+)", text[: m.start()])
            kinds.add(impls[-1] if m.group(1) == "NAMES" and impls else m.group(1))
    return kinds


def core_name_tables() -> dict[str, list[str]]:
    """Every name table of the core: the `named!` / `kinds!` invocations (type → its names) and
    the `NAMES` / `…KINDS` constants written as lists (`GraspContact::NAMES`, `LOAD_KINDS`)."""
    tables = {}
    for path in CORE.glob("**/*.rs"):
        text = path.read_text(encoding="utf-8")
        for m in NAMED.finditer(text):
            tables[m.group(1)] = re.findall(r'=>\s*"([^"]+)"', m.group(2))
        for m in CONST_NAMES.finditer(text):
            impls = re.findall(r"\nimpl(?:<[^>]*>)?\s+(\w+)", text[: m.start()])
            owner = impls[-1] if m.group(1) == "NAMES" and impls else m.group(1)
            names = re.findall(r'"([^"]+)"', m.group(2))
            if names:
                tables[owner] = names
    return tables


# The option enums whose names front ends accept (each one's table is the core's `named!` /
# `kinds!` invocation or its `NAMES` constant); a record channel's or a log's field names are
# not option names.
OPTION_TABLES = ("Integrator", "LimitPolicy", "SlipPolicy", "OnSeparation", "LoadDistribution", "LOAD_KINDS",
                 "InternalForceKind", "ForceObjective", "PolicyStatus", "MotionReduction", "MotionFrame", "GraspContact")


def name_table_sites(paths: list[Path], tables: dict[str, list[str]], kinds: frozenset[str] = frozenset()) -> list[str]:
    """Lines of `paths` that map a core enum's names to its values by hand (`"name" =>
    Type::Variant` or `Type::Variant => "name"`) or list two or more of one table's names
    (`["fixed", "friction"]`)."""
    found = []
    for path in paths:
        for no, code in code_lines(path):
            literals = re.findall(r'"((?:[^"\\]|\\.)*)"', code)
            for ty, names in tables.items():
                short = ty.rsplit("::", 1)[-1]
                forward = [] if ty in kinds else re.findall(rf'"([^"]+)"\s*=>[^,]*\b{short}::', code)
                arms = forward + re.findall(rf'\b{short}::\w+(?:\s*\{{[^}}]*\}}|\([^)]*\))?\s*=>\s*"([^"]+)"', code)
                hit = [a for a in arms if a in names]
                listed = [s for s in literals if s in names]
                if hit or len(set(listed)) >= 2:
                    found.append(f"{rel(path)}:{no}: {ty} names {sorted(set(hit or listed))}: {code.strip()}")
    return found


SIGNATURE = re.compile(r"signature\s*=\s*\((.*?)\)\s*(?:,\s*text_signature|\)\])", re.S)
NUMBER = r"-?\d+(?:\.\d*)?(?:[eE]-?\d+)?(?:_?[fiu]\d+)?"
LITERAL_DEFAULT = re.compile(r"\b(\w+)\s*=\s*(" + NUMBER + r"|\"[^\"]*\"|true|false|crate::convert::Count::of\(\d+\)|Count::of\(\d+\))\s*(?:,|$)")


def literal_default_sites(paths: list[Path]) -> list[str]:
    """Defaults written as literals: a pyo3 signature's `key=<number | "text" | bool>`, a
    `.unwrap_or(<number>)`, a serde default function that returns a number."""
    found = []
    for path in paths:
        text = "\n".join(code for _, code in code_lines(path))
        numbered = code_lines(path)
        for m in SIGNATURE.finditer(text):
            for d in LITERAL_DEFAULT.finditer(m.group(1)):
                line = text[: m.start()].count("\n")
                found.append(f"{rel(path)}:{numbered[line][0]}: signature default {d.group(1)}={d.group(2)}")
        for no, code in numbered:
            for d in re.finditer(r"\.unwrap_or\((-?(?:\d+\.\d*|\d+e-?\d+))\)", code):
                found.append(f"{rel(path)}:{no}: unwrap_or({d.group(1)}): {code.strip()}")
        for d in re.finditer(r"fn (\w+)\(\)\s*->\s*f64\s*\{\s*(" + NUMBER + r")\s*\}", text):
            line = text[: d.start()].count("\n")
            found.append(f"{rel(path)}:{numbered[line][0]}: default function {d.group(1)}() = {d.group(2)}")
    return found


# Each entry: (file, the text of the finding after the line number), and why it is not an
# option rule of the core.
ALLOWED = {
    # A scenario's own settings, not options of a core type: the log rate (Hz) and the
    # limits of a run's size are the CLI's (the core has no log).
    ("crates/chaindyn-cli/src/lib.rs", 'signature default'): "clap options",
    # `PoseReference.sinusoid(..., phase=0.0)`: the phase of a sinusoid is part of the
    # reference given, with no default in the core's type (0: starting at the centre).
    ("crates/chaindyn-py/src/control.rs", "signature default phase=0.0"): "a reference's argument",
    # `HybridController(..., ki_force=0.0, constraint_feedforward=false)`: the bindings'
    # controller is built from the gains given, and 0 switches the force integral off (a
    # scenario's `[controller]` takes `HybridGains::DEFAULT` instead); the feedforward is off
    # unless asked, as `HybridController::new` leaves it.
    ("crates/chaindyn-py/src/contact/hybrid.rs", "signature default ki_force=0.0"): "the off value of the gain",
    ("crates/chaindyn-py/src/contact/hybrid.rs", "signature default constraint_feedforward=false"): "off unless asked",
    # `DualArm.project(..., within_limits=false)`: a choice of algorithm, off unless asked.
    ("crates/chaindyn-py/src/dual_arm.rs", "signature default within_limits=false"): "off unless asked",
    # `run_simulations(..., on_error="raise")`: what the bindings' batch does with a failed
    # run (raise, or keep the partial records); the core's batch returns every result.
    ("crates/chaindyn-py/src/sim.rs", 'signature default on_error="raise"'): "the bindings' own option",
    # `_defaults()` shows the core's figures to the tests.
    ("crates/chaindyn-py/src/defaults.rs", ""): "the core's table, read",
    # A scenario's pose reference starts at t = 0 unless `start` is given (the run's start).
    ("crates/chaindyn-cli/src/scenario.rs", "unwrap_or(0.0)"): "the run's start",
    # The range a scenario accepts for its physical sizes (masses, box sides, principal
    # inertias: [1e-12, 1e12]), stricter than the core's > 0: the scenario format's own.
    ("crates/chaindyn-cli/src/scenario.rs", "constant MIN_POSITIVE = 1e-12"): "the scenario's own range",
}


def allowed(finding: str) -> bool:
    path, _, rest = finding.partition(":")
    rest = rest.partition(": ")[2]
    return any(path == f and rest.startswith(r) for f, r in ALLOWED)


def test_the_core_has_name_tables_and_the_front_ends_sources_are_read():
    tables = core_name_tables()
    for ty in ("Integrator", "LimitPolicy", "SlipPolicy", "OnSeparation", "LoadDistribution", "InternalForceKind",
               "ForceObjective", "PolicyStatus", "MotionReduction", "GraspContact", "LOAD_KINDS"):
        assert ty in tables, ty
    assert tables["LoadDistribution"] == ["schedule", "capacity", "optimal"]
    assert len(front_end_sources()) >= 30


def test_no_front_end_matches_an_option_name_table_by_hand():
    tables = {ty: names for ty, names in core_name_tables().items() if ty in OPTION_TABLES}
    assert sorted(tables) == sorted(OPTION_TABLES), "an option table is no longer found in the core"
    found = [f for f in name_table_sites(front_end_sources(), tables, frozenset(core_kind_tables())) if not allowed(f)]
    assert not found, "name tables of the core written again (use the type's parse / from_name / name / NAMES):\n" + "\n".join(found)


def test_no_front_end_writes_an_option_default():
    found = [f for f in literal_default_sites(front_end_sources()) if not allowed(f)]
    assert not found, "option defaults written outside the core (take them from its DEFAULT consts):\n" + "\n".join(found)


def range_sites(paths: list[Path]) -> list[str]:
    """Lines that check an option range the core owns: the force policy's margin
    ([MIN_MARGIN, 1), default 0.1), the load distribution c1 ([0, 1]) and a run's duration
    (finite, ≥ 0: `RunLengthError::check_duration`)."""
    found = []
    for p in paths:
        for no, code in code_lines(p):
            margin = "MIN_MARGIN" in code or (re.search(r"\b0\.1\b", code) and "margin" in code)
            c1 = re.search(r"\b0\.0\s*\.\.=?\s*1\.0\b|within\(\s*0\.0\s*,\s*1\.0\s*\)", code)
            duration = re.search(r"\bduration\b[^;]*(?:>=?|<)\s*0\.0\b", code)
            if margin or c1 or duration:
                found.append(f"{rel(p)}:{no}: {code.strip()}")
    return found


def test_no_front_end_checks_an_option_range_itself():
    found = [f for f in range_sites(front_end_sources()) if not allowed(f)]
    assert not found, "the force policy's margin, the load distribution's range or a run's duration rule written outside the core:\n" + "\n".join(found)


def test_the_range_detector_finds_the_rules(tmp_path):
    src = tmp_path / "x.rs"
    src.write_text("fn a(m: f64) -> bool { (MIN_MARGIN..1.0).contains(&m) }\nfn b(c: f64) -> bool { (0.0..=1.0).contains(&c) }\n"
                   "fn c(s: &S) -> bool { s.within(0.0, 1.0) }\nfn d() { let margin = m.unwrap_or(0.1); }\nfn e() { let x = 0.0..y; let n = 0..=1; }\n"
                   "fn f(duration: f64) -> bool { duration.is_finite() && duration >= 0.0 }\nfn g() { check_duration(duration)?; }\n", encoding="utf-8")
    assert [f.split(": ")[0].rsplit(":", 1)[1] for f in range_sites([src])] == ["1", "2", "3", "4", "6"]


def test_the_detectors_find_what_they_look_for(tmp_path):
    src = tmp_path / "x.rs"
    src.write_text(
        'fn load(s: &str) -> L {\n'
        '    match s {\n'
        '        "schedule" => LoadDistribution::Schedule,\n'
        '        "fixed" => Environment::Fixed,\n'
        '        _ => LoadDistribution::Capacity,\n'
        '    }\n'
        '}\n'
        'const K: [&str; 2] = ["fixed", "friction"];\n'
        '#[pyo3(signature = (a, dt=1e-3, kind="rk4", n=crate::convert::Count::of(10)))]\n'
        'fn f() { let m = x.unwrap_or(0.1); }\n'
        'fn default_dt() -> f64 {\n    1e-3\n}\n'
        '#[cfg(test)]\nmod tests {\n    const T: [&str; 2] = ["fixed", "friction"];\n}\n',
        encoding="utf-8",
    )
    tables = {"LoadDistribution": ["schedule", "capacity", "optimal"], "InternalForceKind": ["fixed", "friction"]}
    names = name_table_sites([src], tables)
    assert [n.split(": ")[0].rsplit(":", 1)[1] for n in names] == ["3", "8"], names
    defaults = [d.split(": ", 1)[1] for d in literal_default_sites([src])]
    assert defaults == ['signature default dt=1e-3', 'signature default kind="rk4"', "signature default n=crate::convert::Count::of(10)",
                        "unwrap_or(0.1): fn f() { let m = x.unwrap_or(0.1); }", "default function default_dt() = 1e-3"], defaults
    src.write_text('fn name(k: K) -> &str {\n    match k { InternalForceKind::Fixed => "fixed", _ => "x" }\n}\n', encoding="utf-8")
    assert len(name_table_sites([src], tables)) == 1
    # A kind built from its name and figures is not a table written again; its name back is.
    src.write_text('fn f(k: &str) -> G {\n    match k { "point" => Grasp::Point { mu }, _ => Grasp::Rigid }\n}\n', encoding="utf-8")
    grasp = {"Grasp": ["rigid", "point"]}
    assert name_table_sites([src], grasp, frozenset(["Grasp"])) == [] and len(name_table_sites([src], grasp)) == 1


# The rule constants of the core's model and grasp contacts (`MAX_MAGNITUDE`, `MIN_FRICTION`, …)
# and the figures a grasp contact is made of (`GraspContact::FIGURES`): a front end takes each
# rule from the core (`GraspContact::check_figure`-like functions, `RigidObject::check_mass`,
# `RigidObject::check_box`, the constructors) and maps the core's error to its own text.
RULE_FILES = [CORE / "model" / "mod.rs", CORE / "model" / "rules.rs", CORE / "closed_chain" / "grasp_contact.rs"]
F64_CONST = re.compile(r"\bconst\s+([A-Z_][A-Z0-9_]*)\s*:\s*f64\s*=\s*(" + NUMBER + r")\s*;")


def core_rule_constants() -> dict[float, str]:
    """The value → name of each `f64` constant written as a literal in `RULE_FILES`."""
    out = {}
    for p in RULE_FILES:
        for m in F64_CONST.finditer(p.read_text(encoding="utf-8")):
            out[float(m.group(2).replace("_", ""))] = m.group(1)
    return out


def core_figures() -> list[str]:
    """The names of the grasp contacts' figures (`GraspContact::FIGURES`)."""
    text = (CORE / "closed_chain" / "grasp_contact.rs").read_text(encoding="utf-8")
    m = re.search(r"pub const FIGURES\s*:[^=]*=\s*\[(.*?)\];", text, re.S)
    return sorted(set(re.findall(r'"(\w+)"', m.group(1)))) if m else []


def figure_rule_sites(paths: list[Path], constants: dict[float, str], figures: list[str]) -> list[str]:
    """Lines of `paths` that write a core rule constant's value as a constant of their own, or
    check the sign of a grasp contact's figure or an object's mass or side themselves (a
    `positive(…)` call or a comparison with 0 on a line that names one, or in a function whose
    signature names a grasp contact, a rigid object, a figure or a box)."""
    words = re.compile(r"\b(?:" + "|".join(figures + ["mass", "sides?"]) + r")\b")
    owners = re.compile(r"GraspContact|RigidObject|figure|solid_box")
    sign = re.compile(r"\bpositive\(|[<>]=?\s*0\.0\b")
    found = []
    for p in paths:
        signature = ""
        for no, code in code_lines(p):
            if re.search(r"\bfn\s+\w+", code):
                signature = code
            for m in F64_CONST.finditer(code):
                value = float(m.group(2).replace("_", ""))
                if value in constants:
                    found.append(f"{rel(p)}:{no}: constant {m.group(1)} = {m.group(2)} (the core's {constants[value]})")
            named = words.search(re.sub(r'"(?:[^"\\]|\\.)*"', '""', code)) or owners.search(signature)
            if sign.search(code) and named:
                found.append(f"{rel(p)}:{no}: a figure's sign checked: {code.strip()}")
    return found


def test_no_front_end_restates_a_grasp_contact_or_object_rule():
    constants, figures = core_rule_constants(), core_figures()
    assert {"MAX_MAGNITUDE", "MIN_MASS", "MIN_FRICTION", "MAX_FRICTION", "MIN_CUP_MOMENT"} <= set(constants.values()), constants
    assert figures == ["friction", "moment", "pull_off", "size", "torsion"], figures
    found = [f for f in figure_rule_sites(front_end_sources(), constants, figures) if not allowed(f)]
    assert not found, "a rule of the core's grasp contacts or objects written again (call the core and map its error):\n" + "\n".join(found)


def test_the_figure_rule_detector_finds_what_it_looks_for(tmp_path):
    src = tmp_path / "x.rs"
    src.write_text(
        "pub const MAX_MAGNITUDE: f64 = 1e12;\n"
        "pub const MAX_MAGNITUDE: f64 = chaindyn::model::MAX_MAGNITUDE;\n"
        "const RATE: f64 = 100.0;\n"
        "let friction = positive(friction, \"friction\")?;\n"
        "if let Some(x) = sides.iter().find(|&&x| !(x > 0.0)) {}\n"
        "let mass = check_mass(mass)?;\n"
        "let rest = if k[i] > 0.0 { 1.0 } else { 0.0 };\n"
        "let e = format!(\"friction must be > 0.0\");\n"
        "fn contact_figure(x: f64, name: &str) -> f64 {\n    positive(x, name)\n}\n"
        "fn build(&self) -> Result<GraspContact, String> {\n    let number = |v| positive(v, key);\n}\n"
        "fn rate(x: f64) -> f64 {\n    positive(x, name)\n}\n",
        encoding="utf-8",
    )
    found = figure_rule_sites([src], {1e12: "MAX_MAGNITUDE"}, ["friction", "size"])
    assert [f.split(": ")[0].rsplit(":", 1)[1] for f in found] == ["1", "4", "5", "10", "13"], found

