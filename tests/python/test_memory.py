"""Allocation failures on the Python boundary raise MemoryError.

Each test runs in a fresh interpreter whose address space is capped (``RLIMIT_AS``) a little
above what it already uses, so that an allocation sized by the caller's input fails for real.
A failure must be a MemoryError naming what could not be allocated, after which the
interpreter carries on; an abort (``memory allocation of ... failed``), a hang or pyo3's
PanicException fails the test without taking pytest down with it.

"What it already uses" is the child's own ``VmSize`` after its imports, so the caps do not depend
on the size of the extension or of anything else it maps. The child's C allocator is told
(``MALLOC_*``, see ``ALLOCATOR``) to keep one arena and to map every large block on its own, so
that this figure is not inflated by address space the allocator has reserved or kept but not
used: a thread's arena reserves 64 MiB, and a raised mmap threshold lets freed blocks be reused
in place; either let an allocation meant to fail succeed within the reserve.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

# The child's glibc malloc: one arena for every thread (no 64 MiB reserve per thread), blocks of
# 64 KiB or more mapped and unmapped on their own (a fixed threshold: glibc no longer raises it
# after a free), no padding of the heap, which is trimmed once 128 KiB at its top are free.
ALLOCATOR = {
    "MALLOC_ARENA_MAX": "1",
    "MALLOC_MMAP_THRESHOLD_": str(64 << 10),
    "MALLOC_TRIM_THRESHOLD_": str(128 << 10),
    "MALLOC_TOP_PAD_": "0",
}

# Run first in every child: `cap(headroom)` limits the address space to what the interpreter
# uses now plus `headroom` bytes; `show` prints how a call ended.
PRELUDE = """
import resource
import numpy as np
import chaindyn
import twopandas

def reserved():
    # Anonymous address space mapped without access (an arena's or a stack's reserve, a guard
    # page): counted by RLIMIT_AS, usable later without raising VmSize.
    total = 0
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.split()
            if parts[1] == "---p" and len(parts) < 6:
                lo, hi = (int(x, 16) for x in parts[0].split("-"))
                total += hi - lo
    return total

def address_space():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmSize in /proc/self/status")

def cap(headroom):
    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    resource.setrlimit(resource.RLIMIT_AS, (address_space() + int(headroom), hard))

def show(label, f):
    try:
        f()
        print(label, "ran", sep="|")
    except MemoryError as e:
        print(label, "MemoryError", str(e), sep="|")

CHANNELS = ["t", "q", "qd", "tau", "object_pose", "object_twist", "eps", "eps_ref", "f1", "f2", "y",
            "c1", "closure_error", "energy", "pose_error", "saturated", "limits", "force_policy",
            "grasp_margin", "grasp_binding", "grasp_normal", "grasp_cop", "grasp_slip_distance", "grasp_slip_angle",
            "grasp_relative_twist", "grasp_contact_mode"]

def row_bytes(record):
    return sum(getattr(record, c).nbytes for c in CHANNELS) / len(record)

MiB = 1 << 20
"""


def run_capped(code, timeout=60):
    """Run PRELUDE + `code` in a fresh interpreter; returns {label: rest} of its `show` lines
    (and any other `label|rest` line). Fails on a crash, a hang or an uncaught exception."""
    script = "import sys\nsys.path.insert(0, %r)\n" % str(HERE) + PRELUDE + textwrap.dedent(code)
    try:
        env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_") and k != "GLIBC_TUNABLES"}
        p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout,
                           env={**env, **ALLOCATOR})
    except subprocess.TimeoutExpired:
        pytest.fail(f"the interpreter hung (> {timeout} s)")
    assert p.returncode == 0, f"the interpreter died (exit {p.returncode}):\n{p.stdout}\n{p.stderr}"
    got = {}
    for line in p.stdout.splitlines():
        label, _, rest = line.partition("|")
        got[label] = rest
    return got


def test_batches_too_large_for_memory_raise_memory_error():
    got = run_capped("""
        arm = twopandas.panda(-0.75, np.pi / 2)
        dual = twopandas.system()
        q0 = twopandas.q0()
        sim = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0))
        # Every path once before the cap (the thread pool and its stacks exist from here on).
        z7 = np.zeros((4, 7))
        arm.rnea_batch(z7, z7, z7)
        arm.mass_matrix_batch(z7)
        dual.forward_dynamics_batch(np.stack([q0] * 4), np.zeros((4, 14)), np.zeros((4, 14)))
        cap(300 * MiB)
        huge = np.broadcast_to(np.zeros(7), (10**11, 7))   # 5.6 TB as a copy, nothing as a view
        show("rnea huge", lambda: arm.rnea_batch(huge, huge, huge))
        show("mass huge", lambda: arm.mass_matrix_batch(np.broadcast_to(np.zeros(7), (7 * 10**7, 7))))
        # The input (112 MB, and its copy) fits; the (B, 7, 7) output (784 MB) does not.
        show("mass output", lambda: arm.mass_matrix_batch(np.zeros((2 * 10**6, 7))))
        # The copies of the three inputs (200 MB) fit; the five outputs (180 MB more) do not.
        b = 6 * 10**5
        qb, zb = np.broadcast_to(q0, (b, 14)), np.broadcast_to(np.zeros(14), (b, 14))
        show("dual output", lambda: dual.forward_dynamics_batch(qb, zb, zb))
        hq, hz = np.broadcast_to(q0, (10**11, 14)), np.broadcast_to(np.zeros(14), (10**11, 14))
        show("dual huge", lambda: dual.forward_dynamics_batch(hq, hz, hz))
        show("run_batch huge", lambda: sim.run_batch(hq, 0.01))
        show("run_batch huge qd0", lambda: sim.run_batch(hq, 0.01, qd0=hz))
        # The interpreter carries on, under the same cap.
        tau = arm.rnea_batch(z7, z7, z7)
        D = arm.mass_matrix_batch(np.zeros((3, 7)))
        print("after", tau.shape, D.shape, float(np.abs(D[0] - arm.mass_matrix(np.zeros(7))).max()), sep="|")
    """)
    for label in ["rnea huge", "mass huge", "mass output", "dual output", "dual huge", "run_batch huge", "run_batch huge qd0"]:
        assert got[label].startswith("MemoryError|"), (label, got.get(label))
        assert "cannot allocate" in got[label] and "bytes)" in got[label], (label, got[label])
    assert got["rnea huge"] == "MemoryError|q: cannot allocate a copy of the (100000000000, 7) input (5.6e12 bytes)"
    assert got["mass huge"].startswith("MemoryError|q: cannot allocate a copy"), got["mass huge"]
    assert got["mass output"] == "MemoryError|mass_matrix: cannot allocate the output of 2000000 rows (7.8e8 bytes)"
    assert "cannot allocate the output of 600000 rows" in got["dual output"], got["dual output"]
    assert got["run_batch huge"].startswith("MemoryError|q0: cannot allocate a copy"), got["run_batch huge"]
    assert got["after"] == "(4, 7)|(3, 7, 7)|0.0", got["after"]


def test_a_record_that_numpy_cannot_copy_raises_memory_error():
    # The core reserves the record (R bytes) before the run; converting it into numpy arrays
    # needs about R more, which the cap (1.5 R above the interpreter's use) does not leave.
    got = run_capped("""
        q0 = twopandas.q0()
        sim = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0))
        row = row_bytes(sim.run(0.01))
        steps = 60000
        cap(1.5 * row * steps)
        show("run", lambda: sim.run(steps * 1e-3))
        print("time", round(sim.time, 6), sep="|")
        # The interpreter carries on: a short simulation runs and returns its record.
        other = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0))
        print("after", len(other.run(0.01)), sep="|")
    """)
    assert got["run"].startswith("MemoryError|SimulationRecord: cannot allocate channel '"), got["run"]
    assert "bytes)" in got["run"], got["run"]
    assert got["time"] == "60.01", got["time"]
    assert got["after"] == "11", got["after"]


def test_stacking_batch_records_that_do_not_fit_raises_memory_error():
    # Two runs of K rows: their records (2 R) are held, stacking them needs 2 R more. The cap
    # leaves 3 R above the child's address space once its worker threads exist; it only means
    # what it says if the address space reserved but unused then (where the records could be
    # allocated without raising VmSize) is small beside R, which the child measures.
    got = run_capped("""
        q0 = twopandas.q0()
        sim = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0))
        row = row_bytes(chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=q0)).run(0.01))
        sim.run_batch(np.stack([q0, q0]), 0.01, threads=2)
        steps = 30000
        print("sizes", int(2 * row * steps), reserved(), sep="|")
        cap(1.5 * 2 * row * steps)
        show("run_batch", lambda: sim.run_batch(np.stack([q0, q0]), steps * 1e-3, threads=2))
        print("after", sim.run_batch(np.stack([q0, q0]), 0.01, threads=2)["q"].shape, sep="|")
    """)
    records, spare = (int(x) for x in got["sizes"].split("|"))
    assert records > 20 * spare, (records, spare)
    assert got["run_batch"].startswith("MemoryError|run_batch: cannot allocate channel '"), got["run_batch"]
    assert got["after"] == "(2, 11, 14)", got["after"]


def test_state_bytes_claiming_huge_lengths_are_refused_under_a_memory_cap():
    # The core's state bytes of an arm, a simulation, both records and a contact simulation, with
    # a count claimed far beyond the bytes that follow it (2**40 joints, a 2**50-byte name, 2**36
    # record rows, 2**36 entries of a contact simulation's state vector and record): each refused
    # as damaged bytes (a ValueError) without allocating what it claims; the interpreter
    # carries on, and the real states still load under the cap.
    got = run_capped("""
        def varint(v):
            out = bytearray()
            while v >= 0x80:
                out.append((v & 0x7F) | 0x80)
                v >>= 7
            out.append(v)
            return bytes(out)

        def try_(label, f):
            try:
                f()
                print(label, "ran", sep="|")
            except (ValueError, MemoryError) as e:
                print(label, type(e).__name__, str(e), sep="|")

        sim = chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=twopandas.q0()))
        rec = sim.run(0.004)
        f, (state, start, c1) = sim.__reduce__()
        arm = twopandas.panda(0.75, 0.0)
        fa, (arm_state,) = arm.__reduce__()
        t = np.ascontiguousarray(rec.t)
        # The record's sizes (14 joints, 2 arms, 6 internal-wrench entries), then its rows.
        marker = bytes([14, 2, 6, len(rec)]) + t[:2].tobytes()
        at = state.rfind(marker)
        assert at > 0
        rows = state[:at + 3] + varint(2**36) + state[at + 4:]
        # The records' own states (a record with its summary): the rows of the time claimed.
        fr, (rec_state,) = rec.__reduce__()
        at = rec_state.find(marker)
        assert at == 8
        rec_rows = rec_state[:at + 3] + varint(2**36) + rec_state[at + 4:]
        from test_contact_sim import task
        csim = task("fixed")
        crec = csim.run(0.004)
        fcr, (crec_state,) = crec.__reduce__()
        n, (nqe, nve) = crec.q.shape[1], (crec.env_q.shape[1], crec.env_v.shape[1])
        ct = np.ascontiguousarray(crec.t)
        cmarker = bytes([n, nqe, nve, crec.d, len(crec)]) + ct[:2].tobytes()
        at = crec_state.find(cmarker)
        assert at == 8
        crec_rows = crec_state[:at + 4] + varint(2**36) + crec_state[at + 5:]
        fc, (cstate,) = csim.__reduce__()
        ck = len(crec)
        cat = cstate.rfind(bytes([7, 0, 0, crec.d, ck]) + ct[:2].tobytes())
        assert cat > 0
        crows = cstate[:cat + 4] + varint(2**36) + cstate[cat + 5:]
        n_x = len(csim.state)
        xat = cstate.rfind(bytes([n_x]) + np.ascontiguousarray(csim.state)[:2].tobytes(), 0, cat)
        assert xat > 0
        cx = cstate[:xat] + varint(2**36) + cstate[xat + 1:]
        cap(200 * MiB)
        try_("joints", lambda: fa(arm_state[:8] + varint(2**40) + b"x" * 64))
        try_("name", lambda: fa(arm_state[:8] + varint(1) + varint(2**50) + b"abc"))
        try_("rows", lambda: f(rows, start, c1))
        try_("record rows", lambda: fr(rec_rows))
        try_("contact record rows", lambda: fcr(crec_rows))
        try_("contact rows", lambda: fc(crows))
        try_("contact x", lambda: fc(cx))
        try_("real contact simulation", lambda: fc(cstate))
        try_("real arm", lambda: fa(arm_state))
        try_("real simulation", lambda: f(state, start, c1))
        try_("real record", lambda: fr(rec_state))
        try_("real contact record", lambda: fcr(crec_state))
        print("after", len(chaindyn.Simulation(twopandas.system(), chaindyn.DecoupledController(twopandas.system(), q0=twopandas.q0())).run(0.002)), sep="|")
    """, timeout=120)
    for label, name in (("joints", "Arm"), ("name", "Arm"), ("rows", "Simulation"), ("record rows", "SimulationRecord"), ("contact record rows", "ContactRecord"), ("contact rows", "ContactSimulation"), ("contact x", "ContactSimulation")):
        assert got[label].startswith(f"ValueError|{name}: cannot unpickle: ") and "cannot decode the payload" in got[label], (label, got[label])
    assert got["real arm"] == got["real simulation"] == got["real record"] == got["real contact record"] == got["real contact simulation"] == "ran", got
    assert got["after"] == "3", got["after"]
