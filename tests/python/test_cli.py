"""End-to-end: the `chaindyn` command on the default and every example scenario, the logs
read back with the `mcap` package (an independent reader) and with `chaindyn.read_log`."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import chaindyn

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
PER_STEP = [
    "/tf",
    "/arm1/joint_states",
    "/arm2/joint_states",
    "/object/pose",
    "/object/twist",
    "/internal_wrench",
    "/contact_wrench/arm1",
    "/contact_wrench/arm2",
    "/closure_error",
    "/energy",
    "/tracking_error",
    "/limits",
]
SCHEMAS = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/object/pose": "foxglove.PoseInFrame",
    "/arm1/joint_states": "sensor_msgs/JointState",
    "/internal_wrench": "chaindyn.InternalWrench",
}


def chaindyn_cmd():
    exe = shutil.which("chaindyn", path=str(Path(sys.executable).parent))
    assert exe, "pip install . puts a `chaindyn` command beside the interpreter"
    return exe


def simulate(tmp_path, scenario=None, extra=()):
    out = tmp_path / "run.mcap"
    args = [chaindyn_cmd(), "simulate", *([str(scenario)] if scenario else []), "--out", str(out), *extra]
    r = subprocess.run(args, capture_output=True, text=True, timeout=600)
    return r, out


def read_with_mcap(path):
    """Per topic: schema name, encoding, decoded messages with their log times."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {}
        for schema, channel, message in reader.iter_messages():
            t = topics.setdefault(channel.topic, {"schema": schema.name, "schema_encoding": schema.encoding, "encoding": channel.message_encoding, "messages": []})
            t["messages"].append((message.log_time * 1e-9, json.loads(message.data)))
            json.loads(schema.data)  # every schema is valid JSON
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return topics, metadata, summary


@pytest.fixture(scope="module")
def default_log(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("default")
    r, out = simulate(tmp)
    assert r.returncode == 0, r.stderr
    return r, out


def test_default_run_summary_and_channels(default_log):
    r, out = default_log
    assert "real time" in r.stdout and "max closure error" in r.stdout
    topics, metadata, summary = read_with_mcap(out)
    assert set(PER_STEP) | {"/scene"} == set(topics)
    for topic in PER_STEP:
        assert len(topics[topic]["messages"]) == 401, topic  # 4 s at 100 Hz, and the final state
        assert topics[topic]["encoding"] == "json" and topics[topic]["schema_encoding"] == "jsonschema"
    assert len(topics["/scene"]["messages"]) == 1
    for topic, name in SCHEMAS.items():
        assert topics[topic]["schema"] == name
    # Log time is simulated time.
    times = [t for t, _ in topics["/energy"]["messages"]]
    assert times[0] == 0.0 and abs(times[-1] - 4.0) < 1e-9
    meta = metadata["chaindyn"]
    assert "[simulation]" in meta["scenario"] and meta["chaindyn_version"] == chaindyn.__version__
    assert meta["git_revision"]


def test_default_run_physics(default_log):
    _, out = default_log
    topics, _, _ = read_with_mcap(out)
    closure = [m["norm"] for _, m in topics["/closure_error"]["messages"]]
    assert max(closure) < 1e-6
    # After 1 s of hold (t ≥ 3 s): pose error below 1 mm and 0.1°; squeeze within 1 %.
    for t, m in topics["/tracking_error"]["messages"]:
        if t >= 3.0:
            assert m["position_norm"] < 1e-3 and m["angle_deg"] < 0.1
    for t, m in topics["/internal_wrench"]["messages"]:
        if t >= 2.0:
            f = np.array([m["force"][k] for k in "xyz"])
            fr = np.array([m["force_ref"][k] for k in "xyz"])
            assert np.linalg.norm(f - fr) < 0.01 * 20.0
            assert abs(np.linalg.norm(fr) - 20.0) < 1e-9
    z = [m["pose"]["position"]["z"] for _, m in topics["/object/pose"]["messages"]]
    assert abs(z[-1] - z[0] - 0.2) < 1e-3
    # The frames of every link of both arms, the tools and the object.
    frames = {tr["child_frame_id"] for tr in topics["/tf"]["messages"][0][1]["transforms"]}
    for f in ["arm1/panda_link0", "arm1/panda_link7", "arm1/panda_hand", "arm2/panda_leftfinger", "arm1/tool", "arm2/tool", "object"]:
        assert f in frames
    js = topics["/arm1/joint_states"]["messages"][0][1]
    assert js["name"][0] == "panda_joint1" and len(js["position"]) == len(js["velocity"]) == len(js["effort"]) == 7
    scene = topics["/scene"]["messages"][0][1]
    ids = {e["id"] for e in scene["entities"]}
    assert "object" in ids and "arm1/body0" in ids
    assert all(e["frame_locked"] for e in scene["entities"])


def test_read_log_matches_the_mcap_package(default_log):
    _, out = default_log
    topics, metadata, _ = read_with_mcap(out)
    log = chaindyn.read_log(out)
    assert set(log.topics) == set(topics)
    w = log["/internal_wrench"]
    assert w["force"].shape == (401, 3) and w["log_time"].shape == (401,)
    ref = np.array([[m["force"][k] for k in "xyz"] for _, m in topics["/internal_wrench"]["messages"]])
    np.testing.assert_array_equal(w["force"], ref)
    js = log["/arm2/joint_states"]
    assert js["position"].shape == (401, 7)
    # The string fields, as the mcap package reads them.
    names = [m["name"] for _, m in topics["/arm2/joint_states"]["messages"]]
    assert js["name"].dtype.kind == "U" and js["name"].tolist() == names
    frames = [m["frame_id"] for _, m in topics["/internal_wrench"]["messages"]]
    assert w["frame_id"].tolist() == frames and frames[0] == "world"
    tf = topics["/tf"]["messages"]
    parents = [next(x["parent_frame_id"] for x in m["transforms"] if x["child_frame_id"] == "arm1/tool") for _, m in tf]
    assert log["/tf"]["transforms.arm1/tool.parent_frame_id"].tolist() == parents
    assert log["/tf"]["transforms.object.rotation"].shape == (401, 4)
    assert log.schemas["/tf"] == "foxglove.FrameTransforms"
    assert log.metadata["chaindyn"] == metadata["chaindyn"]
    with pytest.raises(ValueError):
        chaindyn.read_log(out.parent / "missing.mcap")


def test_a_log_reads_like_a_mapping_of_topics(default_log):
    _, out = default_log
    topics, _, _ = read_with_mcap(out)
    log = chaindyn.read_log(out)
    assert log.topics == log.keys() == sorted(topics) == list(log)
    assert len(log) == len(topics) and "/tf" in log and "/nope" not in log
    for topic, t in topics.items():
        assert log.messages(topic) == len(t["messages"])
    with pytest.raises(KeyError, match=r"'/nope': the log has no such topic; it has /arm1/joint_states, "):
        log["/nope"]
    # A short repr: one line per topic with its message count, never the data.
    text = repr(log)
    assert text.splitlines()[0] == f"Log({len(topics)} topics)"
    assert "  /internal_wrench: 401 messages [c1, force, force_ref, frame_id, timestamp, torque, … (7 fields)]" in text
    assert "  /arm1/joint_states: 401 messages [effort, header.frame_id, header.stamp, name, position, velocity]" in text
    assert "  /scene: 1 message [" in text
    assert len(text) < 3000 and "e+00" not in text


CONTACT_PER_STEP = ["/tf", "/robot/joint_states", "/environment/joint_states", "/contact/force", "/contact/errors"]


@pytest.mark.parametrize("scenario", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_scenario(tmp_path, scenario):
    r, out = simulate(tmp_path, scenario, ["--quiet"])
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    topics, metadata, _ = read_with_mcap(out)
    assert metadata["chaindyn"]["scenario"] == scenario.read_text()
    log = chaindyn.read_log(out)
    if "/contact/force" in topics:
        check_contact(topics, log)
        return
    counts = {len(topics[t]["messages"]) for t in PER_STEP}
    assert len(counts) == 1 and counts.pop() > 10
    assert max(m["norm"] for _, m in topics["/closure_error"]["messages"]) < 1e-6
    eps, ref = log["/internal_wrench"]["force"], log["/internal_wrench"]["force_ref"]
    t = log["/internal_wrench"]["log_time"]
    last = t >= t[-1] - 0.2
    # Every example regulates its squeeze: within 1 % of 20 N (or the stepped value) at the end.
    assert np.all(np.linalg.norm(eps[last] - ref[last], axis=1) < 0.01 * np.linalg.norm(ref[last], axis=1))
    if scenario.stem == "load_shift":
        c1 = log["/internal_wrench"]["c1"]
        assert c1[0] == 0.5 and c1[-1] == 0.8
        # Arm 1 carries 80 % of the weight at the end: its vertical force on the box.
        f1z = log["/contact_wrench/arm1"]["force"][-1, 2]
        f2z = log["/contact_wrench/arm2"]["force"][-1, 2]
        assert abs(f1z / (f1z + f2z) - 0.8) < 1e-3
    if scenario.stem == "squeeze_step":
        p = log["/object/pose"]["pose.position"]
        assert np.max(np.linalg.norm(p - p[0], axis=1)) < 1e-4


def check_contact(topics, log):
    """The Panda-on-plate example: every channel, the pressing force held, the contact kept."""
    counts = {len(topics[t]["messages"]) for t in CONTACT_PER_STEP}
    assert len(counts) == 1 and counts.pop() > 10
    assert len(topics["/scene"]["messages"]) == 1
    assert topics["/contact/force"]["schema"] == "chaindyn.ContactForce"
    assert topics["/contact/errors"]["schema"] == "chaindyn.ContactErrors"
    frames = {tr["child_frame_id"] for tr in topics["/tf"]["messages"][0][1]["transforms"]}
    assert {"robot/panda_link4", "robot/tool", "environment/plate", "contact"} <= frames
    f2c, ref = log["/contact/force"]["f2c"], log["/contact/force"]["f2c_ref"]
    assert np.all(ref[:, 0] == 10.0)
    assert np.max(np.abs(f2c[:, 0] - 10.0)) < 0.1          # normal force within 0.1 N throughout
    assert not log["/contact/force"]["separated"].any()
    assert np.max(log["/contact/errors"]["drift"]) < 1e-9  # the tool stays on the surface
    # The tool circles the plate: its positions span the 10 cm diameter.
    p = log["/tf"]["transforms.robot/tool.translation"]
    assert 0.09 < np.ptp(p[:, 0]) < 0.11 and 0.09 < np.ptp(p[:, 1]) < 0.11


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda s: s.replace("log_rate = 100.0", "log_rate = 100.0\nspeed = 3"), "simulation.speed"),
        (lambda s: s.replace("duration = 4.0", 'duration = "long"'), "simulation.duration"),
        (lambda s: s.replace('model = "panda"', 'urdf = "missing.urdf"', 1), "arm[0].urdf"),
        (lambda s: s.replace("xyz = [0.0, -0.15, 0.0]", "xyz = [0.0, -1.5, 0.0]"), "cannot be closed"),
    ],
    ids=["unknown_key", "wrong_type", "bad_urdf", "cannot_close"],
)
def test_bad_scenarios_leave_no_log(tmp_path, edit, needle):
    default = subprocess.run([chaindyn_cmd(), "default-scenario"], capture_output=True, text=True, check=True).stdout
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(default))
    r, out = simulate(tmp_path, bad)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.toml" in lines[0] and needle in lines[0], r.stderr
    assert not out.exists() and not (tmp_path / "run.mcap.partial").exists()


def test_output_paths_are_checked_before_the_run(tmp_path):
    scenario = tmp_path / "same.toml"
    text = subprocess.run([chaindyn_cmd(), "default-scenario"], capture_output=True, text=True, check=True).stdout
    scenario.write_text(text)
    (tmp_path / "d1").mkdir()
    for out, needle in [(scenario, "input"), (tmp_path / "d1", "directory"), (str(tmp_path / "run.mcap") + "/", "directory"), ("/dev/null", "character device")]:
        r = subprocess.run([chaindyn_cmd(), "simulate", str(scenario), "--out", str(out)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 1 and r.stdout == ""
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], r.stderr
    assert scenario.read_text() == text
    assert not (tmp_path / "d1.partial").exists() and not (tmp_path / "run.mcap").exists()
    import stat

    assert stat.S_ISCHR(Path("/dev/null").stat().st_mode)


def test_special_scenario_files_are_refused(tmp_path):
    r = subprocess.run([chaindyn_cmd(), "simulate", "/dev/zero", "--out", str(tmp_path / "run.mcap")], capture_output=True, text=True, timeout=10)
    assert r.returncode == 1 and "/dev/zero" in r.stderr and "character device" in r.stderr
    r = subprocess.run([chaindyn_cmd(), "simulate", str(tmp_path), "--out", str(tmp_path / "run.mcap")], capture_output=True, text=True, timeout=10)
    assert r.returncode == 1 and "directory" in r.stderr
    assert not (tmp_path / "run.mcap").exists()


def test_topics_use_the_arm_names(tmp_path):
    text = subprocess.run([chaindyn_cmd(), "default-scenario"], capture_output=True, text=True, check=True).stdout
    named = tmp_path / "named.toml"
    named.write_text(text.replace('name = "arm1"', 'name = "left"', 1).replace('name = "arm2"', 'name = "right"', 1).replace("duration = 4.0", "duration = 0.1"))
    r, out = simulate(tmp_path, named, ["--quiet"])
    assert r.returncode == 0, r.stderr
    topics, _, _ = read_with_mcap(out)
    assert {"/left/joint_states", "/right/joint_states", "/contact_wrench/left", "/contact_wrench/right"} <= set(topics)
    assert not {"/arm1/joint_states", "/contact_wrench/arm2"} & set(topics)
    assert len(topics["/left/joint_states"]["messages"]) == 11   # ten steps and the final state
