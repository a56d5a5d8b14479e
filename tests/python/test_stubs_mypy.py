"""The type stubs type-check (``mypy --strict``) and match the compiled module
(``python -m mypy.stubtest chaindyn``). scripts/test.sh installs a pinned mypy; without
mypy these tests skip."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import chaindyn

ROOT = Path(__file__).resolve().parents[2]
STUB = ROOT / "python" / "chaindyn" / "_chaindyn.pyi"

pytestmark = pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")


def run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    # In a folder of its own, so that mypy's cache does not land in the working tree.
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=600)


def test_the_installed_stub_is_the_repository_stub():
    installed = Path(chaindyn.__file__).with_name("_chaindyn.pyi")
    assert installed.read_text(encoding="utf-8") == STUB.read_text(encoding="utf-8"), (
        "the installed chaindyn is older than python/chaindyn/_chaindyn.pyi: reinstall it (pip install .)"
    )


def test_mypy_strict_accepts_the_stubs(tmp_path):
    r = run(["mypy", "--strict", "--no-error-summary", str(STUB)], tmp_path)
    assert r.returncode == 0, f"mypy --strict {STUB.name}:\n{r.stdout}{r.stderr}"


def test_mypy_strict_accepts_the_python_modules(tmp_path):
    """The package's own modules (log, models, plot, cli) are typed as strictly as the stub."""
    r = run(["mypy", "--strict", "--no-error-summary", str(ROOT / "python" / "chaindyn")], tmp_path)
    assert r.returncode == 0, f"mypy --strict python/chaindyn:\n{r.stdout}{r.stderr}"


def test_stubtest_finds_no_difference(tmp_path):
    r = run(["mypy.stubtest", "chaindyn"], tmp_path)
    assert r.returncode == 0, f"python -m mypy.stubtest chaindyn:\n{r.stdout}{r.stderr}"
    assert "Success" in r.stdout


def test_stubtest_would_see_a_wrong_stub(tmp_path):
    """The check can fail: a copy of the package whose stub gives Arm.fk another parameter."""
    import shutil

    pkg = tmp_path / "pkg" / "chaindyn"
    shutil.copytree(Path(chaindyn.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    stub = pkg / "_chaindyn.pyi"
    text = stub.read_text(encoding="utf-8")
    old = "    def fk(self, q: _Vec) -> _F64:"
    assert text.count(old) == 1
    stub.write_text(text.replace(old, "    def fk(self, joints: _Vec) -> _F64:"), encoding="utf-8")
    env_path = str(tmp_path / "pkg")
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "chaindyn"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600, env={**__import__("os").environ, "PYTHONPATH": env_path})
    assert r.returncode != 0 and "Arm.fk" in r.stdout, r.stdout + r.stderr
