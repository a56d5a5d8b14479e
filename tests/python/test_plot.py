"""`chaindyn plot` (the `chaindyn.plot` module): every example's log renders, both log kinds,
into a folder it creates; the joints are drawn against the limits the log carries; a missing
matplotlib is a clear error; the Rust binary says where plotting lives."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import chaindyn
from chaindyn import plot

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
DUAL = {"object_error.png", "internal_wrench.png", "contact_wrenches.png", "closure_error.png", "joints_arm1.png", "joints_arm2.png", "scene.png"}
CONTACT = {"contact_errors.png", "contact_force.png", "joints_robot.png", "scene.png"}


def chaindyn_cmd():
    exe = shutil.which("chaindyn", path=str(Path(sys.executable).parent))
    assert exe
    return exe


def simulate(scenario, out):
    r = subprocess.run([chaindyn_cmd(), "simulate", str(scenario), "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return out


def check_png(path: Path):
    import matplotlib.image

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, (path, len(data))
    img = matplotlib.image.imread(path)
    h, w = img.shape[:2]
    assert h >= 300 and w >= 500, (path, img.shape)
    # Not a blank canvas: a fair share of pixels differ from white.
    inked = np.mean(np.any(img[..., :3] < 0.9, axis=-1))
    assert inked > 0.01, (path, inked)


@pytest.mark.parametrize("scenario", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_log_renders(tmp_path, scenario):
    log = simulate(scenario, tmp_path / f"{scenario.stem}.mcap")
    r = subprocess.run([chaindyn_cmd(), "plot", str(log)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    folder = tmp_path / f"{scenario.stem}_plots"
    written = {Path(line).name for line in r.stdout.split()}
    assert written == {p.name for p in folder.iterdir()}
    read = chaindyn.read_log(log)
    kind = CONTACT if "/contact/force" in read else DUAL
    assert kind <= written, written
    # Grasps held by friction (examples/lift_patch.toml): their margins are drawn.
    assert ("grasp_margins.png" in written) == any(t.startswith("/grasp/") for t in read.topics), written
    for p in folder.iterdir():
        check_png(p)


def test_plot_log_from_python_with_options(tmp_path):
    log = simulate(ROOT / "examples" / "lift.toml", tmp_path / "lift.mcap")
    out = tmp_path / "deep" / "er"
    files = plot.plot_log(log, out, times=[0.0, 2.0], dpi=60)
    assert {f.name for f in files} == DUAL and all(f.parent == out for f in files)
    # A Log object needs a folder; a file in the way is refused.
    with pytest.raises(ValueError, match="give `out`"):
        plot.plot_log(chaindyn.read_log(log))
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="is not a folder"):
        plot.plot_log(log, tmp_path / "file")
    assert plot.default_out(tmp_path / "a.mcap") == tmp_path / "a_plots"
    assert plot.default_out(tmp_path / "a.mcap.partial") == tmp_path / "a_plots"


def test_the_log_carries_the_limits_the_plots_draw(tmp_path):
    log = chaindyn.read_log(simulate(ROOT / "examples" / "plate_circle.toml", tmp_path / "c.mcap"))
    chains = json.loads(log.metadata["chaindyn"]["chains"])
    robot = chaindyn.models.panda()
    lower, upper = robot.joint_limits
    j = chains["robot"]["joints"]
    assert j["name"] == robot.joint_names and j["kind"] == ["revolute"] * 7
    np.testing.assert_array_equal(j["lower"], lower)
    np.testing.assert_array_equal(j["upper"], upper)
    assert j["effort"] == [87.0] * 4 + [12.0] * 3 and j["velocity"] == [2.175] * 4 + [2.61] * 3
    frames = chains["robot"]["frames"]
    assert frames[0] == "robot/panda_link0" and frames[-1] == "robot/tool"
    assert len(chains["robot"]["frame_body"]) == len(frames) and chains["robot"]["frame_body"][0] == -1
    tf = log["/tf"]
    assert all(f"transforms.{f}.translation" in tf for f in frames)
    assert chains["environment"]["joints"]["kind"][0] == "prismatic"
    assert json.loads(log.metadata["chaindyn"]["boxes"])[0]["frame"] == "contact"


def test_errors(tmp_path):
    r = subprocess.run([chaindyn_cmd(), "plot", str(tmp_path / "missing.mcap")], capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1
    not_a_log = tmp_path / "x.mcap"
    not_a_log.write_text("hello")
    r = subprocess.run([sys.executable, "-m", "chaindyn.plot", str(not_a_log)], capture_output=True, text=True)
    assert r.returncode == 1 and "not an MCAP file" in r.stderr


def test_without_matplotlib_the_error_names_the_extra(tmp_path):
    log = simulate(ROOT / "examples" / "lift.toml", tmp_path / "lift.mcap")
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from chaindyn.plot import main\n"
            f"sys.exit(main([{str(log)!r}]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 1 and "pip install 'chaindyn[plot]'" in r.stderr, r.stderr


def test_the_rust_binary_says_where_plotting_is():
    exe = ROOT / "target" / "release" / "chaindyn"
    if not exe.exists():
        pytest.skip("the Rust binary is not built")
    r = subprocess.run([str(exe), "plot", "run.mcap"], capture_output=True, text=True)
    assert r.returncode == 2 and "pip install '.[plot]'" in r.stderr
