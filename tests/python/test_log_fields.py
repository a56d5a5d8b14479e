"""`chaindyn.read_log` returns every field of every channel, strings included, and the tables
of log fields in docs/logs.md say exactly which: a two-arm log with patch grasps and a contact
log are compared with the tables both ways (every topic and field read is in the table, every
one in the table is read). The string fields come back with their values, per channel kind; a
log of hostile strings (one huge string among short ones) is read in bounded memory."""

from __future__ import annotations

import itertools
import json
import re
import resource
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import chaindyn
from chaindyn.cli import run

ROOT = Path(__file__).resolve().parents[2]


def short(scenario: Path, tmp: Path, seconds: float) -> Path:
    text = scenario.read_text()
    text, n = re.subn(r"(?m)^duration = [0-9.]+", f"duration = {seconds}", text, count=1)
    assert n == 1
    path = tmp / scenario.name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("logs")
    out = {}
    for kind, name in (("two-arm", "lift_patch.toml"), ("contact", "plate_circle.toml")):
        log = tmp / f"{kind}.mcap"
        assert run(["simulate", str(short(ROOT / "examples" / name, tmp, 0.2)), "--out", str(log), "--quiet"]) == 0
        out[kind] = chaindyn.read_log(log)
    return out


# --- the tables of docs/logs.md ------------------------------------------------------------

def expand(pattern: str) -> list[str]:
    """`a.{b,c}` → `a.b`, `a.c` (every brace group)."""
    parts = re.split(r"(\{[^}]*\})", pattern)
    choices = [p[1:-1].split(",") if p.startswith("{") else [p] for p in parts]
    return ["".join(c).replace(" ", "") for c in itertools.product(*choices)]


def regex(pattern: str) -> re.Pattern[str]:
    out = re.escape(pattern)
    out = out.replace(re.escape("<i>"), r"\d+")
    for name in ("<frame>", "<id>"):
        out = out.replace(re.escape(name), r"[^.]+")
    return re.compile(out + r"\Z")


def logs_doc_tables() -> list[dict[str, tuple[str, list[str]]]]:
    """The tables of the `## Topics` section of docs/logs.md: per topic, its schema and field
    patterns."""
    text = (ROOT / "docs" / "logs.md").read_text()
    section = text[text.index("\n## Topics\n") :]
    section = section[: section.index("\n## ", 1)]
    tables, rows = [], None
    for line in section.splitlines():
        if line.startswith("| topic | schema | fields |"):
            rows = {}
            tables.append(rows)
        elif line.startswith("| `") and rows is not None:
            cells = [c.strip() for c in line.strip("|").split("|")]
            topics = re.findall(r"`([^`]+)`", cells[0])
            (schema,) = re.findall(r"`([^`]+)`", cells[1])
            fields = [f for item in re.findall(r"`([^`]+)`", cells[2]) for f in expand(item)]
            for t in topics:
                rows[t] = (schema, fields)
        elif not line.startswith("|"):
            rows = None if line.strip() else rows
    return tables


def test_the_logs_doc_tables_and_the_reader_agree(logs):
    tables = logs_doc_tables()
    assert len(tables) == 2, "a table for two-arm runs and one for contact runs"
    for (kind, log), table in zip(logs.items(), tables):
        assert "/grasp/arm1" in log or kind == "contact"
        assert set(log.topics) == set(table), (kind, set(log.topics) ^ set(table))
        for topic, (schema, patterns) in table.items():
            assert log.schemas[topic] == schema, (kind, topic)
            fields = set(log[topic]) - {"log_time"}
            compiled = [(p, regex(p)) for p in patterns]
            unlisted = [f for f in fields if not any(r.match(f) for _, r in compiled)]
            unread = [p for p, r in compiled if not any(r.match(f) for f in fields)]
            assert not unlisted, f"{kind} {topic}: fields read but not in docs/logs.md: {unlisted}"
            assert not unread, f"{kind} {topic}: fields in docs/logs.md but not read: {unread}"
            assert "log_time" in log[topic]


# --- the string fields' values -------------------------------------------------------------

def strings(a) -> bool:
    return isinstance(a, np.ndarray) and a.dtype.kind == "U"


def test_joint_states_and_limits_carry_the_joint_names(logs):
    for kind, log in logs.items():
        chains = json.loads(log.metadata["chaindyn"]["chains"])
        all_names = []
        for chain, meta in chains.items():
            names = meta["joints"]["name"]
            js = log[f"/{chain}/joint_states"]
            k = log.messages(f"/{chain}/joint_states")
            assert strings(js["name"]) and js["name"].shape == (k, len(names)), (kind, chain, js["name"].dtype)
            assert (js["name"] == np.array(names)).all(), (kind, chain)
            assert js["position"].shape == js["name"].shape
            assert strings(js["header.frame_id"]) and js["header.frame_id"].shape == (k,) and (js["header.frame_id"] == "").all()
            if kind == "contact" and chain == "environment":
                continue
            all_names += [f"{chain}/{n}" for n in names]
        limits = log["/limits"]["name"]
        assert strings(limits) and (limits == np.array(all_names)).all(), (kind, limits[0], all_names)
    assert list(logs["two-arm"]["/arm1/joint_states"]["name"][0]) == [f"panda_joint{i}" for i in range(1, 8)]
    assert list(logs["contact"]["/environment/joint_states"]["name"][-1]) == ["plate_lift", "plate_roll", "plate_pitch"]


def test_grasp_channels_carry_contact_binding_and_frame(logs):
    log = logs["two-arm"]
    for arm in ("arm1", "arm2"):
        g = log[f"/grasp/{arm}"]
        k = log.messages(f"/grasp/{arm}")
        for key in ("binding", "contact", "frame_id"):
            assert strings(g[key]) and g[key].shape == (k,), (arm, key, g[key].dtype, g[key].shape)
        assert (g["contact"] == "patch").all()
        assert (g["frame_id"] == f"{arm}/tool").all()
        # The binding's name is the code's, row by row (lift_patch tilts from the first row).
        names = np.array(chaindyn.GRASP_BINDINGS)[g["binding_code"].astype(int)]
        assert (g["binding"] == names).all()
        assert (g["binding"] == "tilt").all() and (g["margin"] < 0).all()


def test_frames_of_poses_wrenches_and_transforms(logs):
    log = logs["two-arm"]
    for topic in ("/object/pose", "/object/twist", "/internal_wrench", "/contact_wrench/arm1", "/contact_wrench/arm2"):
        f = log[topic]["frame_id"]
        assert strings(f) and f.shape == (log.messages(topic),) and (f == "world").all(), topic
    for kind, lg in logs.items():
        tf = lg["/tf"]
        frames = sorted(k[len("transforms.") : -len(".child_frame_id")] for k in tf if k.endswith(".child_frame_id"))
        assert len(frames) > 10 and ("object" in frames or kind == "contact")
        for frame in frames:
            assert (tf[f"transforms.{frame}.child_frame_id"] == frame).all()
            assert (tf[f"transforms.{frame}.parent_frame_id"] == "world").all()
            assert tf[f"transforms.{frame}.translation"].shape == (lg.messages("/tf"), 3)
        scene = lg["/scene"]
        ids = [k[len("entities.") : -len(".id")] for k in scene if k.startswith("entities.") and k.endswith(".id")]
        assert ids and all(scene[f"entities.{i}.id"].tolist() == [i] for i in ids)
    c = logs["contact"]["/contact/force"]["frame_id"]
    assert strings(c) and (c == "world").all()


# --- hostile strings ------------------------------------------------------------------------

MAGIC = b"\x89MCAP0\r\n"


def record(op: int, body: bytes) -> bytes:
    return bytes([op]) + struct.pack("<Q", len(body)) + body


def string(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def uncompressed_chunk(inner: bytes) -> bytes:
    import zlib

    head = struct.pack("<QQQI", 0, 0, len(inner), zlib.crc32(inner)) + string("") + struct.pack("<Q", len(inner))
    return record(0x06, head + inner)


def log_of(messages: list[bytes]) -> bytes:
    """An unfinished log (no summary) of one topic `/s` and one uncompressed chunk of messages."""
    schema = record(0x03, struct.pack("<H", 1) + string("t") + string("jsonschema") + struct.pack("<I", 2) + b"{}")
    channel = record(0x04, struct.pack("<HH", 1, 1) + string("/s") + string("json") + struct.pack("<I", 0))
    body = b"".join(record(0x05, struct.pack("<HIQQ", 1, k, 10**6 * k, 10**6 * k) + m) for k, m in enumerate(messages))
    return MAGIC + record(0x01, string("") + string("test")) + uncompressed_chunk(schema + channel + body)


def read_capped(path: Path, code: str, limit: int = 2 << 30, timeout: int = 120) -> subprocess.CompletedProcess[str]:
    program = f"import chaindyn, numpy as np\nlog = chaindyn.read_log({str(path)!r})\n" + textwrap.dedent(code)

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=timeout, preexec_fn=cap)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="address-space limits")
def test_a_huge_string_among_short_ones_reads_in_bounded_memory(tmp_path):
    # 24 MiB of text in one message and 20000 empty strings: a fixed-width array would need
    # 20001 × 24 Mi characters × 4 bytes (about 2 PB); the field comes back as an object array.
    huge = "é" + "a" * (24 << 20)
    msgs = [json.dumps({"s": huge, "l": [huge[:1000], "", "x"]}).encode()]
    msgs += [json.dumps({"s": "", "l": ["", str(k), "x"]}).encode() for k in range(20000)]
    path = tmp_path / "huge.mcap"
    path.write_bytes(log_of(msgs))
    r = read_capped(path, """
        s, l = log["/s"]["s"], log["/s"]["l"]
        print(s.dtype, s.shape, len(s[0]), s[0][:2], set(s[1:].tolist()))
        print(l.dtype, l.shape, len(l[0, 0]), l[7, 1], l[7, 2])
        print(log.recovered is not None)
        """)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    assert lines[0] == f"object (20001,) {len(huge)} éa {{''}}", lines
    assert lines[1] == f"object (20001, 3) 1000 6 x", lines
    assert lines[2] == "True"  # no summary: read up to the end of its one chunk


def test_strings_of_similar_lengths_are_fixed_width_and_kinds_do_not_mix(tmp_path):
    msgs = [json.dumps({"s": "ab" * (k % 3 + 1), "n": ["x", "yy"], "v": 1.0 if k % 2 else "one", "w": k}).encode() for k in range(50)]
    path = tmp_path / "small.mcap"
    path.write_bytes(log_of(msgs))
    log = chaindyn.read_log(path)
    s, n = log["/s"]["s"], log["/s"]["n"]
    assert s.dtype == np.dtype("<U6") and s.tolist() == ["ab" * (k % 3 + 1) for k in range(50)]
    assert n.dtype == np.dtype("<U2") and n.shape == (50, 2) and (n == ["x", "yy"]).all()
    # A field keeps the kind of its first message (a string here) and skips the others.
    assert log["/s"]["v"].dtype.kind == "U" and log["/s"]["v"].tolist() == ["one"] * 25
    assert log["/s"]["w"].dtype == np.float64 and log["/s"]["w"].tolist() == list(range(50))


def test_a_string_ending_in_nul_keeps_it(tmp_path):
    # numpy's fixed-width strings drop trailing NULs: such a field is an object array instead.
    msgs = [json.dumps({"s": "a\u0000" if k == 3 else "b", "t": "c"}).encode() for k in range(5)]
    path = tmp_path / "nul.mcap"
    path.write_bytes(log_of(msgs))
    log = chaindyn.read_log(path)
    s = log["/s"]["s"]
    assert s.dtype == object and s.tolist() == ["b", "b", "b", "a\x00", "b"]
    assert log["/s"]["t"].dtype == np.dtype("<U1")
