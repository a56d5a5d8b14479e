"""The frictional grasp plant from Python: ``Simulation(grasp_plant="frictional")`` on the
patch-grasp lift, the slip channels of the record (shapes, types, zeros and sticks on the
welded plant, growing slip on the frictional one, the contact codes), ``DropError`` for an
object that slides out of the hands with ``on_drop="stop"`` and ``"continue"``, bad option
names refused, pickling refused with a clear error, and a sweep's slip column and count of
dropped variants."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

import chaindyn
import twopandas
from test_slip import patch_lift, rigid_object

ROOT = Path(__file__).resolve().parents[2]
SLIP_CHANNELS = {"grasp_slip_distance": ((2,), np.float64), "grasp_slip_angle": ((2,), np.float64),
                 "grasp_relative_twist": ((2, 6), np.float64), "grasp_contact_mode": ((2, 4), np.uint8)}


def test_the_welded_plant_records_zeros_and_sticking_contacts():
    rec = patch_lift(0.01).run(0.01)
    k = len(rec)
    for name, (shape, dtype) in SLIP_CHANNELS.items():
        a = getattr(rec, name)
        assert a.shape == (k, *shape) and a.dtype == dtype, name
    assert not rec.grasp_slip_distance.any() and not rec.grasp_slip_angle.any() and not rec.grasp_relative_twist.any()
    assert (rec.grasp_contact_mode == 0).all()
    assert rec.summary()["grasp1_final_slip_m"] == 0.0


def test_the_frictional_plant_records_how_each_grasp_slips():
    rec = patch_lift(0.05, grasp_plant="frictional").run(0.05)
    k = len(rec)
    for name, (shape, dtype) in SLIP_CHANNELS.items():
        a = getattr(rec, name)
        assert a.shape == (k, *shape) and a.dtype == dtype, name
    d = rec.grasp_slip_distance
    # Row 0 is the welded plant's start; the grasps tilt from the first step (the fixed 20 N
    # squeeze cannot bear the moment of the equal load share) and slide on.
    assert (d[0] == 0).all() and (d[1] > 0).all() and (np.diff(d[1:], axis=0) > 0).all()
    assert (rec.grasp_slip_angle[1:] > 0).all()
    modes = rec.grasp_contact_mode
    assert (modes[0] == 0).all() and set(np.unique(modes[1:])) <= {0, 1, 2} and ((modes[1] == 1) | (modes[1] == 2)).any(axis=1).all()
    # The relative twist integrates to the slip: over the short run, the grasp frame's
    # displacement in the tool is the relative velocity's integral to a few percent.
    moved = np.linalg.norm(np.sum(rec.grasp_relative_twist[1:, :, :3], axis=0) * 1e-3, axis=1)
    assert np.allclose(moved, d[-1], rtol=0.05), (moved, d[-1])
    assert rec.summary()["grasp2_final_slip_m"] == d[-1, 1]


def weak_lift(**options):
    a1, a2 = twopandas._arms((0.0, 0.0, -9.81))
    plant = chaindyn.DualArm(a1, a2, rigid_object([chaindyn.GraspContact.patch((0.04, 0.04), 0.1)] * 2), c1=0.5)
    sim = patch_lift(0.0)
    return chaindyn.Simulation(plant, sim.controller, dt=1e-3, grasp_plant="frictional", **options)


@pytest.mark.parametrize("on_drop, fall", [("stop", 0.0), ("continue", 0.5)])
def test_an_object_that_slides_out_of_the_hands_raises_drop_error(on_drop, fall):
    sim = weak_lift(on_drop=on_drop)
    with pytest.raises(chaindyn.DropError, match="dropped") as e:
        sim.run(2.0)
    err = e.value
    assert isinstance(err, chaindyn.SimulationError)
    assert abs(err.time - err.dropped - fall) < 1.5e-3 and err.record.t[-1] == err.time and err.step == len(err.record) - 1
    assert err.record.grasp_slip_distance[-1].max() > 0.1


def test_bad_plant_or_drop_names_and_pickling_are_refused():
    with pytest.raises(ValueError, match="grasp_plant"):
        patch_lift(0.0, grasp_plant="sticky")
    with pytest.raises(ValueError, match="on_drop"):
        patch_lift(0.0, on_drop="bounce")
    sim = patch_lift(0.0, grasp_plant="frictional")
    sim.run(0.002)
    with pytest.raises(ValueError, match="frictional plant.*cannot be pickled"):
        pickle.dumps(sim)
    pickle.loads(pickle.dumps(patch_lift(0.0)))


def test_a_sweep_reports_the_final_slip_and_counts_dropped_variants(tmp_path):
    pa = pytest.importorskip("pyarrow.parquet")
    spec = {"base": str(ROOT / "examples" / "lift_patch.toml"),
            "set": {"simulation.duration": 0.1, "simulation.plant": "frictional"},
            "axis": [{"key": "reference.squeeze.newtons", "values": [0.0, 20.0]}]}
    try:
        table = chaindyn.sweep(spec, tmp_path / "out")
    except ValueError as e:
        pytest.fail(str(e))
    t = pa.read_table(table).to_pydict()
    assert t["status"][0] == "lost" and t["status"][1] != "lost", t["status"]
    # The box without a squeeze falls free (open by 1 mm) after sliding a little; the squeezed
    # one tilts and slides, held.
    assert all(0.0 < t[f"grasp{i}_final_slip_m"][v] < 0.1 for i in (1, 2) for v in (0, 1)), t
