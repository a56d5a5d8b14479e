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


@pytest.mark.parametrize("compression", ["snappy", "gzip", "lz4", "zstd", "none"])
def test_a_table_rewritten_by_pyarrow_reads_and_plots_the_same(swept, tmp_path, compression):
    # pandas (df.to_parquet) and pyarrow (pq.write_table) write snappy by default.
    t = pq.read_table(swept / "results.parquet")
    d = tmp_path / "rewritten"
    d.mkdir()
    pq.write_table(t, d / "results.parquet", compression=compression)
    names, cols = _read_results(str(d / "results.parquet"))
    want_names, want = _read_results(str(swept / "results.parquet"))
    assert names == want_names
    for n in names:
        if isinstance(want[n], np.ndarray):
            assert np.array_equal(cols[n], want[n], equal_nan=want[n].dtype == np.float64), n
        else:
            assert cols[n] == want[n], n
    assert plot.plot_sweep(d, "rms_pose_error_m", out=tmp_path).is_file()


def test_a_table_rewritten_by_pandas_reads(swept, tmp_path):
    pd = pytest.importorskip("pandas")
    df = pd.read_parquet(swept / "results.parquet")
    df.to_parquet(tmp_path / "results.parquet")
    names, cols = _read_results(str(tmp_path / "results.parquet"))
    assert names[: len(df.columns)] == list(df.columns)
    assert np.array_equal(cols["rms_pose_error_m"], df["rms_pose_error_m"].to_numpy(), equal_nan=True)


def test_a_damaged_table_is_a_value_error_never_a_panic(swept, tmp_path):
    good = (swept / "results.parquet").read_bytes()
    bad = tmp_path / "results.parquet"
    footer = len(good) - 8 - int.from_bytes(good[-8:-4], "little")
    errors = 0
    # One flipped bit: in the pages and all over the footer (read as the table, if the bit is
    # one the reader does not use, or a ValueError).
    for at in list(range(4, footer, max(1, footer // 64))) + list(range(footer, len(good))):
        b = bytearray(good)
        b[at] ^= 1 << (at % 8)
        bad.write_bytes(bytes(b))
        try:
            names, cols = _read_results(str(bad))
        except ValueError as e:
            assert "\n" not in str(e)
            errors += 1
        else:
            assert len(cols[names[0]]) == 12  # a flip in a name or a statistic
    assert errors > 0
    for cut in (0, 7, len(good) // 2, len(good) - 1):
        bad.write_bytes(good[:cut])
        with pytest.raises(ValueError):
            _read_results(str(bad))
    # A footer claiming 2**40 rows: its row count, the row group's and the column chunks'.
    meta = good[footer:-8]
    n = 12
    claim = bytes([0x16]) + _varint((1 << 40) << 1)
    meta = meta.replace(bytes([0x16, n << 1]), claim)
    bad.write_bytes(good[:footer] + meta + len(meta).to_bytes(4, "little") + b"PAR1")
    with pytest.raises(ValueError, match="1099511627776"):
        _read_results(str(bad))
    with pytest.raises(ValueError):
        plot.plot_sweep(bad, "rms_pose_error_m", out=tmp_path)


def _varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v == 0:
            out.append(b)
            return bytes(out)
        out.append(b | 0x80)
