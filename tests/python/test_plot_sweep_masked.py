"""Sweep plots draw only the runs that are `ok` in their value scale: a run that failed, diverged,
stopped at a limit or a slip, or failed a check (status `checks`, with or without a
`failed_checks` column) is hatched (heatmap) or a grey cross (scatter, lines) with a legend,
never a colour of the scale, even when its figure is 0 (a run stopped at t = 0). Titles fit
in the figure and colour bars draw no offset or exponent. The grasp-margin plot of a log
marks the rows where a grasp cannot hold."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import chaindyn
from chaindyn.cli import run

pytest.importorskip("matplotlib")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
plot = pytest.importorskip("chaindyn.plot")

ROOT = Path(__file__).resolve().parents[2]


def table(folder: Path, xs, ys, values, status, failed_checks=None, name="object.mass", other="load_distribution.c1"):
    """A sweep's results.parquet: variant, the axes, steps, status, [failed_checks], the figure."""
    folder.mkdir(parents=True, exist_ok=True)
    cols = {"variant": pa.array(np.arange(len(xs), dtype=np.int64)), name: pa.array(np.asarray(xs, dtype=float))}
    if ys is not None:
        cols[other] = pa.array(np.asarray(ys, dtype=float))
    cols["steps"] = pa.array(np.full(len(xs), 10, dtype=np.int64))
    cols["status"] = pa.array(list(status))
    if failed_checks is not None:
        cols["failed_checks"] = pa.array(list(failed_checks))
    cols["max_pose_error_m"] = pa.array(np.asarray(values, dtype=float))
    pq.write_table(pa.table(cols), folder / "results.parquet")
    return folder


class Captured:
    """The figure `plot_sweep` / `plot_log` saves, drawn and kept open for its artists."""

    def __init__(self, monkeypatch):
        self.figs = {}
        real = plot._Figures.save

        def save(figures, fig, name):
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            path = real(figures, fig, name)  # lays out, writes and closes the figure
            FigureCanvasAgg(fig).draw()  # drawn again as written, for its renderer and pixels
            self.figs[name] = fig
            return path

        monkeypatch.setattr(plot._Figures, "save", save)


def grid_case():
    # 3 × 4 grid; the runs at x = 40 stopped at t = 0 with a pose error of 0 (the smallest
    # figure of the table), one failed a check, one diverged.
    xs, ys, v, st, fc = [], [], [], [], []
    for i, c1 in enumerate((0.3, 0.5, 0.7)):
        for j, m in enumerate((1.0, 10.0, 20.0, 40.0)):
            xs.append(m)
            ys.append(c1)
            bad = m == 40.0
            v.append(0.0 if bad else 1e-5 * (1 + i + 3 * j))
            st.append("limit" if bad else "ok")
            fc.append("")
    k = xs.index(20.0)  # c1 = 0.3, m = 20: completed, failed two checks
    st[k], fc[k], v[k] = "checks", "saturation,max_pose_error", 2e-5
    k = xs.index(10.0, 4)  # c1 = 0.5, m = 10
    st[k], v[k] = "diverged", float("nan")
    return xs, ys, v, st, fc


def inside(fig, artist) -> bool:
    r = fig.canvas.get_renderer()
    box, whole = artist.get_window_extent(r), fig.bbox
    return box.x0 >= whole.x0 - 0.5 and box.x1 <= whole.x1 + 0.5 and box.y0 >= whole.y0 - 0.5 and box.y1 <= whole.y1 + 0.5


def check_colorbar(fig):
    bars = [a for a in fig.axes if a.get_label() == "<colorbar>"]
    assert len(bars) == 1
    offset = bars[0].yaxis.get_offset_text().get_text()
    assert offset == "", offset
    labels = [t.get_text() for t in bars[0].get_yticklabels() if t.get_text()]
    assert labels and all(re.fullmatch(r"-?[0-9.]+(e[-+][0-9]+)?", t) for t in labels), labels


@pytest.mark.parametrize("with_checks_column", [True, False])
def test_heatmap_masks_every_run_that_is_not_ok(tmp_path, monkeypatch, with_checks_column):
    xs, ys, v, st, fc = grid_case()
    folder = table(tmp_path / "s", xs, ys, v, st, fc if with_checks_column else None)
    cap = Captured(monkeypatch)
    path = plot.plot_sweep(folder, out=tmp_path)
    fig = cap.figs[path.name]
    ax = fig.axes[0]
    (im,) = ax.get_images()
    data = im.get_array()
    assert data.shape == (3, 4)
    ok = np.array(st).reshape(3, 4) == "ok"
    mask = np.ma.getmaskarray(data)
    # Exactly the cells of runs that are not ok are masked out of the colour scale ...
    assert np.array_equal(mask, ~ok), mask
    np.testing.assert_allclose(data.data[ok], np.array(v).reshape(3, 4)[ok])
    # ... the scale spans only the ok runs (the stopped runs' 0 is not its darkest colour) ...
    good = np.array(v)[np.array(st) == "ok"]
    assert min(v) == 0.0 and good.min() == 1e-5
    assert (im.norm.vmin, im.norm.vmax) == (good.min(), good.max())
    # ... and each masked cell is hatched, with a legend naming the statuses.
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert sorted((round(p.get_x() + 0.5), round(p.get_y() + 0.5)) for p in hatched) == sorted((int(j), int(i)) for i, j in zip(*np.nonzero(~ok)))
    (legend,) = [lg for lg in [ax.get_legend()] if lg is not None]
    text = legend.get_texts()[0].get_text()
    assert "not ok" in text and "3 limit" in text and "1 checks" in text and "1 diverged" in text, text
    assert ("saturation ×1" in text) == with_checks_column, text
    assert inside(fig, ax.title) and inside(fig, legend)
    check_colorbar(fig)
    # The rendered image: no pixel of the masked cells has a colour of the scale.
    rgba = np.asarray(fig.canvas.buffer_rgba())[..., :3] / 255.0
    cmap_colors = im.cmap(np.linspace(0, 1, 256))[:, :3]
    for i, j in zip(*np.nonzero(~ok)):
        (x0, y0), (x1, y1) = ax.transData.transform([(j - 0.4, i - 0.4), (j + 0.4, i + 0.4)])
        h = rgba.shape[0]
        cell = rgba[int(h - y1) : int(h - y0), int(x0) : int(x1)].reshape(-1, 3)
        nearest = np.min(np.linalg.norm(cell[:, None, :] - cmap_colors[None, ::8, :], axis=2), axis=1)
        assert np.mean(nearest < 0.02) < 0.05, (i, j, np.mean(nearest < 0.02))


def test_an_all_ok_table_has_no_legend_and_a_log_scale_over_decades(tmp_path, monkeypatch):
    xs, ys, v, st, _ = grid_case()
    v = [10.0 ** (-7 + k * 0.4) for k in range(len(xs))]
    folder = table(tmp_path / "s", xs, ys, v, ["ok"] * len(xs))
    cap = Captured(monkeypatch)
    fig = cap.figs[plot.plot_sweep(folder, out=tmp_path).name]
    ax = fig.axes[0]
    assert ax.get_legend() is None and not [p for p in ax.patches if p.get_hatch()]
    (im,) = ax.get_images()
    from matplotlib.colors import LogNorm

    assert isinstance(im.norm, LogNorm) and not np.ma.getmaskarray(im.get_array()).any()
    check_colorbar(fig)
    assert inside(fig, ax.title)


def test_a_long_title_fits_inside_the_figure(tmp_path, monkeypatch):
    xs, ys, v, st, fc = grid_case()
    long_x = "controller.object.inertia_scale_of_the_held_box"
    long_y = "load_distribution.internal_force.squeeze_newtons"
    folder = table(tmp_path / "s", xs, ys, v, st, fc, name=long_x, other=long_y)
    cap = Captured(monkeypatch)
    fig = cap.figs[plot.plot_sweep(folder, out=tmp_path).name]
    ax = fig.axes[0]
    assert len(ax.get_title()) > 60 and inside(fig, ax.title)
    check_colorbar(fig)


def test_scatter_of_a_random_sweep_masks_the_runs_that_are_not_ok(tmp_path, monkeypatch):
    rng = np.random.default_rng(7)
    xs, ys = rng.uniform(1, 40, 30), rng.uniform(0.2, 0.8, 30)
    st = ["ok"] * 30
    for k in (3, 11, 17):
        st[k] = "failed" if k == 3 else "checks"
    v = np.where(np.array(st) == "ok", 1e-4 * xs, 0.0)
    folder = table(tmp_path / "s", xs, ys, v, st, ["max_pose_error" if s == "checks" else "" for s in st])
    cap = Captured(monkeypatch)
    fig = cap.figs[plot.plot_sweep(folder, out=tmp_path).name]
    ax = fig.axes[0]
    coloured = [c for c in ax.collections if c.get_array() is not None]
    assert len(coloured) == 1
    ok = np.array(st) == "ok"
    assert coloured[0].get_offsets().shape[0] == ok.sum()
    np.testing.assert_allclose(np.asarray(coloured[0].get_array()), v[ok])
    grey = [c for c in ax.collections if c.get_array() is None]
    assert len(grey) == 1 and np.allclose(grey[0].get_offsets(), np.c_[xs[~ok], ys[~ok]])
    assert np.allclose(grey[0].get_facecolors()[:, :3], 0.45, atol=0.01)
    assert "2 checks, 1 failed" in ax.get_legend().get_texts()[0].get_text()
    check_colorbar(fig)
    assert inside(fig, ax.title)


def test_lines_leave_out_the_runs_that_are_not_ok(tmp_path, monkeypatch):
    xs, ys, v, st, fc = grid_case()
    folder = table(tmp_path / "s", xs, ys, v, st, fc)
    cap = Captured(monkeypatch)
    fig = cap.figs[plot.plot_sweep(folder, lines=True, out=tmp_path).name]
    ax = fig.axes[0]
    ok = np.array(st) == "ok"
    lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("load_distribution.c1")]
    assert len(lines) == 3
    drawn = sorted((float(x), float(y)) for ln in lines for x, y in zip(ln.get_xdata(), ln.get_ydata()))
    assert drawn == sorted((float(x), float(y)) for x, y, o in zip(xs, v, ok) if o)
    (cross,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("not ok")]
    assert sorted(cross.get_xdata()) == sorted(x for x, o in zip(xs, ok) if not o)
    assert inside(fig, ax.title)


@pytest.fixture(scope="module")
def patch_log(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("patch")
    text = (ROOT / "examples" / "lift_patch.toml").read_text()
    text, n = re.subn(r"(?m)^duration = [0-9.]+", "duration = 0.3", text, count=1)
    assert n == 1
    (tmp / "s.toml").write_text(text)
    assert run(["simulate", str(tmp / "s.toml"), "--out", str(tmp / "p.mcap"), "--quiet"]) == 0
    return tmp / "p.mcap"


def test_the_grasp_margin_plot_marks_the_rows_a_grasp_cannot_hold(tmp_path, monkeypatch, patch_log):
    log = chaindyn.read_log(patch_log)
    cap = Captured(monkeypatch)
    plot.plot_log(patch_log, tmp_path)
    fig = cap.figs["grasp_margins.png"]
    ax = fig.axes[0]
    assert "cannot hold" in ax.get_title()
    for arm in ("arm1", "arm2"):
        g = log[f"/grasp/{arm}"]
        lost = g["margin"] < 0
        assert lost.all()  # lift_patch tilts at every row
        (marks,) = [ln for ln in ax.get_lines() if ln.get_label().startswith(f"{arm}: cannot hold")]
        assert np.array_equal(marks.get_xdata(), g["log_time"][lost]) and np.array_equal(marks.get_ydata(), g["margin"][lost])
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == arm]
        # Seen: a marker larger than the line is wide, hollow, drawn above it.
        assert marks.get_marker() not in (None, "None", "", ".", ",") and marks.get_markersize() >= 4
        assert marks.get_zorder() > line.get_zorder() and marks.get_linestyle() in ("None", "none", "")
    shapes = {ln.get_marker() for ln in ax.get_lines() if "cannot hold" in ln.get_label()}
    assert len(shapes) == 2, "one shape per arm: two grasps lost together stay visible"
    assert "cannot hold (31 rows)" in " ".join(t.get_text() for t in ax.get_legend().get_texts())


@pytest.mark.parametrize("lines", [False, True])
def test_a_sweep_where_no_run_is_ok_draws_no_value(tmp_path, monkeypatch, lines):
    xs, ys, v, _, _ = grid_case()
    st = ["failed", "slip", "diverged", "limit"] * 3
    folder = table(tmp_path / "s", xs, ys, [0.0] * len(xs), st)
    cap = Captured(monkeypatch)
    fig = cap.figs[plot.plot_sweep(folder, lines=lines, out=tmp_path).name]
    ax = fig.axes[0]
    text = ax.get_legend().get_texts()[-1].get_text()
    assert "3 diverged, 3 failed, 3 limit, 3 slip" in text, text
    if lines:
        assert all(len(ln.get_xdata()) == 0 for ln in ax.get_lines() if not ln.get_label().startswith("not ok"))
    else:
        (im,) = ax.get_images()
        assert np.ma.getmaskarray(im.get_array()).all()
        assert len([p for p in ax.patches if p.get_hatch()]) == 12
    assert inside(fig, ax.title)


def test_a_real_sweep_whose_heavy_runs_stop_at_t_0(tmp_path, monkeypatch):
    # 60 kg clips a torque at the first row: with limits = "stop" those runs end at t = 0 with a
    # pose error of 0, the smallest of the table, and once got the darkest colour.
    spec = {"base": str(ROOT / "examples" / "lift.toml"), "set": {"simulation.duration": 0.05, "simulation.limits": "stop"},
            "axis": [{"key": "object.mass", "values": [2.0, 60.0]}, {"key": "load_distribution.c1", "values": [0.3, 0.5]}]}
    out = tmp_path / "sweep"
    chaindyn.sweep(spec, out)
    t = pq.read_table(out / "results.parquet").to_pydict()
    heavy = [m == 60.0 for m in t["object.mass"]]
    assert [s for s, h in zip(t["status"], heavy) if h] == ["limit", "limit"]
    assert [e for e, h in zip(t["max_pose_error_m"], heavy) if h] == [0.0, 0.0]
    cap = Captured(monkeypatch)
    fig = cap.figs[plot.plot_sweep(out, out=tmp_path / "plots").name]
    ax = fig.axes[0]
    (im,) = ax.get_images()
    mask = np.ma.getmaskarray(im.get_array())
    # Rows: c1 = 0.3, 0.5; columns: 2 kg, 60 kg.
    assert mask.tolist() == [[False, True], [False, True]]
    assert im.norm.vmin > 0 and len([p for p in ax.patches if p.get_hatch()]) == 2
    assert "2 limit" in ax.get_legend().get_texts()[0].get_text()
    check_colorbar(fig)
    assert inside(fig, ax.title)
