"""Examples run as written: every Python block of README.md and docs/*.md (each file's blocks in
order, in one namespace, in a fresh folder where the README's main command has written
`run.mcap`), every `chaindyn` command of their shell blocks that names no placeholder (its
sample output, where one follows, compared line by line), every TOML block (a whole file equal
to the shipped example it annotates, a fragment loaded into the default scenario), and every
docstring example of the package (doctest). The documents' links to each other (files and
#anchors) resolve, the README fits on a screen and keeps the two commands, the index lists every
page, and the user guide has an example of each task. (The Rust blocks of README.md and
docs/rust.md are doctests of the core crate.)"""

from __future__ import annotations

import doctest
import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python < 3.11
    tomllib = None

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


MAIN_COMMAND = "cargo run --release -p chaindyn-cli -- simulate --out run.mcap"
TEST_COMMAND = "bash scripts/test.sh"


def blocks(path: Path, lang: str) -> list[tuple[int, str]]:
    """The fenced blocks of one language: (line of the fence, text)."""
    text = path.read_text(encoding="utf-8")
    pattern = re.compile(r"^```" + re.escape(lang) + r"\n(.*?)^```", re.S | re.M)
    return [(text[: m.start()].count("\n") + 1, m.group(1)) for m in pattern.finditer(text)]


def test_the_readme_fits_on_a_screen_and_keeps_its_examples():
    readme = ROOT / "README.md"
    text = readme.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200, "the README is a page; the manual is in docs/"
    sh = [line for _, block in blocks(readme, "sh") for line in block.splitlines()]
    assert MAIN_COMMAND in sh and TEST_COMMAND in sh, "the two commands, exactly as CI and the tests run them"
    assert python_blocks(readme), "a Python example"
    assert blocks(readme, "rust"), "a Rust example (a doctest of the core crate)"
    assert "docs/README.md" in text


def test_the_index_lists_every_page():
    index = (ROOT / "docs" / "README.md").read_text(encoding="utf-8")
    pages = sorted(p.name for p in (ROOT / "docs").glob("*.md") if p.name != "README.md")
    assert len(pages) >= 10
    missing = [name for name in pages if f"]({name})" not in index]
    assert not missing, f"docs/README.md does not list {missing}"


def test_the_user_guide_covers_every_task():
    """docs/guide.md: runnable examples of each task, the guide's sections in order."""
    guide = ROOT / "docs" / "guide.md"
    text = guide.read_text(encoding="utf-8")
    code = "\n".join(block for _, block in python_blocks(guide))
    for call in ["chaindyn.models.panda(", ".inverse_kinematics(", ".jacobian(", ".forward_dynamics(",
                 ".grasp(", "DecoupledController(", "Simulation(", "_batch(", "run_simulations(",
                 "ContactSimulation(", "SeparationError", "read_log(", "pickle.dumps("]:
        assert call in code, f"docs/guide.md has no example of {call}"
    assert len(python_blocks(guide)) >= 10
    assert text.count("](theory.md#") >= 10, "the guide links into the theory guide"


FENCE = re.compile(r"^```(\S*)", re.M)


@pytest.mark.parametrize("doc", DOCS, ids=[str(p.relative_to(ROOT)) for p in DOCS])
def test_python_blocks_are_labelled_python(doc):
    """A block fenced as ```py or ```python3 would not be run: every Python block says `python`."""
    labels = set(FENCE.findall(doc.read_text(encoding="utf-8")))
    assert not labels & {"py", "python3", "pycon", "ipython"}, f"{doc.name}: fences {sorted(labels)}"


def anchor(heading: str) -> str:
    """The anchor a Markdown renderer gives a heading (GitHub's rule: lower case, punctuation
    other than hyphens and underscores dropped, spaces to hyphens)."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


LINK = re.compile(r"\]\(([^)\s]+\.md)?(#[^)\s]+)?\)")


# The other Markdown files of the repository, whose links into the manual are checked too.
LINKED = [*DOCS, ROOT / "ARCHITECTURE.md", ROOT / "NOTATION.md", ROOT / "models" / "README.md"]


@pytest.mark.parametrize("doc", LINKED, ids=[str(p.relative_to(ROOT)) for p in LINKED])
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


@pytest.mark.parametrize("doc", DOCS, ids=[str(p.relative_to(ROOT)) for p in DOCS])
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


# --- shell blocks: the commands run, their sample outputs are what they print ----------------

CLI_PREFIXES = ("chaindyn ", "cargo run --release -p chaindyn-cli -- ")
# A command line that names a placeholder (`[--quiet]`, `SCENARIO.toml`, `DIR`, `…`) is a
# synopsis, not a command: it is only checked to name a subcommand.
PLACEHOLDER = re.compile(r"[\[…]|\b[A-Z]{2,}\b")
SUBCOMMANDS = {"simulate", "default-scenario", "resolve", "recover", "sweep", "plot"}
WALL_TIME = re.compile(r" in \d+(\.\d+)? s \(\d+(\.\d+)?× real time\)")


def shell_examples(path: Path) -> list[tuple[int, list[str], str | None]]:
    """(line, command lines, expected output or None) of every `sh` block (the output: a `text`
    block right after it, for its last command) and every `console` block (`$ ` lines)."""
    text = path.read_text(encoding="utf-8")
    fences = list(re.finditer(r"^```(\w*)\n(.*?)^```\n", text, re.S | re.M))
    out = []
    for i, m in enumerate(fences):
        line = text[: m.start()].count("\n") + 1
        if m.group(1) == "sh":
            commands = [c for c in m.group(2).splitlines() if c.strip() and not c.startswith("#")]
            after = fences[i + 1] if i + 1 < len(fences) else None
            follows = after is not None and after.group(1) == "text" and not text[m.end(): after.start()].strip()
            out.append((line, commands, after.group(2) if follows else None))
        elif m.group(1) == "console":
            parts = re.split(r"^\$ (.*)\n", m.group(2), flags=re.M)
            assert not parts[0].strip(), f"{path.name}:{line}: a console block starts with `$ `"
            for command, output in zip(parts[1::2], parts[2::2]):
                out.append((line, [command], output))
    return out


def cli_commands(path: Path) -> list[tuple[int, str, str | None]]:
    """The `chaindyn` commands of a document's shell blocks, with the expected output of the
    last command of a block where one follows it."""
    found = []
    for line, commands, output in shell_examples(path):
        ours = [c for c in commands if c.startswith(CLI_PREFIXES)]
        for k, command in enumerate(ours):
            found.append((line, command, output if k == len(ours) - 1 and command == commands[-1] else None))
    return found


@pytest.mark.parametrize("doc", DOCS, ids=[str(p.relative_to(ROOT)) for p in DOCS])
def test_shell_commands_run_and_print_their_sample_output(doc, tmp_path):
    commands = cli_commands(doc)
    if not commands:
        pytest.skip(f"{doc.name} has no chaindyn command")
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    bindir = tmp_path / "bin"
    bindir.mkdir()
    shim = bindir / "chaindyn"
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m chaindyn.cli "$@"\n')
    shim.chmod(0o755)
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.pop("CHAINDYN_PROGRESS_LINES", None)
    ran = 0
    for line, command, expected in commands:
        shell = command.split("  #")[0].strip()
        for prefix in CLI_PREFIXES:
            if shell.startswith(prefix):
                shell = "chaindyn " + shell[len(prefix):]
        args = shell.split()
        assert args[1] in SUBCOMMANDS, f"{doc.name}:{line}: `{command}` names no subcommand"
        if PLACEHOLDER.search(shell):
            continue
        # stdout and stderr in one pipe, in the order the terminal shows them
        p = subprocess.run(["bash", "-c", shell], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, timeout=120)
        assert p.returncode == 0, f"{doc.name}:{line}: `{shell}` exits {p.returncode}: {p.stdout}"
        ran += 1
        if expected is not None:
            got = WALL_TIME.sub(" in … s (…× real time)", p.stdout).splitlines()
            want = WALL_TIME.sub(" in … s (…× real time)", expected).splitlines()
            assert got == want, f"{doc.name}:{line}: `{shell}` prints another output than the document shows"
    assert ran, f"{doc.name}: no command of its shell blocks ran"


# --- TOML blocks: whole files equal the shipped examples, fragments load -----------------------

def toml_blocks() -> list[tuple[Path, int, str]]:
    return [(doc, line, block) for doc in DOCS for line, block in blocks(doc, "toml")]


def with_fragment(fragment: str, base: str) -> str:
    """The default scenario with a fragment's tables in place of its own (a fragment of keys
    without a table, such as `grasps = [...]`, replaces those keys of `[object]`; its `[...]`
    stand for the default's values, in order)."""
    if not re.search(r"^\[", fragment, re.M):
        key = re.match(r"(\w+) = \[", fragment).group(1)
        start = base.index(f"\n{key} = [") + 1
        end = base.index("\n]\n", start) + 3
        defaults = iter(re.findall(r"rpy = (\[[^\]]*\])", base[start:end]))
        fragment = re.sub(r"\[\.\.\.\]", lambda _: next(defaults), fragment)
        return base[:start] + fragment + base[end:]
    for header in re.findall(r"^\[[\w.]+\]$", fragment, re.M):
        if f"\n{header}" in base:
            start = base.index(f"\n{header}") + 1
            nxt = re.search(r"^\[", base[start + len(header):], re.M)
            end = start + len(header) + nxt.start() if nxt else len(base)
            base = base[:start] + base[end:]
    return base + "\n" + fragment


def test_every_toml_block_is_checked():
    assert len(toml_blocks()) >= 4
    for doc, line, block in toml_blocks():
        whole = "[simulation]" in block or block.startswith("base =")
        assert whole or "[...]" in block or re.search(r"^\[\w", block, re.M), f"{doc.name}:{line}"


@pytest.mark.skipif(tomllib is None, reason="tomllib needs Python ≥ 3.11")
@pytest.mark.parametrize("where", [f"{d.name}:{n}" for d, n, _ in toml_blocks()])
def test_toml_blocks_are_the_examples_or_load_into_them(where, tmp_path):
    import chaindyn

    (doc, line, block), = [b for b in toml_blocks() if f"{b[0].name}:{b[1]}" == where]
    lift = (ROOT / "examples" / "lift.toml").read_text(encoding="utf-8")
    if "[simulation]" in block:
        assert tomllib.loads(block) == tomllib.loads(lift), f"{where}: not examples/lift.toml"
        text = block
    elif block.startswith("base ="):
        mass = ROOT / "examples" / "sweeps" / "mass.toml"
        assert tomllib.loads(block) == tomllib.loads(mass.read_text(encoding="utf-8")), f"{where}: not examples/sweeps/mass.toml"
        return
    else:
        text = with_fragment(block, lift)
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(text, encoding="utf-8")
    sim, duration = chaindyn.load_scenario(str(scenario))
    assert duration > 0
