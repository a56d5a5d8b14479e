"""Grasps held by friction from Python: ``GraspContact`` and its rows against a brute-force
membership test (a linear program over the friction pyramids at the patch corners, with
scipy), the per-row grasp margins of a lift with patch grasps against a numpy check of the
cone from the recorded tool wrenches and object pose, the first slip in the record, the
summary and ``SlipError`` (``on_slip="stop"``), the same through ``chaindyn simulate``
(exit 1, a valid log), and bad contact specs refused."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import chaindyn
import chaindyn.cli
import twopandas

scipy_optimize = pytest.importorskip("scipy.optimize")

ROOT = Path(__file__).resolve().parents[2]
SEED = 20261221
SIZE = (0.04, 0.04)
MU = 0.5


# --- the brute-force cone -------------------------------------------------------------------


def generators(size, mu):
    """(6, 16): at each corner (±X, ±Y, 0) of the patch, the four edges (±μ, ±μ, 1) of its
    linearised friction pyramid, as wrenches [f; p × f] at the patch centre."""
    x, y = 0.5 * size[0], 0.5 * size[1]
    cols = []
    for px, py in [(x, y), (x, -y), (-x, y), (-x, -y)]:
        for sx, sy in [(1, 1), (1, -1), (-1, 1), (-1, -1)]:
            f = np.array([sx * mu, sy * mu, 1.0])
            cols.append(np.concatenate([f, np.cross([px, py, 0.0], f)]))
    return np.array(cols).T


def in_cone_lp(G, w):
    """Is w = G λ for some λ ≥ 0? The feasibility LP, solved by HiGHS."""
    res = scipy_optimize.linprog(np.zeros(G.shape[1]), A_eq=G, b_eq=w, bounds=[(0, None)] * G.shape[1], method="highs")
    assert res.status in (0, 2), res.message
    return res.status == 0


@pytest.mark.parametrize("size, mu", [((0.04, 0.04), 0.5), ((0.1, 0.03), 0.8), ((0.02, 0.06), 0.2)])
def test_the_rows_agree_with_a_linear_program_over_the_corner_pyramids(size, mu):
    rng = np.random.default_rng(SEED)
    contact = chaindyn.GraspContact.patch(size, mu)
    A, b = contact.rows()
    assert A.shape == (16, 6) and b.shape == (16,)
    G = generators(size, mu)
    scale = np.array([mu, mu, 1.0, 0.5 * size[1], 0.5 * size[0], mu * 0.5 * (size[0] + size[1])])
    agree = inside = 0
    # Random wrenches, most near the cone's surface: scaled so that both verdicts occur.
    for _ in range(300):
        w = rng.normal(size=6) * scale * rng.uniform(0.2, 1.5)
        w[2] = abs(w[2]) + 0.1
        lp = in_cone_lp(G, w)
        rows = bool(np.all(A @ w <= b + 1e-12))
        margin, _ = contact.margin(w)
        assert rows == lp == (margin >= 0.0), (w, lp, rows, margin)
        agree += 1
        inside += lp
    assert 20 < inside < 280, inside
    # Points on the boundary along random rays from a pure push, found by bisection on the LP:
    # just inside and just outside, the rows and the margin say the same as the LP.
    push = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    for _ in range(40):
        d = rng.normal(size=6) * scale
        d[2] = 0.0
        lo, hi = 0.0, 1.0
        while in_cone_lp(G, push + hi * d):
            hi *= 2.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if in_cone_lp(G, push + mid * d):
                lo = mid
            else:
                hi = mid
        # The LP decides to its feasibility tolerance (about 1e-7): step 1e-4 off the boundary.
        for t, expected in [(lo * (1 - 1e-4), True), (hi * (1 + 1e-4), False)]:
            w = push + t * d
            assert bool(np.all(A @ w <= b)) == expected
            margin, _ = contact.margin(w)
            assert (margin >= 0.0) == expected and abs(margin) < 1e-2, margin


def test_contacts_and_their_figures():
    p = chaindyn.GraspContact.patch([0.04, 0.02], 0.5)
    assert p.kind == "patch" and p.figures == {"size": (0.04, 0.02), "friction": 0.5}
    assert chaindyn.GraspContact.point(0.3).figures == {"friction": 0.3}
    cup = chaindyn.GraspContact.suction(0.6, 20.0, 1.5, 0.8)
    assert cup.figures == {"friction": 0.6, "pull_off": 20.0, "moment": 1.5, "torsion": 0.8}
    rigid = chaindyn.GraspContact.rigid()
    assert rigid.figures == {} and rigid.rows()[0].shape == (0, 6)
    assert rigid.margin(np.ones(6)) == (math.inf, "none")
    # A pure push carries nothing on any row; pulling separates.
    assert p.margin([0, 0, 10, 0, 0, 0]) == (1.0, "slip")
    assert p.margin([0, 0, -1, 0, 0, 0]) == (-1.0, "separation")
    assert p == chaindyn.GraspContact.patch((0.04, 0.02), 0.5) and p != cup
    assert repr(p) == "GraspContact.patch(size=(0.04, 0.02), friction=0.5)"
    obj = twopandas.box()
    assert [c.kind for c in obj.contacts] == ["rigid", "rigid"]
    held = patch_box()
    assert held.contacts == [chaindyn.GraspContact.patch(SIZE, MU)] * 2


def test_bad_contacts_are_refused():
    bad = [
        (lambda: chaindyn.GraspContact.patch((0.04, -0.01), 0.5), ValueError, "size[1]"),
        (lambda: chaindyn.GraspContact.patch((0.04,), 0.5), ValueError, "size"),
        (lambda: chaindyn.GraspContact.patch((0.04, 0.04), 0.0), ValueError, "friction"),
        (lambda: chaindyn.GraspContact.point(math.nan), ValueError, "friction"),
        (lambda: chaindyn.GraspContact.suction(0.5, 10.0, 1.0, -1.0), ValueError, "torsion"),
        (lambda: chaindyn.GraspContact.patch((0.04, 0.04), 0.5).margin([1, 2, 3]), ValueError, "w"),
        (lambda: rigid_object(contacts=[chaindyn.GraspContact.rigid()]), ValueError, "contacts"),
        (lambda: rigid_object(contacts=[chaindyn.GraspContact.rigid(), "patch"]), TypeError, "contacts[1]"),
        (lambda: rigid_object(contacts=3), TypeError, "contacts"),
    ]
    for f, exc, name in bad:
        with pytest.raises(exc) as e:
            f()
        assert name in str(e.value)
    plant = twopandas.system(0.5)
    ctrl = chaindyn.DecoupledController(plant, "object", q0=twopandas.q0())
    with pytest.raises(ValueError, match="on_slip"):
        chaindyn.Simulation(plant, ctrl, on_slip="warn")


# --- a lift held by friction -----------------------------------------------------------------


def rigid_object(contacts=None):
    a, b, c = twopandas.SIZE
    k = twopandas.MASS / 12.0
    inertia = np.diag([k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b)])
    return chaindyn.RigidObject(twopandas.MASS, inertia, twopandas.grasps(), contacts=contacts)


def patch_box():
    return rigid_object([chaindyn.GraspContact.patch(SIZE, MU)] * 2)


def patch_lift(duration, **options):
    """The default lift (0.2 m up, 30° about the vertical in 2 s, 20 N squeeze) with both
    grasps on 4 cm × 4 cm patches, μ = 0.5."""
    a1, a2 = twopandas._arms((0.0, 0.0, -9.81))
    plant = chaindyn.DualArm(a1, a2, patch_box(), c1=0.5)
    q0 = twopandas.q0()
    start = plant.terms(q0, np.zeros(14)).object_pose
    target = start.copy()
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    target[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ start[:3, :3]
    target[2, 3] += 0.2
    g = twopandas.grasps()
    ctrl = chaindyn.DecoupledController(plant, "object", q0=q0, pose=chaindyn.PoseReference.minimum_jerk(start, target, 0.0, 2.0),
                                        eps=chaindyn.WrenchReference.squeeze(g[0][:3, 3], g[1][:3, 3], 20.0))
    return chaindyn.Simulation(plant, ctrl, dt=1e-3, **options)


def numpy_margins(rec):
    """(K, 2) margins of the recorded tool wrenches in the patch cone: the wrench turned into
    each grasp's contact frame (object pose · grasp frame), then the closed-form bounds."""
    x, y = 0.5 * SIZE[0], 0.5 * SIZE[1]
    out = np.empty((len(rec), 2))
    for i, (f, g) in enumerate(zip((rec.f1, rec.f2), twopandas.grasps())):
        R = rec.object_pose[:, :3, :3] @ g[:3, :3]
        force = np.einsum("kji,kj->ki", R, f[:, :3])
        torque = np.einsum("kji,kj->ki", R, f[:, 3:])
        fx, fy, fz = force.T
        tx, ty, tz = torque.T
        tmin = -MU * (x + y) * fz + np.abs(y * fx - MU * tx) + np.abs(x * fy - MU * ty)
        tmax = MU * (x + y) * fz - np.abs(y * fx + MU * tx) - np.abs(x * fy + MU * ty)
        cap = MU * (x + y) * fz
        m = np.min([(MU * fz - np.abs(fx)) / (MU * fz), (MU * fz - np.abs(fy)) / (MU * fz),
                    (y * fz - np.abs(tx)) / (y * fz), (x * fz - np.abs(ty)) / (x * fz),
                    (tz - tmin) / cap, (tmax - tz) / cap], axis=0)
        out[:, i] = np.where(fz > 0, np.maximum(m, -1.0), -1.0)
        # The normal force and the centre of pressure.
        np.testing.assert_allclose(rec.grasp_normal[:, i], fz, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(rec.grasp_cop[:, i], np.stack([-ty / fz, tx / fz], axis=1), rtol=1e-9, atol=1e-12)
    return out


@pytest.fixture(scope="module")
def full_run():
    return patch_lift(0.6).run(0.6)


def test_the_record_margins_match_numpy_and_the_first_slip_is_where_the_wrench_leaves_the_cone(full_run):
    rec = full_run
    assert rec.grasp_margin.shape == (601, 2) and rec.grasp_binding.dtype == np.uint8 and rec.grasp_cop.shape == (601, 2, 2)
    expected = numpy_margins(rec)
    np.testing.assert_allclose(rec.grasp_margin, expected, rtol=0, atol=1e-9)
    out = expected < 0
    assert out.any(), "the equal load share twists each patch beyond what 20 N of squeeze bears"
    first = int(np.argmax(out.any(axis=1)))
    s = rec.summary()
    for i in range(2):
        g = f"grasp{i + 1}"
        k = int(np.argmax(out[:, i])) if out[:, i].any() else None
        assert s[f"{g}_contact"] == "patch"
        assert s[f"{g}_first_slip_s"] == (None if k is None else rec.t[k])
        assert s[f"{g}_slip_steps"] == int(out[:, i].sum())
        kmin = int(np.argmin(rec.grasp_margin[:, i]))
        assert s[f"{g}_min_margin"] == rec.grasp_margin[kmin, i] and s[f"{g}_min_margin_time_s"] == rec.t[kmin]
        assert s[f"{g}_min_margin_binding"] == chaindyn.GRASP_BINDINGS[rec.grasp_binding[kmin, i]]
    assert min(t for t in (s["grasp1_first_slip_s"], s["grasp2_first_slip_s"]) if t is not None) == rec.t[first]


def test_on_slip_stop_raises_slip_error_at_that_row_with_the_record(full_run):
    expected = numpy_margins(full_run)
    first = int(np.argmax((expected < 0).any(axis=1)))
    arm = 1 if expected[first, 0] < 0 else 2
    sim = patch_lift(0.6, on_slip="stop")
    with pytest.raises(chaindyn.SlipError) as e:
        sim.run(0.6)
    err = e.value
    assert isinstance(err, chaindyn.SimulationError)
    assert (err.step, err.time, err.arm) == (first, full_run.t[first], arm)
    assert err.margin == full_run.grasp_margin[first, arm - 1] < 0
    assert err.binding == chaindyn.GRASP_BINDINGS[full_run.grasp_binding[first, arm - 1]]
    assert len(err.record) == first + 1
    np.testing.assert_array_equal(err.record.f1, full_run.f1[: first + 1])
    np.testing.assert_array_equal(err.record.grasp_margin, full_run.grasp_margin[: first + 1])
    assert f"grasp of arm {arm} lost at t = " in str(err)


def test_the_command_line_stops_at_the_same_row_with_a_valid_log(tmp_path, full_run):
    expected = numpy_margins(full_run)
    text = (ROOT / "examples" / "lift_patch.toml").read_text()
    text = text.replace("duration = 4.0", "duration = 0.6").replace("log_rate = 100.0", "log_rate = 1000.0").replace('on_slip = "report"', 'on_slip = "stop"')
    scenario = tmp_path / "stop.toml"
    scenario.write_text(text)
    out = tmp_path / "stop.mcap"
    assert chaindyn.cli.run(["simulate", str(scenario), "--out", str(out), "--quiet"]) == 1
    log = chaindyn.read_log(out)
    first = int(np.argmax((expected < 0).any(axis=1)))
    margin = np.stack([np.ravel(log[f"/grasp/arm{i}"]["margin"]) for i in (1, 2)], axis=1)
    assert margin.shape == (first + 1, 2)
    # The scenario's plant is the Python one (the same Pandas, box and lift): the same margins.
    np.testing.assert_allclose(margin, expected[: first + 1], rtol=0, atol=1e-6)
