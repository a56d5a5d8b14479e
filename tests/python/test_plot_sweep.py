"""`chaindyn plot DIR` of a sweep: the table read back without pyarrow equal to pyarrow's, a
heatmap over two axes (the mean over a third), lines over one, bad metrics and axes refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import chaindyn
from chaindyn._chaindyn import _read_results
from chaindyn.cli import run as cli

pytest.importorskip("matplotlib")
pq = pytest.importorskip("pyarrow.parquet")
plot = pytest.importorskip("chaindyn.plot")

LIFT = Path(__file__).resolve().parents[2] / "examples" / "lift.toml"


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    spec = {"base": str(LIFT), "set": {"simulation.duration": 0.05},
            "axis": [{"key": "object.mass", "values": [1.5, 2.5]},
                     {"key": "load_distribution.c1", "values": [0.3, 0.5, 0.7]},
                     {"key": "reference.pose.kind", "values": ["hold", "minimum_jerk"]}]}  # a string column
    chaindyn.sweep(spec, out)
    return out


def test_the_table_read_back_equals_pyarrows(swept):
    names, cols = _read_results(str(swept / "results.parquet"))
    t = pq.read_table(swept / "results.parquet")
    assert names == t.column_names
    for n in names:
        a = cols[n]
        b = t.column(n).to_pylist()
        if isinstance(a, np.ndarray):
            assert a.dtype in (np.float64, np.int64, np.bool_)
            assert np.array_equal(a, np.array(b, dtype=a.dtype), equal_nan=a.dtype == np.float64), n
        else:
            assert a == b, n
    with pytest.raises(ValueError):
        _read_results(str(swept / "sweep.toml"))


def image(path: Path) -> np.ndarray:
    import matplotlib.image

    return np.asarray(matplotlib.image.imread(path))


def test_heatmap_lines_and_the_command(swept, tmp_path):
    heat = plot.plot_sweep(swept, "rms_pose_error_m", out=tmp_path)
    assert heat == tmp_path / "rms_pose_error_m_object.mass_load_distribution.c1.png"
    lines = plot.plot_sweep(swept, "rms_pose_error_m", x="load_distribution.c1", lines=True, out=tmp_path)
    assert lines.name == "rms_pose_error_m_load_distribution.c1.png"
    a, b = image(heat), image(lines)
    assert a.shape[2] in (3, 4) and a.std() > 0.05 and not np.array_equal(a[:100, :100], b[:100, :100])
    assert cli(["plot", str(swept), "--metric", "max_closure_error_m", "--x", "load_distribution.c1", "--y", "object.mass"]) == 0
    assert (swept / "plots" / "max_closure_error_m_load_distribution.c1_object.mass.png").is_file()


def test_bad_metrics_and_axes_are_refused(swept, capsys):
    with pytest.raises(ValueError, match="not a figure of the table; it has"):
        plot.plot_sweep(swept, "colour")
    with pytest.raises(ValueError, match="not an axis of the sweep; its axes are object.mass"):
        plot.plot_sweep(swept, x="steps")
    with pytest.raises(ValueError, match="same axis"):
        plot.plot_sweep(swept, x="object.mass", y="object.mass")
    assert cli(["plot", str(swept), "--metric", "status"]) == 1
    assert "not a figure" in capsys.readouterr().err
