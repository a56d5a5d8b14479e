#!/usr/bin/env python3
"""Copy the docstrings of the type stubs into the bindings' Rust doc comments.

The Python documentation has one text, written in ``python/chaindyn/_chaindyn.pyi`` (what type
checkers and IDEs read) and repeated in the ``///`` comments of ``crates/chaindyn-py/src``
(what pyo3 turns into the runtime ``__doc__``, i.e. what ``help()`` shows).
``tests/python/test_stubs_docs.py`` checks, on the built module, that the two agree. This
script is the way to make them agree after editing the stub: for each public class,
function, method and property of the stub it finds the Rust item that pyo3 exports under that
name and replaces the ``///`` lines above it with the stub's docstring.

    python scripts/sync_pydocs.py           # rewrite the Rust doc comments
    python scripts/sync_pydocs.py --check   # list what differs, change nothing (exit 1 if any)

An item is found by its Python name (``#[pyo3(name = ...)]``, ``#[getter(name)]``,
``#[pyclass(name = ...)]``, a getter's ``get_`` prefix dropped) and its class (the ``impl`` or
``struct`` around it, or the binding macros that write a class's ``#[pymethods]`` block). The
exception classes are made at run time in ``errors.rs`` and are not handled here: their text is
the string given to ``new_class``.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import re
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

ROOT = Path(__file__).resolve().parents[1]
STUB = ROOT / "python" / "chaindyn" / "_chaindyn.pyi"
SRC = ROOT / "crates" / "chaindyn-py" / "src"


def set_root(root: Path) -> None:
    """Work on the checkout at ``root`` (default: the one holding this script)."""
    global ROOT, STUB, SRC
    ROOT = root.resolve()
    STUB = ROOT / "python" / "chaindyn" / "_chaindyn.pyi"
    SRC = ROOT / "crates" / "chaindyn-py" / "src"

# Macros whose invocation writes the #[pymethods] block of a class (invocation -> class).
MACRO_CLASSES = {
    "change_of_basis_methods!": "ChangeOfBasis",
    "decoupled_controller_methods!": "DecoupledController",
}
# The record_methods! macro (lib.rs) writes `__len__` and `to_dict` for both record classes, and
# each class's invocation lists its channels' getters (`name => Dtype;` under their docs).
RECORD_CLASSES = ("SimulationRecord", "ContactRecord")

ITEM_FN = re.compile(r"^(\s*)(?:pub(?:\([a-z]+\))?\s+)?fn\s+(\w+)")
ITEM_STRUCT = re.compile(r"^(\s*)(?:pub(?:\([a-z]+\))?\s+)?struct\s+(\w+)")
ITEM_FIELD = re.compile(r"^(\s*)(?:pub(?:\([a-z]+\))?\s+)?(\w+)\s*:")
ITEM_MACRO_GETTER = re.compile(r"^(\s*)(\w+)\s*(?:=>\s*\w+|,\s*\w+)\s*;\s*$")
IMPL = re.compile(r"^\s*impl\b(?:<[^>]*>)?\s+(.*?)\s*\{")
RECORD_MACRO = re.compile(r"^\s*record_methods!\s*\{\s*(\w+)")
NAME_ATTR = re.compile(r'name\s*=\s*"(\w+)"')
GETTER_ATTR = re.compile(r"#\[getter\((\w+)\)\]")


class Item:
    """A Rust item pyo3 exports: its file, line range of the doc block, indentation."""

    def __init__(self, path: Path, doc_start: int, item_line: int, indent: str) -> None:
        self.path, self.doc_start, self.item_line, self.indent = path, doc_start, item_line, indent


def _attr_block(lines: List[str], i: int) -> int:
    """The first line of the attributes, doc and plain comments right above line i."""
    j = i
    while j > 0:
        s = lines[j - 1].strip()
        if s.startswith("///") or s.startswith("#[") or (s.startswith("//") and not s.startswith("//!")):
            j -= 1
        else:
            break
    return j


def _python_name(rust: str, attrs: List[str], getter: bool) -> str:
    for a in attrs:
        m = GETTER_ATTR.search(a)
        if m:
            return m.group(1)
        if a.startswith("#[pyo3(") or a.startswith("#[pyclass("):
            m = NAME_ATTR.search(a)
            if m:
                return m.group(1)
    if getter and rust.startswith("get_"):
        return rust[4:]
    return rust


def index() -> Tuple[Dict[Tuple[str, str], List[Item]], Dict[str, str]]:
    """(class or "", Python name) -> the Rust items, and Rust struct -> Python class."""
    items: Dict[Tuple[str, str], List[Item]] = {}
    classes: Dict[str, str] = {}
    files = sorted(SRC.rglob("*.rs"))
    # First the classes, so that `impl PyX` is known to be class X.
    for path in files:
        lines = path.read_text(encoding="utf-8").split("\n")
        for i, line in enumerate(lines):
            m = ITEM_STRUCT.match(line)
            if m:
                attrs = [lines[k].strip() for k in range(_attr_block(lines, i), i)]
                if any(a.startswith("#[pyclass") for a in attrs):
                    classes[m.group(2)] = _python_name(m.group(2), attrs, False)
    for path in files:
        lines = path.read_text(encoding="utf-8").split("\n")
        owner: Optional[str] = None
        in_macro_rules = False
        for i, line in enumerate(lines):
            if line.startswith("macro_rules!"):
                in_macro_rules = True
                owner = None
                continue
            if in_macro_rules and line.startswith("}"):
                in_macro_rules = False
                continue
            m = IMPL.match(line)
            if m:
                # `impl Trait for X` is no #[pymethods] block.
                owner = None if " for " in m.group(1) else classes.get(m.group(1))
                continue
            m = RECORD_MACRO.match(line)
            if m:
                owner = classes.get(m.group(1), m.group(1))
                continue
            for macro, cls in MACRO_CLASSES.items():
                if line.startswith(macro):
                    owner = cls
            start = _attr_block(lines, i)
            attrs = [lines[k].strip() for k in range(start, i)]
            is_getter = any(a.startswith("#[getter") for a in attrs)
            m = ITEM_STRUCT.match(line)
            if m and m.group(2) in classes:
                items.setdefault((classes[m.group(2)], "__doc__"), []).append(Item(path, start, i, m.group(1)))
                owner = classes[m.group(2)]
                continue
            m = ITEM_FN.match(line)
            if m:
                indent, rust = m.group(1), m.group(2)
                if in_macro_rules and path.name == "lib.rs" and rust in ("__len__", "to_dict"):
                    for cls in RECORD_CLASSES:
                        items.setdefault((cls, rust), []).append(Item(path, start, i, indent))
                    continue
                if indent == "" and any(a.startswith("#[pymodule") for a in attrs):
                    items.setdefault(("", "__doc__"), []).append(Item(path, start, i, indent))
                elif indent == "" and any(a.startswith("#[pyfunction") for a in attrs):
                    items.setdefault(("", _python_name(rust, attrs, False)), []).append(Item(path, start, i, indent))
                elif indent and owner and not in_macro_rules:
                    items.setdefault((owner, _python_name(rust, attrs, is_getter)), []).append(Item(path, start, i, indent))
                continue
            if owner and not in_macro_rules:
                m = ITEM_FIELD.match(line)
                if m and any(a.startswith("#[pyo3(get") for a in attrs):
                    items.setdefault((owner, _python_name(m.group(2), attrs, False)), []).append(
                        Item(path, start, i, m.group(1)))
                    continue
                m = ITEM_MACRO_GETTER.match(line)
                if m and (owner in MACRO_CLASSES.values() or owner in RECORD_CLASSES):
                    items.setdefault((owner, m.group(2)), []).append(Item(path, start, i, m.group(1)))
    # The macro-made contact functions: `$(#[doc])* name<'py> -> ...` inside an invocation.
    return items, classes


CONTACT_FN = re.compile(r"^(\s*)(\w+)<'py>\s*->")


def _contact_functions(items: Dict[Tuple[str, str], List[Item]]) -> None:
    for path in sorted(SRC.rglob("*.rs")):
        lines = path.read_text(encoding="utf-8").split("\n")
        for i, line in enumerate(lines):
            m = CONTACT_FN.match(line)
            if m and i > 0 and "contact_problem_function!" in "".join(lines[max(0, i - 30):i]):
                items.setdefault(("", m.group(2)), []).append(Item(path, _attr_block(lines, i), i, m.group(1)))


def stub_docs() -> Dict[Tuple[str, str], str]:
    """(class or "", name) -> cleaned docstring of every public stub object that has one."""
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    out: Dict[Tuple[str, str], str] = {}
    doc = ast.get_docstring(tree)
    if doc:
        out[("", "__doc__")] = doc
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            d = ast.get_docstring(node)
            if d:
                out[("", node.name)] = d
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            d = ast.get_docstring(node)
            if d:
                out[(node.name, "__doc__")] = d
            body = node.body
            for item in body:
                if isinstance(item, ast.FunctionDef):
                    d = ast.get_docstring(item)
                    if d and item.name != "__new__":
                        out[(node.name, item.name)] = d
            for a, b in zip(body, body[1:]):
                if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name):
                    if isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
                        out[(node.name, a.target.id)] = inspect.cleandoc(b.value.value)
    return out


def doc_lines(text: str, indent: str) -> List[str]:
    return [f"{indent}///" if not line else f"{indent}/// {line}" for line in text.split("\n")]


def current_doc(lines: List[str], item: Item) -> str:
    out = []
    for k in range(item.doc_start, item.item_line):
        s = lines[k].strip()
        if s.startswith("///"):
            out.append(s[4:] if s.startswith("/// ") else s[3:])
    return "\n".join(out)


EXCEPTIONS = {"ChaindynError", "ModelError", "DynamicsError", "SimulationError", "SeparationError", "LimitError", "SlipError", "DropError"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="report differences, write nothing")
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout (default: this script's)")
    args = ap.parse_args()
    set_root(args.root)
    items, _ = index()
    _contact_functions(items)
    edits: Dict[Path, List[Tuple[Item, str]]] = {}
    problems = []
    for key, text in stub_docs().items():
        if key[0] in EXCEPTIONS:
            continue
        found = items.get(key, [])
        if len(found) != 1:
            problems.append(f"{key[0] or '<module>'}.{key[1]}: {len(found)} Rust items found")
            continue
        edits.setdefault(found[0].path, []).append((found[0], text))
    # An item shared by several classes (the record macro) must have one text in the stub.
    for path, todo in edits.items():
        by_line: Dict[int, List[Tuple[Item, str]]] = {}
        for item, text in todo:
            by_line.setdefault(item.item_line, []).append((item, text))
        for line, same in by_line.items():
            if len({t for _, t in same}) > 1:
                problems.append(f"{path.relative_to(ROOT)}:{line + 1}: shared by several classes, whose stub texts differ")
        edits[path] = [same[0] for same in by_line.values() if len({t for _, t in same}) == 1]
    changed = []
    for path, todo in edits.items():
        lines = path.read_text(encoding="utf-8").split("\n")
        # Bottom up, so that earlier line numbers stay valid.
        for item, text in sorted(todo, key=lambda t: -t[0].item_line):
            if current_doc(lines, item) == text:
                continue
            changed.append(f"{path.relative_to(ROOT)}:{item.item_line + 1}")
            keep = [lines[k] for k in range(item.doc_start, item.item_line) if not lines[k].strip().startswith("///")]
            lines[item.doc_start:item.item_line] = doc_lines(text, item.indent) + keep
        if not args.check:
            path.write_text("\n".join(lines), encoding="utf-8")
    for p in problems:
        print(f"not found: {p}", file=sys.stderr)
    for c in changed:
        print(("differs: " if args.check else "rewrote: ") + c)
    return 1 if (problems or (args.check and changed)) else 0


if __name__ == "__main__":
    sys.exit(main())
