"""`chaindyn plot` (the `chaindyn.plot` module): every example's log renders, both log kinds,
into a folder it creates; the joints are drawn against the limits the log carries; a missing
matplotlib is a clear error; the Rust binary says where plotting lives."""

from __future__ import annotations

import json
import os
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
    # The suite builds the binary into cargo's target directory: the checkout's, or the one
    # CARGO_TARGET_DIR names.
    exe = Path(os.environ.get("CARGO_TARGET_DIR") or ROOT / "target") / "release" / "chaindyn"
    if not exe.exists():
        pytest.skip("the Rust binary is not built")
    r = subprocess.run([str(exe), "plot", "run.mcap"], capture_output=True, text=True)
    assert r.returncode == 2 and "pip install '.[plot]'" in r.stderr


# --- crafted logs: the plots are total and bounded -------------------------------------------
#
# Each hostile log is a real log of a short run rewritten with the `mcap` package: the same
# schemas, channels and metadata, with its messages' numbers edited or topics added. The plots
# run in a child process under an address-space cap and a timeout, so that a regression fails
# the test instead of exhausting the machine.

import errno
import os
import re
import resource
import textwrap

from mcap.reader import make_reader
from mcap.writer import Writer

PLOT_CAP = 3 << 30     # bytes of address space for a plotting child (it needs about 1 GB)
PLOT_TIMEOUT = 120     # s; the refusals below take a second or two, the drawings tens


def short_log(tmp_path, scenario="lift.toml", duration=0.3):
    """A real log of `duration` s of an example scenario."""
    text = (ROOT / "examples" / scenario).read_text()
    text = re.sub(r"(?m)^duration = [0-9.]+", f"duration = {duration}", text, count=1)
    path = tmp_path / f"short_{Path(scenario).stem}.toml"
    path.write_text(text)
    return simulate(path, tmp_path / f"short_{Path(scenario).stem}.mcap")


def rewrite(src, dst, edit=None, extra=()):
    """Copy the MCAP log `src` to `dst`, each message's JSON through `edit(topic, index, obj)`
    (the message's index on its topic), then the messages of `extra`: (topic, schema name,
    [(log time ns, obj), ...]) on new channels with the schema of that name."""
    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        messages = [(c.topic, m.log_time, m.publish_time, json.loads(m.data)) for _, c, m in reader.iter_messages()]
    schemas, channels = summary.schemas, summary.channels
    with open(dst, "wb") as f:
        w = Writer(f)
        w.start()
        sid = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in schemas.values()}
        by_name = {s.name: sid[s.id] for s in schemas.values()}
        cid = {c.topic: w.register_channel(c.topic, c.message_encoding, sid.get(c.schema_id, 0)) for c in channels.values()}
        for name, data in metadata:
            w.add_metadata(name, data)
        counts = {}
        for topic, t, pt, obj in messages:
            k = counts[topic] = counts.get(topic, -1) + 1
            if edit is not None:
                obj = edit(topic, k, obj)
            w.add_message(cid[topic], log_time=t, publish_time=pt, data=json.dumps(obj).encode())
        for topic, schema, rows in extra:
            c = w.register_channel(topic, "json", by_name[schema])
            for t, obj in rows:
                w.add_message(c, log_time=t, publish_time=t, data=json.dumps(obj).encode())
        w.finish()
    return dst


def numbers(obj, to):
    """`obj` with every number (not booleans) replaced by `to`."""
    if isinstance(obj, dict):
        return {k: numbers(v, to) for k, v in obj.items()}
    if isinstance(obj, list):
        return [numbers(v, to) for v in obj]
    if isinstance(obj, (int, float)) and not isinstance(obj, bool):
        return to
    return obj


def run_plot(args, timeout=PLOT_TIMEOUT, cap=PLOT_CAP):
    """`chaindyn plot ARGS` in a child under an address-space cap; fails on a timeout."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    try:
        return subprocess.run([chaindyn_cmd(), "plot", *map(str, args)], capture_output=True, text=True, timeout=timeout, preexec_fn=limit)
    except subprocess.TimeoutExpired:
        pytest.fail(f"chaindyn plot {args} ran for more than {timeout} s")


def assert_one_line_error(r, *words):
    assert r.returncode == 1, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "Traceback" not in r.stderr


@pytest.fixture(scope="module")
def base_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("base")
    return {"dual": short_log(d), "contact": short_log(d, "plate_circle.toml")}


NULL = None
HALF = "half"


@pytest.mark.parametrize("kind", ["dual", "contact"])
@pytest.mark.parametrize("value", [NULL, HALF, 1e308, -1e308, 1e200, "x"], ids=["null", "half-null", "1e308", "-1e308", "1e200", "strings"])
def test_logs_of_null_or_huge_numbers_are_drawn_without_a_crash(tmp_path, base_logs, kind, value):
    def edit(topic, k, obj):
        if value == HALF:
            return numbers(obj, None) if k % 2 else obj
        return numbers(obj, value)
    log = rewrite(base_logs[kind], tmp_path / "crafted.mcap", edit)
    out = tmp_path / "plots"
    r = run_plot([log, "--out", out, "--dpi", "40"])
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    written = {Path(line).name for line in r.stdout.split()}
    expected = (DUAL - {"scene.png"}) if kind == "dual" else (CONTACT - {"scene.png"})
    assert expected <= written, written
    assert written == {p.name for p in out.iterdir()}, "a file that was not reported, or a temporary left behind"
    for p in out.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p


def test_the_note_says_what_was_left_out(tmp_path, base_logs):
    # In process: the axes of a field with null values carry a note counting them.
    def edit(topic, k, obj):
        if topic == "/tracking_error" and k % 3 == 0:
            obj["position_norm"] = 1e308
        return obj
    log = chaindyn.read_log(rewrite(base_logs["dual"], tmp_path / "n.mcap", edit))
    n = log.messages("/tracking_error")
    notes = []
    real_save = plot._Figures.save

    def save(self, fig, name):
        if name == "object_error.png":
            notes.extend(t.get_text() for a in fig.axes for t in a.texts)
        return real_save(self, fig, name)

    plot._Figures.save = save
    try:
        plot.plot_log(log, tmp_path / "p", dpi=40)
    finally:
        plot._Figures.save = real_save
    assert f"position_norm: {len(range(0, n, 3))} of {n} values null, not finite or beyond ±1e100: not drawn" in notes, notes


def joint_state(n, k):
    return {"header": {"stamp": {"sec": 0, "nsec": 0}, "frame_id": ""}, "name": [f"j{i}" for i in range(n)],
            "position": [0.01 * k + i * 1e-3 for i in range(n)], "velocity": [0.1] * n, "effort": [1.0] * n}


def test_a_chain_of_3000_joints_is_refused_in_one_line_quickly(tmp_path, base_logs):
    def edit(topic, k, obj):
        return joint_state(3000, k) if topic == "/arm1/joint_states" else obj
    log = rewrite(base_logs["dual"], tmp_path / "wide.mcap", edit)
    assert log.stat().st_size < 4 << 20
    r = run_plot([log, "--out", tmp_path / "p"], timeout=60, cap=2 << 30)
    assert_one_line_error(r, "chain 'arm1' has 3000 joints", f"at most {plot.MAX_JOINTS}")
    assert not (tmp_path / "p").exists() or not any((tmp_path / "p").iterdir()), "refused before drawing"
    with pytest.raises(ValueError, match="3000 joints"):
        plot.plot_log(log, tmp_path / "q")


def test_a_chain_at_the_joint_limit_is_drawn_on_shared_axes(tmp_path, base_logs):
    n = plot.MAX_JOINTS
    def edit(topic, k, obj):
        return joint_state(n, k) if topic == "/arm1/joint_states" else obj
    log = rewrite(base_logs["dual"], tmp_path / "wide.mcap", edit)
    r = run_plot([log, "--out", tmp_path / "p", "--dpi", "50"], timeout=PLOT_TIMEOUT)
    assert r.returncode == 0, r.stderr
    check = (tmp_path / "p" / "joints_arm1.png").read_bytes()
    assert check[:8] == b"\x89PNG\r\n\x1a\n"


def test_hundreds_of_joint_state_topics_are_refused_in_one_line_quickly(tmp_path, base_logs):
    rows = [(k * 10_000_000, joint_state(7, k)) for k in range(30)]
    extra = [(f"/extra{i}/joint_states", "sensor_msgs/JointState", rows) for i in range(300)]
    log = rewrite(base_logs["dual"], tmp_path / "many.mcap", extra=extra)
    r = run_plot([log, "--out", tmp_path / "p"], timeout=60, cap=2 << 30)
    assert_one_line_error(r, "302 chains with joint states", f"at most {plot.MAX_CHAINS}")
    assert not (tmp_path / "p").exists() or not any((tmp_path / "p").iterdir())


def test_bad_arguments_are_one_line_errors(tmp_path, base_logs):
    log = base_logs["dual"]
    for args, words in [(["--dpi", "100000"], ["dpi", "10 to 300"]), (["--dpi", "0"], ["dpi"]),
                        (["--times", "nan"], ["times", "finite"]), (["--times", ",".join(["0"] * 13)], ["times", "1 to 12"])]:
        r = run_plot([log, "--out", tmp_path / "p", *args], timeout=60)
        assert_one_line_error(r, *words)
    with pytest.raises(ValueError, match="dpi"):
        plot.plot_log(log, tmp_path / "p", dpi=10**9)


# --- a full disk ----------------------------------------------------------------------------

FULL_DISK_DRIVER = """
import json, os, sys, io, contextlib
from pathlib import Path
from chaindyn import plot
log, out = sys.argv[1], sys.argv[2]
err = io.StringIO()
with contextlib.redirect_stderr(err):
    rc = plot.main([log, "--out", out])
files = {}
for p in Path(out).iterdir():
    data = p.read_bytes()
    files[p.name] = [len(data), data[:8] == b"\\x89PNG\\r\\n\\x1a\\n" and data.rstrip(b"\\0").endswith(b"IEND\\xaeB`\\x82")]
print(json.dumps({"rc": rc, "stderr": err.getvalue(), "files": files}))
"""


def check_full_disk(result, out):
    assert result["rc"] == 1, result
    lines = result["stderr"].strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: cannot write '"), result["stderr"]
    assert "No space left on device" in lines[0], lines[0]
    named = re.match(r"error: cannot write '([^']+)'", lines[0]).group(1)
    assert Path(named).parent == Path(out) and named.endswith(".png"), named
    assert Path(named).name not in result["files"], "the file that failed must not be left"
    for name, (size, complete) in result["files"].items():
        assert name.endswith(".png") and not name.startswith("."), f"temporary left behind: {name}"
        assert size > 0 and complete, (name, size)


def test_a_full_disk_leaves_no_partial_png_and_names_the_file(tmp_path, base_logs):
    """A real full file system: a 96 KiB tmpfs mounted in a private mount namespace (as root,
    or through an unprivileged user namespace); skipped where neither is allowed (the
    in-process test below covers the same path)."""
    unshare = shutil.which("unshare")
    if unshare is None:
        pytest.skip("no unshare(1)")
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    driver = tmp_path / "driver.py"
    driver.write_text(FULL_DISK_DRIVER)
    script = 'mount -t tmpfs -o size=96k tmpfs "$1" || exit 77; exec "$2" "$3" "$4" "$1"'
    cmd = [unshare, "-rm", "sh", "-c", script, "sh", str(mnt), sys.executable, str(driver), str(base_logs["dual"])]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=PLOT_TIMEOUT)
    if r.returncode == 77 or "unshare failed" in r.stderr or "Operation not permitted" in r.stderr:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout.strip().splitlines()[-1])
    check_full_disk(result, mnt)
    assert result["files"], "the first PNGs fit in 96 KiB"


def test_a_write_failing_with_enospc_removes_its_temporary(tmp_path, base_logs, monkeypatch, capsys):
    import matplotlib.figure

    real = matplotlib.figure.Figure.savefig
    calls = []

    def savefig(self, fname, **kw):
        calls.append(Path(fname))
        if len(calls) == 3:
            Path(fname).write_bytes(b"\x89PNG partial")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, fname, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    out = tmp_path / "p"
    rc = plot.main([str(base_logs["dual"]), "--out", str(out), "--dpi", "40"])
    err = capsys.readouterr().err
    files = {p.name: [p.stat().st_size, p.read_bytes().endswith(b"IEND\xaeB`\x82")] for p in out.iterdir()}
    check_full_disk({"rc": rc, "stderr": err, "files": files}, out)
    assert all(c.parent == out and c.name.startswith(".") for c in calls), calls
    assert len(files) == 2
