"""The comparison behind test_stubs_docs.py: every public object of the type stubs
(python/chaindyn/_chaindyn.pyi) against the compiled module.

`help()` and IDEs that introspect the module read the runtime ``__doc__`` (pyo3 writes it from
the Rust ``///`` comments) and ``__text_signature__``; type checkers read the stubs. The two are
kept identical: `mismatches()` lists every difference, in a form that names the object and
shows both texts.

What is compared, for each public class, function, method and property of the stub:
- the docstring: the stub's against the runtime ``__doc__`` after the text-signature header
  that pyo3 may put first (``name(...)\\n--\\n\\n``), both through ``inspect.cleandoc``; an
  object without a docstring in the stub is a mismatch too (``help()`` would have nothing);
- the signature, where the runtime exposes one (``__text_signature__``; for a class, its
  constructor's, checked against the stub's ``__new__``): the parameter names in order, their
  kinds (positional-only, keyword-only) and the defaults that are literals in the stub;
- every annotated class attribute that carries a docstring in the stub must be a descriptor at
  runtime (a pyo3 getter or field) with that docstring.
"""

from __future__ import annotations

import ast
import inspect
import re
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Iterator, List, Optional

ROOT = Path(__file__).resolve().parents[2]
STUB = ROOT / "python" / "chaindyn" / "_chaindyn.pyi"

_HEADER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\(.*?\)\n--\n\n", re.S)


def runtime_doc(doc: Optional[str]) -> Optional[str]:
    """A runtime docstring without pyo3's text-signature header, cleaned; None stays None."""
    if doc is None:
        return None
    return inspect.cleandoc(_HEADER.sub("", doc, count=1))


def stub_doc(doc: Optional[str]) -> Optional[str]:
    return None if doc is None else inspect.cleandoc(doc)


def compare_docs(name: str, stub: Optional[str], runtime: Optional[str]) -> Optional[str]:
    """None when the two texts agree, else a message naming ``name`` with both texts."""
    s, r = stub_doc(stub), runtime_doc(runtime)
    if s is None:
        return f"{name}: no docstring in the stub"
    if s == r:
        return None
    return f"{name}: the runtime __doc__ differs from the stub\n--- stub:\n{s}\n--- runtime:\n{r}"


@dataclass
class Param:
    name: str
    default: Any  # a literal value, or _NO_DEFAULT, or _UNKNOWN (not a literal in the stub)
    kind: str = "any"  # "positional-only", "any" (positional or keyword), "keyword-only", "var"


_NO_DEFAULT = object()
_UNKNOWN = object()


def stub_params(fn: ast.FunctionDef) -> List[Param]:
    """The parameters of a stub function, without self/cls."""
    args = fn.args
    positional = [*args.posonlyargs, *args.args]
    defaults: List[Any] = [_NO_DEFAULT] * (len(positional) - len(args.defaults)) + list(args.defaults)
    out = []
    for k, (a, d) in enumerate(zip(positional, defaults)):
        out.append(Param(a.arg, _literal(d), "positional-only" if k < len(args.posonlyargs) else "any"))
    if args.vararg is not None:
        out.append(Param("*" + args.vararg.arg, _NO_DEFAULT, "var"))
    for a, d in zip(args.kwonlyargs, args.kw_defaults):
        out.append(Param(a.arg, _NO_DEFAULT if d is None else _literal(d), "keyword-only"))
    if args.kwarg is not None:
        out.append(Param("**" + args.kwarg.arg, _NO_DEFAULT, "var"))
    is_method = bool(out) and out[0].name in ("self", "cls")
    return out[1:] if is_method else out


def _literal(node: Any) -> Any:
    if node is _NO_DEFAULT:
        return _NO_DEFAULT
    if isinstance(node, ast.Constant) and node.value is Ellipsis:
        return _UNKNOWN
    try:
        return ast.literal_eval(node)
    except ValueError:
        return _UNKNOWN


def runtime_params(obj: Any) -> Optional[List[Param]]:
    """The parameters of a runtime callable from its text signature (None if it has none)."""
    if getattr(obj, "__text_signature__", None) is None:
        return None
    try:
        sig = inspect.signature(obj)
    except (ValueError, TypeError):
        return None
    out = []
    kinds = {inspect.Parameter.POSITIONAL_ONLY: "positional-only", inspect.Parameter.POSITIONAL_OR_KEYWORD: "any",
             inspect.Parameter.KEYWORD_ONLY: "keyword-only"}
    for p in sig.parameters.values():
        if p.kind is inspect.Parameter.VAR_POSITIONAL:
            name = "*" + p.name
        elif p.kind is inspect.Parameter.VAR_KEYWORD:
            name = "**" + p.name
        else:
            name = p.name
        default = _NO_DEFAULT if p.default is inspect.Parameter.empty else p.default
        out.append(Param(name, default, kinds.get(p.kind, "var")))
    if out and out[0].name in ("self", "cls", "$self", "$cls"):
        out = out[1:]
    return out


def compare_signatures(name: str, stub: List[Param], runtime: Optional[List[Param]]) -> Optional[str]:
    """None when the names (in order) and the stub's literal defaults agree with the runtime."""
    if runtime is None:
        return None
    sn, rn = [p.name for p in stub], [p.name for p in runtime]
    if sn != rn:
        return f"{name}: parameters differ: stub ({', '.join(sn)}), runtime ({', '.join(rn)})"
    for s, r in zip(stub, runtime):
        if s.kind != r.kind:
            return f"{name}: parameter {s.name} is {s.kind} in the stub, {r.kind} at runtime"
        if s.default is _UNKNOWN:
            continue
        if (s.default is _NO_DEFAULT) != (r.default is _NO_DEFAULT):
            return f"{name}: parameter {s.name}: a default in one of stub and runtime only"
        if s.default is not _NO_DEFAULT and not (s.default == r.default and type(s.default) is type(r.default)):
            return f"{name}: parameter {s.name}: default {s.default!r} in the stub, {r.default!r} at runtime"
    return None


def _decorators(fn: ast.FunctionDef) -> List[str]:
    out = []
    for d in fn.decorator_list:
        if isinstance(d, ast.Name):
            out.append(d.id)
        elif isinstance(d, ast.Attribute):
            out.append(d.attr)
    return out


def _public(name: str) -> bool:
    return not name.startswith("_")


def _attribute_docs(body: List[ast.stmt]) -> Iterator[tuple[str, str]]:
    """(name, docstring) of each annotated attribute followed by a string literal."""
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name):
            if isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
                yield a.target.id, b.value.value


def mismatches(module: ModuleType, stub_text: Optional[str] = None) -> List[str]:
    """Every difference between the stub text (default: the repository's stub) and ``module``."""
    tree = ast.parse(STUB.read_text(encoding="utf-8") if stub_text is None else stub_text)
    out: List[Optional[str]] = []
    out.append(compare_docs(module.__name__, ast.get_docstring(tree, clean=False), module.__doc__))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and _public(node.name):
            obj = getattr(module, node.name, None)
            if obj is None:
                out.append(f"{node.name}: in the stub, not in the module")
                continue
            out.append(compare_docs(node.name, ast.get_docstring(node, clean=False), obj.__doc__))
            out.append(compare_signatures(node.name, stub_params(node), runtime_params(obj)))
        elif isinstance(node, ast.ClassDef) and _public(node.name):
            out.extend(_class_mismatches(module, node))
    return [m for m in out if m is not None]


def _class_mismatches(module: ModuleType, node: ast.ClassDef) -> Iterator[Optional[str]]:
    cls = getattr(module, node.name, None)
    if cls is None:
        yield f"{node.name}: in the stub, not in the module"
        return
    yield compare_docs(node.name, ast.get_docstring(node, clean=False), cls.__doc__)
    for item in node.body:
        if not isinstance(item, ast.FunctionDef):
            continue
        qual = f"{node.name}.{item.name}"
        if any(d in ("setter", "deleter") for d in _decorators(item)):
            continue  # the property's text is on its getter
        if item.name == "__new__":
            # pyo3 gives the class the text signature of its constructor.
            yield compare_signatures(qual, stub_params(item), runtime_params(cls))
            continue
        if not _public(item.name) and ast.get_docstring(item) is None:
            continue  # a dunder without text of its own (pyo3's generated slot docs)
        raw = inspect.getattr_static(cls, item.name, None)
        if raw is None:
            yield f"{qual}: in the stub, not in the module"
            continue
        if isinstance(raw, (staticmethod, classmethod)):
            raw = raw.__func__
        yield compare_docs(qual, ast.get_docstring(item, clean=False), getattr(raw, "__doc__", None))
        if "property" not in _decorators(item):
            yield compare_signatures(qual, stub_params(item), runtime_params(getattr(cls, item.name)))
    documented = dict(_attribute_docs(node.body))
    for a in node.body:
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and _public(a.target.id):
            if a.target.id not in documented and hasattr(inspect.getattr_static(cls, a.target.id, None), "__get__"):
                yield f"{node.name}.{a.target.id}: no docstring in the stub"
    for name, doc in documented.items():
        qual = f"{node.name}.{name}"
        raw = inspect.getattr_static(cls, name, None)
        if raw is None or not hasattr(raw, "__get__"):
            yield f"{qual}: documented as an attribute in the stub, but not a descriptor at runtime (its text is not in help())"
            continue
        yield compare_docs(qual, doc, raw.__doc__)
