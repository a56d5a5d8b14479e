"""Logs that survive every ending, read back with the `mcap` package and `chaindyn.read_log`:
SIGTERM finishes the log, SIGKILL leaves a `.partial` that `read_log` reads up to its last
complete chunk (within 1 s of simulated time of the stop) and `chaindyn recover` turns into a
finished, indexed file; the run's memory does not grow with its duration."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

import chaindyn

PER_STEP = ["/tf", "/arm1/joint_states", "/object/pose", "/internal_wrench", "/energy", "/tracking_error"]

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def chaindyn_cmd():
    exe = shutil.which("chaindyn", path=str(Path(sys.executable).parent))
    assert exe, "pip install . puts a `chaindyn` command beside the interpreter"
    return exe


def default_scenario():
    return subprocess.run([chaindyn_cmd(), "default-scenario"], capture_output=True, text=True, check=True).stdout


def long_run(tmp_path):
    scenario = tmp_path / "long.toml"
    scenario.write_text(default_scenario().replace("duration = 4.0", "duration = 600.0"))
    out = tmp_path / "run.mcap"
    env = dict(os.environ, CHAINDYN_PROGRESS_LINES="1")
    p = subprocess.Popen([chaindyn_cmd(), "simulate", str(scenario), "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    return p, out


def progress(line):
    line = line.strip()
    if line.startswith("t = ") and line.endswith(" s"):
        return float(line[4:-2])
    return None


def wait_until(p, t):
    start = time.monotonic()
    for line in p.stderr:
        now = progress(line)
        if now is not None and now >= t:
            return now
        assert time.monotonic() - start < 120, "the run is too slow"
    raise AssertionError("the run ended early: " + p.stderr.read())


def mcap_messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        msgs = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages()]
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        summary = reader.get_summary()
    return msgs, meta, summary


def test_sigterm_finishes_the_log(tmp_path):
    p, out = long_run(tmp_path)
    t = wait_until(p, 1.0)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted at t =" in err
    assert out.exists() and not (tmp_path / "run.mcap.partial").exists()
    msgs, meta, summary = mcap_messages(out)
    assert summary is not None and summary.statistics.message_count == len(msgs)
    assert "[simulation]" in meta["chaindyn"]["scenario"]
    log = chaindyn.read_log(out)
    assert log.recovered is None
    counts = {len(log[topic]["log_time"]) for topic in PER_STEP}
    assert len(counts) == 1
    assert log["/energy"]["log_time"][-1] >= t - 0.011


def test_sigkill_partial_is_read_and_recovered(tmp_path):
    p, out = long_run(tmp_path)
    seen = wait_until(p, 3.0)
    p.send_signal(signal.SIGSTOP)
    time.sleep(0.2)
    p.send_signal(signal.SIGKILL)
    _, err = p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    # The last progress line printed before the stop (the one waited for, or a later one).
    last = max([seen] + [t for t in map(progress, err.splitlines()) if t is not None])
    partial = tmp_path / "run.mcap.partial"
    assert partial.exists() and not out.exists()

    log = chaindyn.read_log(partial)
    assert log.recovered, "an unfinished log says it was recovered"
    end = log["/tf"]["log_time"][-1]
    assert end >= last - 1.0, (end, last)
    assert {len(log[topic]["log_time"]) for topic in PER_STEP} == {len(log["/tf"]["log_time"])}
    assert "[simulation]" in log.metadata["chaindyn"]["scenario"]

    r = subprocess.run([chaindyn_cmd(), "recover", str(partial)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "recovered" in r.stdout and str(out) in r.stdout
    msgs, meta, summary = mcap_messages(out)
    assert summary is not None and summary.statistics.message_count == len(msgs)
    assert meta["chaindyn"] == log.metadata["chaindyn"]
    assert sum(len(f["log_time"]) for f in log.channels.values()) == len(msgs)
    times = [t for topic, t, _ in msgs if topic == "/tf"]
    assert times[-1] * 1e-9 == pytest.approx(end, abs=1e-9)
    fixed = chaindyn.read_log(out)
    assert fixed.recovered is None and fixed.topics == log.topics


def test_recover_names_a_bad_input(tmp_path):
    junk = tmp_path / "junk.mcap.partial"
    junk.write_bytes(b"\x00" * 64)
    r = subprocess.run([chaindyn_cmd(), "recover", str(junk)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert len(r.stderr.strip().splitlines()) == 1 and "junk.mcap.partial" in r.stderr
    with pytest.raises(ValueError, match="not an MCAP file"):
        chaindyn.read_log(junk)


PEAK = """
import resource, subprocess, sys
subprocess.run(sys.argv[1:], check=True)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def peak_kb(tmp_path, duration):
    scenario = tmp_path / f"d{duration}.toml"
    scenario.write_text(default_scenario().replace("duration = 4.0", f"duration = {duration:.1f}").replace("dt = 0.001", "dt = 0.01"))
    out = tmp_path / f"d{duration}.mcap"
    r = subprocess.run([sys.executable, "-c", PEAK, chaindyn_cmd(), "simulate", str(scenario), "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=300, check=True)
    return int(r.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ru_maxrss in kB")
def test_memory_does_not_grow_with_the_duration(tmp_path):
    # 20,000 rows (200 s at 100 Hz) would be about 15 MB as a record.
    short = peak_kb(tmp_path, 20.0)
    long = peak_kb(tmp_path, 200.0)
    assert long < short + 6 * 1024, (short, long)
