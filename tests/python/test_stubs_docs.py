"""help() shows the stubs: the runtime docstrings and text signatures of the compiled module
equal the type stubs' text (the comparison is in stubdocs.py; scripts/sync_pydocs.py copies the
stub text into the Rust doc comments after an edit of the stub)."""

from __future__ import annotations

import pydoc

import pytest

import chaindyn
import chaindyn._chaindyn as compiled
from stubdocs import STUB, compare_docs, compare_signatures, mismatches, runtime_params, stub_params


def test_every_runtime_docstring_equals_the_stub():
    found = mismatches(compiled)
    assert not found, (
        f"{len(found)} difference(s) between the stubs and the runtime docs (edit the stub, then run "
        "python scripts/sync_pydocs.py and rebuild):\n\n" + "\n\n".join(found)
    )


def test_the_comparison_covers_every_kind_of_object():
    """Enough of the module is checked that an empty comparison would be noticed."""
    import ast

    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    classes = [n for n in tree.body if isinstance(n, ast.ClassDef) and not n.name.startswith("_")]
    functions = [n for n in tree.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")]
    methods = [m for c in classes for m in c.body if isinstance(m, ast.FunctionDef) and not m.name.startswith("_")]
    assert len(classes) >= 25 and len(functions) >= 6 and len(methods) >= 150


def test_help_shows_the_full_stub_text():
    text = pydoc.render_doc(chaindyn.Arm.from_urdf, renderer=pydoc.plaintext)
    assert "tip_link: last link of the chain" in text
    assert "Raises ModelError (a ValueError)" in text
    text = pydoc.render_doc(chaindyn.DualArm, renderer=pydoc.plaintext)
    assert "c1=0.5" in text and "arm1, arm2: their tool frames" in text


# --- the comparison itself can fail ---------------------------------------------------------


def test_different_texts_are_reported_with_both_versions():
    msg = compare_docs("Arm.fk", "(4, 4) tool pose in the world.", "(4, 4) tool pose in the base frame.")
    assert msg is not None and "Arm.fk" in msg and "world" in msg and "base frame" in msg


def test_equal_texts_agree_after_the_signature_header_and_cleandoc():
    stub = """(6, n) tool Jacobian.

        q: (n,)."""
    runtime = "jacobian($self, q)\n--\n\n(6, n) tool Jacobian.\n\nq: (n,)."
    assert compare_docs("Arm.jacobian", stub, runtime) is None


def test_a_missing_docstring_is_reported():
    assert "no docstring" in (compare_docs("Arm.dof", None, "Number of degrees of freedom n.") or "")
    assert compare_docs("Arm.dof", "Number of degrees of freedom n.", None) is not None


def test_a_changed_stub_docstring_is_found_on_the_module():
    text = STUB.read_text(encoding="utf-8")
    old = '"""(n, n) joint-space mass matrix D(q), full and symmetric."""'
    assert text.count(old) == 1
    found = mismatches(compiled, text.replace(old, '"""(n, n) the mass matrix, upper triangle only."""'))
    assert [m.split(":")[0] for m in found] == ["Arm.mass_matrix"]


def test_signature_mismatches_are_reported():
    import ast

    def params(src: str):
        fn = ast.parse(src).body[0]
        assert isinstance(fn, ast.FunctionDef)
        return stub_params(fn)

    runtime = runtime_params(compiled.DualArm.project)  # (q, tol=1e-12, max_iterations=50, within_limits=False)
    assert runtime is not None
    assert compare_signatures("p", params("def project(self, q, tol=1e-12, max_iterations=50, within_limits=False): ..."), runtime) is None
    assert compare_signatures("p", params("def project(self, q, tol=..., max_iterations=..., within_limits=...): ..."), runtime) is None
    assert "default" in (compare_signatures("p", params("def project(self, q, tol=1e-9, max_iterations=50, within_limits=False): ..."), runtime) or "")
    assert "parameters differ" in (compare_signatures("p", params("def project(self, q, tolerance=1e-12, max_iterations=50, within_limits=False): ..."), runtime) or "")
    assert compare_signatures("p", params("def project(self, q, tol, max_iterations=50, within_limits=False): ..."), runtime) is not None
    # A keyword-only parameter of the stub that the runtime takes by position too.
    assert "keyword-only" in (compare_signatures("p", params("def project(self, q, *, tol=1e-12, max_iterations=50, within_limits=False): ..."), runtime) or "")
    # An integer default is not a float default.
    assert compare_signatures("p", params("def project(self, q, tol=1e-12, max_iterations=50.0, within_limits=False): ..."), runtime) is not None


def test_a_constructor_signature_is_checked_against_the_class():
    text = STUB.read_text(encoding="utf-8")
    old = 'def __new__(cls, arm1: Arm, arm2: Arm, obj: RigidObject, c1: float = 0.5) -> "DualArm": ...'
    assert text.count(old) == 1
    found = mismatches(compiled, text.replace(old, old.replace("c1: float = 0.5", "c1: float = 0.25")))
    assert [m.split(":")[0] for m in found] == ["DualArm.__new__"]


def test_an_attribute_documented_in_the_stub_must_be_a_runtime_descriptor():
    text = STUB.read_text(encoding="utf-8")
    old = "    index: int\n"
    assert text.count(old) == 1
    found = mismatches(compiled, text.replace(old, old + '    """Which run stopped."""\n'))
    assert [m.split(":")[0] for m in found] == ["SimulationError.index"]


# --- the exception classes: attributes on the instance, not class-level None ---------------


@pytest.mark.parametrize("cls, names", [
    (chaindyn.SimulationError, ["record", "time", "index"]),
    (chaindyn.SeparationError, ["record", "time", "step", "force", "tipping", "center_of_pressure"]),
    (chaindyn.LimitError, ["record", "time", "step", "arm", "joint", "kind", "value", "limit"]),
    (chaindyn.SlipError, ["record", "time", "step", "arm", "margin", "binding"]),
    (chaindyn.DropError, ["record", "time", "step", "dropped"]),
    (chaindyn.DynamicsError, ["arm", "position_error", "orientation_error", "runs", "best", "arm_index"]),
])
def test_exception_attributes_are_instance_attributes(cls, names):
    for name in names:
        assert not hasattr(cls, name), f"{cls.__name__}.{name} is a class attribute"
        assert name in cls.__doc__, f"{cls.__name__}'s docstring does not describe {name}"


def test_the_rust_doc_comments_carry_the_stub_text():
    """The check of the sources (no build needed): scripts/sync_pydocs.py --check finds every
    stub object's Rust item and its ``///`` text equal to the stub's."""
    import subprocess
    import sys

    script = STUB.parents[2] / "scripts" / "sync_pydocs.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"run python scripts/sync_pydocs.py:\n{r.stdout}{r.stderr}"


def test_the_source_check_fails_on_a_changed_stub_and_the_script_repairs_it(tmp_path):
    import shutil
    import subprocess
    import sys

    root = STUB.parents[2]
    script = root / "scripts" / "sync_pydocs.py"
    shutil.copytree(root / "crates" / "chaindyn-py" / "src", tmp_path / "crates" / "chaindyn-py" / "src")
    (tmp_path / "python" / "chaindyn").mkdir(parents=True)
    text = STUB.read_text(encoding="utf-8")
    old = '"""(n, n) joint-space mass matrix D(q), full and symmetric."""'
    new = '"""(n, n) joint-space mass matrix D(q).\n\n        Full and symmetric."""'
    assert text.count(old) == 1
    (tmp_path / "python" / "chaindyn" / "_chaindyn.pyi").write_text(text.replace(old, new), encoding="utf-8")

    def sync(*flags: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, str(script), "--root", str(tmp_path), *flags],
                              capture_output=True, text=True, timeout=120)

    r = sync("--check")
    assert r.returncode == 1 and "arm.rs" in r.stdout, r.stdout + r.stderr
    assert sync().returncode == 0
    assert sync("--check").returncode == 0
    arm_rs = (tmp_path / "crates" / "chaindyn-py" / "src" / "arm.rs").read_text(encoding="utf-8")
    assert "    /// (n, n) joint-space mass matrix D(q).\n    ///\n    /// Full and symmetric.\n" in arm_rs


# --- the signatures' defaults are the core's -------------------------------------------------


def _stub_function(qualname):
    import ast

    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    cls, _, method = qualname.partition(".")
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
    name = method or "__new__"
    return next(m for m in node.body if isinstance(m, ast.FunctionDef) and m.name == name)


def _runtime_callable(qualname):
    obj = compiled
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def test_every_signature_default_is_the_cores():
    """The defaults the text signatures (help()) and the stub show are the ones the bindings
    take from the core (`_defaults()`: SimOptions::DEFAULT, ContactSimOptions::DEFAULT,
    IkOptions::DEFAULT, …), value and type."""
    table = compiled._defaults()
    signatures = {k: v for k, v in table.items() if k != "force_policy"}
    assert len(signatures) >= 9 and sum(len(v) for v in signatures.values()) >= 30
    for qualname, defaults in signatures.items():
        runtime = {p.name: p.default for p in runtime_params(_runtime_callable(qualname))}
        stub = {p.name: p.default for p in stub_params(_stub_function(qualname))}
        for key, value in defaults.items():
            for where, params in (("text signature", runtime), ("stub", stub)):
                assert key in params, f"{qualname}({key}=…): not in the {where}"
                shown = params[key]
                assert type(shown) is type(value) and shown == value, f"{qualname}: the {where} shows {key}={shown!r}, the core's default is {value!r}"


def test_the_defaults_table_can_fail():
    """A literal that differs from the core's default is found (the comparison is not empty)."""
    table = compiled._defaults()
    assert table["Simulation"]["dt"] == 1e-3 and table["Simulation"]["record_every"] == 1
    runtime = {p.name: p.default for p in runtime_params(compiled.Simulation)}
    assert runtime["dt"] == table["Simulation"]["dt"] and runtime["dt"] != 2e-3
    assert type(runtime["record_every"]) is int and type(runtime["dt"]) is float
