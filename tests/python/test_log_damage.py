"""`chaindyn.read_log` on hostile MCAP files, each read in a child process under an address-space
cap and a time limit: compression bombs (chunks that pass every CRC but decompress to far more
than the file) stop at the per-chunk cap or at the file's reading budget with `recovered` set,
a sparse 4 GiB file of zeros after the magic ends at once at byte 8, and a flipped chunk
opcode in a finished log is damage, not the end of a complete file."""

import resource
import struct
import subprocess
import sys
import textwrap
import zlib

import pytest

import chaindyn

zstandard = pytest.importorskip("zstandard")

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="address-space limits")

MAGIC = b"\x89MCAP0\r\n"


def record(op, body):
    return bytes([op]) + struct.pack("<Q", len(body)) + body


def string(s):
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def chunk(inner):
    data = zstandard.ZstdCompressor(level=3).compress(inner)
    head = struct.pack("<QQQI", 0, 0, len(inner), zlib.crc32(inner)) + string("zstd") + struct.pack("<Q", len(data))
    return record(0x06, head + data)


def bomb(chunks, mib):
    """A log of ``chunks`` chunks, each ``mib`` MiB of one message repeated, without a summary."""
    schema = record(0x03, struct.pack("<H", 1) + string("t") + string("jsonschema") + struct.pack("<I", 2) + b"{}")
    channel = record(0x04, struct.pack("<HH", 1, 1) + string("/bomb") + string("json") + struct.pack("<I", 0))
    msg = record(0x05, struct.pack("<HIQQ", 1, 0, 10**6, 10**6) + b'{"x":1.0}')
    body = chunk(msg * ((mib << 20) // len(msg)))
    return MAGIC + record(0x01, string("") + string("test")) + chunk(schema + channel) + body * chunks


def read_capped(path, limit=3 << 30, timeout=60):
    """``chaindyn.read_log(path)`` in a child process with at most ``limit`` bytes of address
    space; its exit status and output (the row count and ``recovered``)."""
    code = textwrap.dedent(
        f"""
        import chaindyn
        log = chaindyn.read_log({str(path)!r})
        print(sum(log.messages(t) for t in log.topics))
        print(log.recovered)
        """
    )

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, preexec_fn=cap)


@pytest.mark.parametrize("chunks, mib, needle", [(20, 60, "more than the 33554432"), (10, 24, "budget")])
def test_a_compression_bomb_stops_with_recovered_set_in_little_memory(tmp_path, chunks, mib, needle):
    path = tmp_path / "bomb.mcap"
    path.write_bytes(bomb(chunks, mib))
    assert path.stat().st_size < 1 << 20
    r = read_capped(path)
    assert r.returncode == 0, r.stderr
    rows, recovered = r.stdout.splitlines()
    assert rows == "0" and needle in recovered, r.stdout


def test_a_sparse_file_ends_at_byte_8(tmp_path):
    path = tmp_path / "sparse.mcap"
    with open(path, "wb") as f:
        f.write(MAGIC)
        f.truncate(4 << 30)
    r = read_capped(path, limit=1 << 30, timeout=20)
    assert r.returncode == 0, r.stderr
    rows, recovered = r.stdout.splitlines()
    assert rows == "0" and "byte 8" in recovered, r.stdout


def test_a_chunk_opcode_flipped_to_a_footer_is_damage(tmp_path):
    good = tmp_path / "good.mcap"
    from chaindyn.cli import run

    assert run(["simulate", "--out", str(good), "--quiet"]) == 0
    data = bytearray(good.read_bytes())
    # The records' starts: the 9th chunk of the default run's 17.
    starts, i = [], len(MAGIC)
    while data[i] != 0x02:
        if data[i] == 0x06:
            starts.append(i)
        i += 9 + struct.unpack_from("<Q", data, i + 1)[0]
    assert len(starts) == 17
    data[starts[8]] = 0x02
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    whole, log = chaindyn.read_log(good), chaindyn.read_log(bad)
    assert whole.recovered is None and log.recovered is not None
    n = log.messages("/tf")
    assert 0 < n < whole.messages("/tf")
    assert (log["/tf"]["log_time"] == whole["/tf"]["log_time"][:n]).all()
