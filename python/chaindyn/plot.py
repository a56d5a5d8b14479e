"""PNG plots of a chaindyn log, for a look at a run without Foxglove.

Needs matplotlib: ``pip install 'chaindyn[plot]'`` (or ``pip install '.[plot]'`` in a checkout).
From the shell::

    chaindyn plot run.mcap [--out DIR] [--times 0,1.5,4]
    python -m chaindyn.plot run.mcap [--out DIR]

and from Python ``chaindyn.plot.plot_log("run.mcap")``. The plots go to a folder that is
created if needed, by default ``<log stem>_plots/`` beside the log. Both kinds of log are
handled:

- a two-arm log (``chaindyn simulate`` of a closed-chain scenario): ``object_error.png`` (pose
  error of the object against its reference), ``internal_wrench.png`` (ε against ε_d),
  ``contact_wrenches.png`` (each tool's wrench on the object), ``closure_error.png``, and
  ``grasp_margins.png`` (each grasp's margin against its contact model and its normal force)
  when a grasp is held by friction (the log has ``/grasp/<arm>`` channels);
- a contact log: ``contact_errors.png`` (motion and force errors in the constraint
  coordinates, and the drift), ``contact_force.png`` (the wrench the robot exerts on the environment and the commanded
  constraint force, with separation shaded);
- for both: ``joints_<chain>.png`` per chain (positions and velocities against their limits,
  torques against their effort limits, where the log has them) and ``scene.png``, 3-D snapshots
  of the robots, the object or the contact surface at a few times (stick figures through the
  link frames of ``/tf``, the tool frame as a triad, boxes as wire frames).

Every figure has a title and axis labels with units.

A log is drawn whatever its numbers: a value that is missing, null, not finite or beyond
±1e100 is left out of its line (a note on the axes says how many), and a field whose messages
do not all carry it is not drawn (a note says so). Logs beyond the plots' limits are refused
with a ValueError before anything is drawn: more than ``MAX_CHAINS`` (24) chains with joint
states, arms with contact wrenches or grasps; more than ``MAX_JOINTS`` (64) joints in a chain
or ``MAX_FRAMES`` (256) link frames; more than ``MAX_BOXES`` (64) boxes, ``MAX_SNAPSHOTS`` (12)
scene times, and a resolution outside 10–300 dpi. A chain of more than 12 joints is drawn with
all its joints on one axes per quantity. Each PNG is written to a temporary file beside it and
renamed into place, so that a failed write (a full disk) leaves no partial file and its error
names the file.

A sweep's folder (``chaindyn sweep … --out DIR``) is plotted too: ``chaindyn plot DIR [--metric
M] [--x KEY] [--y KEY]`` or ``chaindyn.plot.plot_sweep(DIR)`` draws a summary figure of its
``results.parquet`` (default ``max_pose_error_m``) over one axis (a line per value of the
other axes: ``--lines``) or over two (a heatmap, averaged over any further axis), into
``DIR/plots/``. The table is read with pyarrow (the ``sweep`` extra).
Rows whose status is not ``ok`` (a run that failed, diverged, stopped at a limit or a slip, or
failed a check) never enter the value scale: hatched grey cells (heatmaps; a cell with any
such run), grey crosses (scatter, and on a strip at the bottom of lines), with a legend of
the statuses and of ``failed_checks`` when the table has it. Titles are wrapped to fit, colour
bars have plain ticks (a log scale over more than two decades). A random sweep's values are
scattered.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .log import Log, read_log

__all__ = ["plot_log", "plot_sweep", "main", "MAX_CHAINS", "MAX_JOINTS", "MAX_FRAMES", "MAX_BOXES", "MAX_SNAPSHOTS"]

_EPS = 1e-16

#: The most chains with joint states (``/<chain>/joint_states``), and the most arms with
#: contact wrenches or grasps, a log may have to be plotted (a robot cell has a few).
MAX_CHAINS = 24
#: The most joints of one chain (real arms have up to a dozen).
MAX_JOINTS = 64
#: The most link frames of one chain drawn in the scene.
MAX_FRAMES = 256
#: The most boxes drawn in the scene.
MAX_BOXES = 64
#: The most scene snapshots (``times``).
MAX_SNAPSHOTS = 12
#: The resolutions accepted (dpi).
DPI_RANGE = (10, 300)
#: Values beyond this magnitude are not drawn (matplotlib cannot place ticks on a range
#: that overflows).
_HUGE = 1e100
#: Above this many joints a chain's joints share one axes per quantity.
_JOINT_ROWS = 12
#: Markers of the rows where a grasp cannot hold, one shape per arm.
_LOST_MARKERS = ("o", "s", "^", "D", "v", "P")


def _pyplot() -> Any:
    try:
        import matplotlib
    except ModuleNotFoundError as e:  # pragma: no cover - exercised by a test in a subprocess
        raise ModuleNotFoundError(
            "chaindyn's plots need matplotlib: pip install 'chaindyn[plot]' (or pip install matplotlib)"
        ) from e
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


class _Figures:
    """Where the figures of one call go: pyplot, the folder and the resolution."""

    def __init__(self, plt: Any, out: Path, dpi: int) -> None:
        self.plt = plt
        self.out = out
        self.dpi = dpi

    def save(self, fig: Any, name: str) -> Path:
        """Write ``fig`` as ``out/name``: to a temporary file in the same folder, renamed into
        place once complete (removed on failure); an OSError names the file."""
        path = self.out / name
        tmp = self.out / f".{name}.{os.getpid()}.tmp"
        try:
            fig.tight_layout()
            fig.savefig(tmp, dpi=self.dpi, format="png")
            os.replace(tmp, path)
        except OSError as e:
            _remove(tmp)
            err = OSError(f"cannot write '{path}': {e.strerror or e}")
            err.errno = e.errno
            raise err from None
        except BaseException:
            _remove(tmp)
            raise
        finally:
            self.plt.close(fig)
        return path


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass


def _clean(x: Any) -> np.ndarray:
    """``x`` as float64 with every value that is not finite or beyond ±``_HUGE`` made NaN."""
    a = np.array(x, dtype=float)
    with np.errstate(invalid="ignore"):
        a[~(np.abs(a) <= _HUGE)] = np.nan
    return a


class _Topic:
    """One topic's fields, read defensively: times and values cleaned (``_clean``), a field
    that is missing or whose rows do not match the times is ``None``; what was left out is
    counted for the axes' notes."""

    def __init__(self, log: Log, topic: str) -> None:
        self.fields = log.channels.get(topic, {}) if isinstance(log, Log) else {}
        raw = self.fields.get("log_time")
        self.t = _clean(raw) if raw is not None and np.ndim(raw) == 1 else np.zeros(0)
        self.n = len(self.t)
        self._seen: Dict[Tuple[str, Optional[int], int], Optional[np.ndarray]] = {}

    def get(self, key: str, width: Optional[int] = None, max_width: int = 6) -> Optional[np.ndarray]:
        """Field ``key`` as (n,) (``width`` None or 1) or (n, width) rows; with ``width`` 0, any
        width from 1 to ``max_width``; None when it cannot be drawn against the times. Each
        field is cleaned once (the scene asks for the same frames at every snapshot)."""
        k = (key, width, max_width)
        if k not in self._seen:
            self._seen[k] = self._get(key, width, max_width)
        return self._seen[k]

    def _get(self, key: str, width: Optional[int], max_width: int) -> Optional[np.ndarray]:
        x = self.fields.get(key)
        if x is None:
            return None
        a = np.asarray(x)
        if a.ndim == 0 or a.shape[0] != self.n or self.n == 0 or a.dtype.kind not in "biuf":
            # Missing rows, or strings where numbers were expected (a field keeps the kind of
            # its first message): not drawn, and the axes say so.
            return None
        if width is None or width == 1:
            return _clean(a) if a.ndim == 1 else None
        a = a.reshape(self.n, 1) if a.ndim == 1 else a
        if a.ndim != 2 or (width > 0 and a.shape[1] != width) or (width == 0 and not 1 <= a.shape[1] <= max_width):
            return None
        return _clean(a)


def _draw(ax: Any, t: np.ndarray, y: Optional[np.ndarray], *args: Any, what: str = "", log: bool = False, **kw: Any) -> Any:
    """``ax.plot`` (or ``semilogy``) of the finite values of ``y`` against ``t``; a missing
    field or values left out are noted on the axes. Returns the line (None if nothing)."""
    if y is None:
        _note(ax, f"{what or 'field'}: not in every message of the log, not drawn")
        return None
    y = np.maximum(y, _EPS) if log else y
    ok = np.isfinite(t) & np.isfinite(y)
    bad = int(y.size - np.count_nonzero(ok))
    if bad:
        _note(ax, f"{what + ': ' if what else ''}{bad} of {y.size} values null, not finite or beyond ±1e100: not drawn")
    if not ok.any():
        return None
    yy = np.where(ok, y, np.nan)
    return (ax.semilogy if log else ax.plot)(t, yy, *args, **kw)[0]


def _note(ax: Any, text: str) -> None:
    notes = getattr(ax, "_chaindyn_notes", [])
    if text in notes or len(notes) >= 3:
        return
    notes.append(text)
    ax._chaindyn_notes = notes
    ax.text(0.01, 0.98 - 0.08 * (len(notes) - 1), text, transform=ax.transAxes, fontsize=6, color="tab:red", va="top")


def _meta_json(log: Log, key: str) -> Any:
    text = log.metadata.get("chaindyn", {}).get(key)
    if not text:
        return None
    try:
        return json.loads(text)
    except (ValueError, RecursionError):
        return None


def _limit_lines(ax: Any, lo: Optional[float], hi: Optional[float], label: str) -> None:
    """Dashed red lines at the finite limits."""
    drawn = False
    for v in (lo, hi):
        if v is not None and abs(v) <= _HUGE:
            ax.axhline(v, color="tab:red", ls="--", lw=0.9, label=None if drawn else label)
            drawn = True


# --- two-arm logs -------------------------------------------------------------------------

def _arms(log: Log, prefix: str) -> List[str]:
    return sorted(t[len(prefix):] for t in log.topics if t.startswith(prefix))


def _dual_arm(figs: _Figures, log: Log) -> List[Path]:
    plt = figs.plt
    written = []
    te = _Topic(log, "/tracking_error")
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    _draw(ax[0], te.t, te.get("position_norm"), what="position_norm", log=True)
    ax[0].set_ylabel("position error (m)")
    _draw(ax[1], te.t, te.get("angle_deg"), what="angle_deg", log=True)
    ax[1].set_ylabel("orientation error (deg)")
    ax[1].set_xlabel("time (s)")
    ax[0].set_title("object pose error against its reference")
    written.append(figs.save(fig, "object_error.png"))

    w = _Topic(log, "/internal_wrench")
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    for row, (key, ref, sym, unit) in enumerate((("force", "force_ref", "f", "force (N)"), ("torque", "torque_ref", "n", "torque (N·m)"))):
        x, xr = w.get(key, 3), w.get(ref, 3)
        for k, name in enumerate("xyz"):
            line = _draw(ax[row], w.t, None if x is None else x[:, k], what=key, label=f"ε {sym}{name}")
            color = line.get_color() if line is not None else None
            _draw(ax[row], w.t, None if xr is None else xr[:, k], "--", what=ref, color=color, label=f"ε_d {sym}{name}")
        ax[row].set_ylabel(unit)
        _legend(ax[row], ncol=3, fontsize=7)
    ax[1].set_xlabel("time (s)")
    ax[0].set_title("internal wrench ε against ε_d (world axes, at the centre of mass)")
    written.append(figs.save(fig, "internal_wrench.png"))

    arms = _arms(log, "/contact_wrench/")
    if arms:
        cols = min(len(arms), 4)
        rows = -(-len(arms) // cols)
        fig, ax = plt.subplots(2 * rows, cols, sharex=True, figsize=(5 * cols, 5 * rows), squeeze=False)
        for i, arm in enumerate(arms):
            r, col = 2 * (i // cols), i % cols
            c = _Topic(log, f"/contact_wrench/{arm}")
            f, n = c.get("force", 3), c.get("torque", 3)
            for k, name in enumerate("xyz"):
                _draw(ax[r, col], c.t, None if f is None else f[:, k], what="force", label=f"f{name}")
                _draw(ax[r + 1, col], c.t, None if n is None else n[:, k], what="torque", label=f"n{name}")
            ax[r, col].set_title(f"{arm}: wrench on the object (world axes)")
            ax[r, col].set_ylabel("force (N)")
            ax[r + 1, col].set_ylabel("torque (N·m)")
            ax[r + 1, col].set_xlabel("time (s)")
            _legend(ax[r, col], fontsize=7)
            _legend(ax[r + 1, col], fontsize=7)
        for i in range(len(arms), rows * cols):
            ax[2 * (i // cols), i % cols].set_visible(False)
            ax[2 * (i // cols) + 1, i % cols].set_visible(False)
        written.append(figs.save(fig, "contact_wrenches.png"))

    grasps = _arms(log, "/grasp/")
    if grasps:
        fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
        for i, arm in enumerate(grasps):
            g = _Topic(log, f"/grasp/{arm}")
            margin = g.get("margin")
            line = _draw(ax[0], g.t, margin, what=f"{arm} margin", label=arm)
            color = line.get_color() if line is not None else None
            if margin is not None:
                with np.errstate(invalid="ignore"):
                    lost = (margin < 0) & np.isfinite(g.t)
                if np.any(lost):
                    # Markers of their own shape, hollow, above the lines and thinned to about
                    # 60 on screen: dots of the line's colour and width vanish into it (a grasp
                    # lost at every row is a flat line at -1, and two such grasps overlap).
                    n_lost = int(np.count_nonzero(lost))
                    ax[0].plot(g.t[lost], margin[lost], ls="none", marker=_LOST_MARKERS[i % len(_LOST_MARKERS)], ms=6 - (i % 2) * 2,
                               color=color, mfc="none", mec=color, mew=1.2, zorder=4, markevery=max(1, n_lost // 60) if n_lost > 60 else None,
                               label=f"{arm}: cannot hold ({n_lost} rows)")
            _draw(ax[1], g.t, g.get("normal_force"), what=f"{arm} normal force", label=f"{arm} normal force", color=color)
        ax[0].axhline(0.0, color="tab:red", ls="--", lw=0.9, label="edge of the contact (below: lost)")
        ax[0].set_ylabel("grasp margin (1)")
        ax[0].set_title("grasp margins against their contact models (markers: the grasp cannot hold)")
        _legend(ax[0], fontsize=7)
        ax[1].set_ylabel("normal force (N)")
        ax[1].set_xlabel("time (s)")
        _legend(ax[1], fontsize=7)
        written.append(figs.save(fig, "grasp_margins.png"))

    ce = _Topic(log, "/closure_error")
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 4.5))
    for key, label in (("linear", "position (m)"), ("angular", "orientation (rad)")):
        x = ce.get(key, 3)
        _draw(ax[0], ce.t, None if x is None else np.linalg.norm(x, axis=1), what=key, log=True, label=label)
    ax[0].set_ylabel("closure error (m, rad)")
    _legend(ax[0], fontsize=7)
    ax[0].set_title("closure error removed by the projection at each step")
    if "/energy" in log:
        e = _Topic(log, "/energy")
        _draw(ax[1], e.t, e.get("total"), what="total")
        ax[1].set_ylabel("total energy (J)")
    ax[1].set_xlabel("time (s)")
    written.append(figs.save(fig, "closure_error.png"))
    return written


def _legend(ax: Any, **kw: Any) -> None:
    """A legend, if anything was drawn with a label."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


# --- contact logs -------------------------------------------------------------------------

def _shade_separation(ax: Any, t: np.ndarray, separated: Optional[np.ndarray]) -> None:
    if separated is None:
        return
    with np.errstate(invalid="ignore"):
        s = separated > 0.5
    if not np.any(s):
        return
    edges = np.flatnonzero(np.diff(np.r_[0, s.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        lo, hi = t[a], t[min(b, len(t) - 1)]
        if np.isfinite(lo) and np.isfinite(hi):
            ax.axvspan(lo, hi, color="tab:orange", alpha=0.2, lw=0)


def _contact(figs: _Figures, log: Log) -> List[Path]:
    plt = figs.plt
    written = []
    er = _Topic(log, "/contact/errors")
    t = er.t
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    for row, (key, sym) in enumerate((("motion_error", "e₁"), ("force_error", "e₂"))):
        x = er.get(key, 0)
        if x is None:
            _draw(ax[row], t, None, what=key)
        else:
            for k in range(x.shape[1]):
                _draw(ax[row], t, x[:, k], what=key, label=f"{sym}[{k}]")
        _legend(ax[row], fontsize=7, ncol=3)
    ax[0].set_ylabel("motion error (m | rad)")
    ax[0].set_title("errors in the motion and force coordinates of the contact")
    ax[1].set_ylabel("force error (N | N·m)")
    drift = er.get("drift")
    _draw(ax[2], t, None if drift is None else np.abs(drift), what="drift", log=True)
    ax[2].set_ylabel("contact drift (m)")
    ax[2].set_xlabel("time (s)")
    written.append(figs.save(fig, "contact_errors.png"))

    f = _Topic(log, "/contact/force")
    t = f.t
    sep = f.get("separated")
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    fc, nc = f.get("force", 3), f.get("torque", 3)
    for k, name in enumerate("xyz"):
        _draw(ax[0], t, None if fc is None else fc[:, k], what="force", label=f"f{name}")
        _draw(ax[1], t, None if nc is None else nc[:, k], what="torque", label=f"n{name}")
    f2, f2r = f.get("f2c", 0), f.get("f2c_ref", 0)
    if f2 is None:
        _draw(ax[2], t, None, what="f2c")
    else:
        for k in range(f2.shape[1]):
            line = _draw(ax[2], t, f2[:, k], what="f2c", label=f"f₂[{k}]")
            ref = f2r[:, k] if f2r is not None and f2r.shape[1] == f2.shape[1] else None
            _draw(ax[2], t, ref, "--", what="f2c_ref", color=None if line is None else line.get_color(), label=f"f₂,ref[{k}]")
    ax[0].set_title("contact force fᶜ, the robot on the environment (world axes, at the contact point); separation shaded", fontsize=9)
    ax[0].set_ylabel("force (N)")
    ax[1].set_ylabel("torque (N·m)")
    ax[2].set_ylabel("constraint force (N | N·m)")
    ax[2].set_xlabel("time (s)")
    for a in ax:
        _shade_separation(a, t, sep)
        _legend(a, fontsize=7, ncol=3)
    written.append(figs.save(fig, "contact_force.png"))
    return written


# --- joints against their limits ------------------------------------------------------------

def _list(meta: Any, key: str, n: int) -> Optional[list[Any]]:
    """``meta[key]`` when it is a list of ``n`` entries, else None."""
    v = meta.get(key) if isinstance(meta, dict) else None
    return v if isinstance(v, list) and len(v) == n else None


def _number(values: Optional[list[Any]], i: int) -> Optional[float]:
    if values is None:
        return None
    v = values[i]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    v = float(v)
    return v if abs(v) <= _HUGE else None


def _joint_topics(log: Log) -> List[str]:
    return [t for t in log.topics if t.endswith("/joint_states") and len(t) > len("/joint_states")]


def _joints(figs: _Figures, log: Log, chains: Optional[Dict[str, Any]]) -> List[Path]:
    plt = figs.plt
    written = []
    for topic in _joint_topics(log):
        chain = topic[1:-len("/joint_states")]
        js = _Topic(log, topic)
        t = js.t
        q = js.get("position", 0, MAX_JOINTS)
        meta = (chains or {}).get(chain, {}) if isinstance(chains, dict) else {}
        meta = meta.get("joints", {}) if isinstance(meta, dict) else {}
        if q is not None:
            n = q.shape[1]
        else:
            # No usable positions (null in some message): the chain's figure says so, one
            # row per joint of its metadata.
            listed = meta.get("name") if isinstance(meta, dict) else None
            n = len(listed) if isinstance(listed, list) and 1 <= len(listed) <= MAX_JOINTS else 1
        names = [str(x) for x in (_list(meta, "name", n) or [f"joint {i}" for i in range(n)])]
        kinds = _list(meta, "kind", n) or ["revolute"] * n
        columns = [("position", q)]
        for key, what in (("velocity", "velocity"), ("effort", "effort")):
            x = js.get(key, 0, MAX_JOINTS)
            x = x if x is not None and x.shape[1] == n else None
            if x is not None:
                columns.append((what, x))
            elif key in js.fields and np.size(js.fields[key]):
                columns.append((what, None))
        titles = {"position": "position", "velocity": "velocity", "effort": "torque / force"}
        if n > _JOINT_ROWS:
            fig, ax = plt.subplots(len(columns), 1, sharex=True, figsize=(10, 3 * len(columns) + 1), squeeze=False)
            for c, (what, x) in enumerate(columns):
                a = ax[c, 0]
                for i in range(n):
                    _draw(a, t, None if x is None else x[:, i], what=what, lw=0.8)
                a.set_ylabel(f"{titles[what]} (SI)", fontsize=8)
                a.set_title(f"{titles[what]} of all {n} joints (limits not drawn above {_JOINT_ROWS} joints)", fontsize=9)
            ax[-1, 0].set_xlabel("time (s)")
        else:
            fig, ax = plt.subplots(n, len(columns), sharex=True, figsize=(4.2 * len(columns), 1.5 * n + 1.2), squeeze=False)
            for i in range(n):
                unit = "m" if kinds[i] == "prismatic" else "rad"
                for c, (what, x) in enumerate(columns):
                    a = ax[i, c]
                    _draw(a, t, None if x is None else x[:, i], what=what, lw=1.0)
                    if what == "position":
                        _limit_lines(a, _number(_list(meta, "lower", n), i), _number(_list(meta, "upper", n), i), "limit")
                        a.set_ylabel(f"{names[i]}\n({unit})", fontsize=8)
                    elif what == "velocity":
                        v = _number(_list(meta, "velocity", n), i)
                        _limit_lines(a, -v if v is not None else None, v, "limit")
                        a.set_ylabel(f"({unit}/s)", fontsize=8)
                    else:
                        e = _number(_list(meta, "effort", n), i)
                        _limit_lines(a, -e if e is not None else None, e, "limit")
                        a.set_ylabel("(N)" if unit == "m" else "(N·m)", fontsize=8)
                    a.tick_params(labelsize=7)
                    if i == 0:
                        a.set_title(titles[what] + " (red dashed: limits)", fontsize=9)
                    if i == n - 1:
                        a.set_xlabel("time (s)")
        fig.suptitle(f"{chain}: joints against their limits", fontsize=11)
        written.append(figs.save(fig, f"joints_{chain.replace('/', '_')}.png"))
    return written


# --- the scene ------------------------------------------------------------------------------

def _rotation(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat / max(np.linalg.norm(quat), _EPS)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _frame(tf: _Topic, name: str, k: int) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """The pose of frame ``name`` in message ``k`` of ``/tf``, or None (missing, or not finite)."""
    p = tf.get(f"transforms.{name}.translation", 3)
    r = tf.get(f"transforms.{name}.rotation", 4)
    if p is None or r is None or k >= len(p) or not (np.all(np.isfinite(p[k])) and np.all(np.isfinite(r[k]))):
        return None
    return p[k], _rotation(r[k])


def _vector3(x: Any, default: Sequence[float]) -> Optional[np.ndarray]:
    """A box's size or centre: three numbers within ±``_HUGE``, else None."""
    try:
        v = np.asarray(default if x is None else x, dtype=float)
    except (TypeError, ValueError):
        return None
    return v if v.shape == (3,) and np.all(np.abs(v) <= _HUGE) else None


def _scene(figs: _Figures, log: Log, chains: Optional[Dict[str, Any]], times: Optional[Sequence[float]]) -> List[Path]:
    plt = figs.plt
    if "/tf" not in log or not isinstance(chains, dict) or not chains:
        return []
    tf = _Topic(log, "/tf")
    if not any(k.endswith(".translation") for k in tf.fields):
        return []
    t = tf.t
    finite = np.flatnonzero(np.isfinite(t))
    if finite.size == 0:
        return []
    t0, t1 = t[finite[0]], t[finite[-1]]
    chosen = list(np.linspace(t0, t1, 4)) if times is None else list(times)
    tt = np.where(np.isfinite(t), t, np.inf)
    index = [int(np.argmin(np.abs(tt - s))) for s in chosen]
    boxes = _meta_json(log, "boxes")
    boxes = [b for b in boxes if isinstance(b, dict)] if isinstance(boxes, list) else []
    from mpl_toolkits.mplot3d import Axes3D  # type: ignore[import-untyped]  # noqa: F401  (registers the 3-D projection)

    fig = plt.figure(figsize=(4.2 * len(index), 4.6))
    colors = ["tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:gray"]
    points_all = []
    axes = []
    for j, k in enumerate(index):
        ax = fig.add_subplot(1, len(index), j + 1, projection="3d")
        axes.append(ax)
        for c, (name, chain) in enumerate(sorted(chains.items())):
            if not isinstance(chain, dict):
                continue
            frames, bodies = chain.get("frames", []), chain.get("frame_body", [])
            if not (isinstance(frames, list) and isinstance(bodies, list) and len(frames) == len(bodies)):
                continue
            frames = [str(f) for f in frames]
            bodies = [b if isinstance(b, (int, str)) and not isinstance(b, bool) else None for b in bodies]
            poses = [_frame(tf, f, k) for f in frames]
            anchor = {}
            spine = []
            for f, b, pose in zip(frames, bodies, poses):
                if pose is None:
                    continue
                if b not in anchor:
                    anchor[b] = pose[0]
                    spine.append(pose[0])
            color = colors[c % len(colors)]
            if spine:
                sp = np.array(spine)
                ax.plot(sp[:, 0], sp[:, 1], sp[:, 2], "-o", color=color, ms=3, lw=2, label=str(name) if j == 0 else None)
                points_all.append(sp)
            for f, b, pose in zip(frames, bodies, poses):
                if pose is not None and b in anchor and not np.array_equal(pose[0], anchor[b]):
                    seg = np.array([anchor[b], pose[0]])
                    ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], "-", color=color, lw=1)
                    points_all.append(seg)
            tool = poses[-1] if poses else None
            if tool is not None:
                p, r = tool
                for axis, col in zip(range(3), ("r", "g", "b")):
                    e = np.array([p, p + 0.06 * r[:, axis]])
                    ax.plot(e[:, 0], e[:, 1], e[:, 2], "-", color=col, lw=1.5)
        for box in boxes:
            pose = _frame(tf, str(box.get("frame", "")), k)
            size = _vector3(box.get("size"), [0.1, 0.1, 0.1])
            center = _vector3(box.get("center"), [0.0, 0.0, 0.0])
            if pose is None or size is None or center is None:
                continue
            p, r = pose
            half = size / 2
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half + center
            world = corners @ r.T + p
            if not np.all(np.abs(world) <= _HUGE):
                continue
            points_all.append(world)
            for a in range(8):
                for b in range(a + 1, 8):
                    if bin(a ^ b).count("1") == 1:
                        seg = world[[a, b]]
                        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], "-", color="tab:orange", lw=1.2)
        ax.set_title(f"t = {t[k]:.2f} s", fontsize=10)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.set_zlabel("z (m)", fontsize=8)
        ax.tick_params(labelsize=6)
    if points_all:
        pts = np.vstack(points_all)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        mid, span = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 0.05) * 1.05
        for ax in axes:
            ax.set_xlim(mid[0] - span, mid[0] + span)
            ax.set_ylim(mid[1] - span, mid[1] + span)
            ax.set_zlim(mid[2] - span, mid[2] + span)
            ax.set_box_aspect((1, 1, 1))
    if axes:
        _legend(axes[0], fontsize=7, loc="upper left")
    fig.suptitle("the scene (link frames joined body to body; tool frames as x/y/z = red/green/blue)", fontsize=10)
    return [figs.save(fig, "scene.png")]


def _check_dpi(who: str, dpi: Any) -> None:
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise ValueError(f"{who}: dpi: expected an integer from {DPI_RANGE[0]} to {DPI_RANGE[1]}, got {dpi!r}")


def _check_limits(log: Log, chains: Any, times: Optional[Sequence[float]], dpi: Any) -> None:
    """Refuse, before anything is drawn, a log or arguments beyond the plots' limits."""
    _check_dpi("plot_log", dpi)
    if times is not None:
        times = list(times)
        if not 1 <= len(times) <= MAX_SNAPSHOTS:
            raise ValueError(f"plot_log: times: expected 1 to {MAX_SNAPSHOTS} snapshot times, got {len(times)}")
        for x in times:
            try:
                ok = bool(np.isfinite(float(x)))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"plot_log: times: expected finite numbers (s), got {x!r}")
    topics = _joint_topics(log)
    if len(topics) > MAX_CHAINS:
        raise ValueError(f"plot_log: the log has {len(topics)} chains with joint states (/<chain>/joint_states); the plots draw at most {MAX_CHAINS}")
    for prefix in ("/contact_wrench/", "/grasp/"):
        arms = _arms(log, prefix)
        if len(arms) > MAX_CHAINS:
            raise ValueError(f"plot_log: the log has {len(arms)} {prefix}<arm> topics; the plots draw at most {MAX_CHAINS}")
    for topic in topics:
        q = log.channels[topic].get("position")
        n = int(np.shape(q)[1]) if q is not None and np.ndim(q) == 2 else 1
        if n > MAX_JOINTS:
            raise ValueError(f"plot_log: chain '{topic[1:-len('/joint_states')]}' has {n} joints; the plots draw at most {MAX_JOINTS} per chain")
    if isinstance(chains, dict):
        if len(chains) > MAX_CHAINS:
            raise ValueError(f"plot_log: the log's metadata describes {len(chains)} chains; the plots draw at most {MAX_CHAINS}")
        for name, chain in chains.items():
            frames = chain.get("frames") if isinstance(chain, dict) else None
            if isinstance(frames, list) and len(frames) > MAX_FRAMES:
                raise ValueError(f"plot_log: chain '{name}' has {len(frames)} link frames; the scene draws at most {MAX_FRAMES} per chain")
            joints = chain.get("joints") if isinstance(chain, dict) else None
            names = joints.get("name") if isinstance(joints, dict) else None
            if isinstance(names, list) and len(names) > MAX_JOINTS:
                raise ValueError(f"plot_log: chain '{name}' has {len(names)} joints; the plots draw at most {MAX_JOINTS} per chain")
    boxes = _meta_json(log, "boxes")
    if isinstance(boxes, list) and len(boxes) > MAX_BOXES:
        raise ValueError(f"plot_log: the log's metadata has {len(boxes)} boxes; the scene draws at most {MAX_BOXES}")


# --- entry points -------------------------------------------------------------------------

def default_out(log_path: Union[str, Path]) -> Path:
    """Where ``plot_log`` writes by default: ``<log stem>_plots`` beside the log
    (``run.mcap`` → ``run_plots/``; ``run.mcap.partial`` → ``run_plots/``)."""
    p = Path(log_path)
    name = p.name
    for suffix in (".partial", ".recovered", ".mcap"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
    return p.with_name(f"{name or 'log'}_plots")


def plot_log(log: Union[str, Path, Log], out: Union[str, Path, None] = None, *,
             times: Optional[Sequence[float]] = None, dpi: int = 110) -> List[Path]:
    """Write the PNG plots of a log (a path, or a :class:`chaindyn.Log` with ``out`` given) into
    ``out`` (created if needed; default ``<log stem>_plots/`` beside the log) and return their
    paths. ``times`` (s) chooses the scene snapshots (default: four, from start to end).

    Raises ValueError for a file that is not a chaindyn log or a log beyond the plots' limits
    (see the module's documentation: ``MAX_CHAINS``, ``MAX_JOINTS``, …), OSError naming the
    file that cannot be written, and ModuleNotFoundError naming the ``plot`` extra when
    matplotlib is missing."""
    plt = _pyplot()
    if isinstance(log, Log):
        if out is None:
            raise ValueError("plot_log: give `out` when passing a Log rather than a path")
        data = log
    else:
        data = read_log(log)
        if out is None:
            out = default_out(log)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"plot_log: '{out}' exists and is not a folder")
    chains = _meta_json(data, "chains")
    _check_limits(data, chains, times, dpi)
    out.mkdir(parents=True, exist_ok=True)
    figs = _Figures(plt, out, int(dpi))
    written: List[Path] = []
    if "/tracking_error" in data:
        written += _dual_arm(figs, data)
    elif "/contact/errors" in data:
        written += _contact(figs, data)
    else:
        raise ValueError("plot_log: not a chaindyn simulation log (no /tracking_error or /contact/errors topic)")
    written += _joints(figs, data, chains)
    written += _scene(figs, data, chains, times)
    return written


def _axes_of(names: List[str]) -> List[str]:
    """The axis columns of a sweep's table: those between ``variant`` and the run's figures."""
    if "variant" not in names or "steps" not in names:
        raise ValueError("plot_sweep: not a chaindyn sweep table (no variant / steps columns)")
    return names[names.index("variant") + 1 : names.index("steps")]


def _not_ok_label(status: List[str], failed_checks: Any) -> str:
    """The legend of the runs that are not ``ok`` (masked out of the plots' value scale): their
    statuses with counts, and the checks that failed when the table has ``failed_checks``;
    empty when every run is ok."""
    counts: Dict[str, int] = {}
    for v in status:
        if v != "ok":
            counts[v] = counts.get(v, 0) + 1
    if not counts:
        return ""
    text = "not ok, not on the scale: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    if isinstance(failed_checks, (list, np.ndarray)) and len(failed_checks) == len(status):
        checks: Dict[str, int] = {}
        for v, st in zip(failed_checks, status):
            if st != "ok" and isinstance(v, str):
                for c in filter(None, (p.strip() for p in v.split(","))):
                    checks[c] = checks.get(c, 0) + 1
        if checks:
            top = sorted(checks.items(), key=lambda kv: (-kv[1], kv[0]))
            shown = ", ".join(f"{k} ×{n}" for k, n in top[:4]) + (", …" if len(top) > 4 else "")
            text += f" (failed checks: {shown})"
    import textwrap

    return "\n".join(textwrap.wrap(text, 100))


def _title(ax: Any, text: str, width: int = 60) -> None:
    """A title wrapped to lines of at most ``width`` characters (a long metric or axis name
    would run past the figure's edges)."""
    import textwrap

    ax.set_title("\n".join(textwrap.wrap(text, width)) or text, fontsize=10)


def _norm(values: np.ndarray) -> Any:
    """A log colour scale for positive values spanning more than two decades, else linear."""
    from matplotlib.colors import LogNorm, Normalize

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size and v.min() > 0 and v.max() / v.min() > 100:
        return LogNorm(vmin=float(v.min()), vmax=float(v.max()))
    return Normalize(vmin=float(v.min()), vmax=float(v.max())) if v.size else Normalize()


def _plain_ticks() -> Any:
    """Tick labels as ``%.3g`` numbers: no offset or exponent drawn apart from the ticks."""
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _pos: f"{v:.3g}")


def _colorbar(fig: Any, mappable: Any, ax: Any, label: str, norm: Any) -> Any:
    """A colour bar with plain tick labels (``%.3g``: no offset or exponent drawn above the
    bar, where it ran into the title)."""
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import FuncFormatter

    bar = fig.colorbar(mappable, ax=ax, label=label)
    bar.ax.yaxis.set_major_formatter(_plain_ticks())
    if isinstance(norm, LogNorm):
        bar.ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: ""))
    return bar


def plot_sweep(folder: Union[str, Path], metric: str = "max_pose_error_m", *, x: Optional[str] = None,
               y: Optional[str] = None, lines: bool = False, out: Union[str, Path, None] = None,
               dpi: int = 110) -> Path:
    """Plot the figure ``metric`` of a sweep (its folder, or its ``results.parquet``) over the
    axis ``x`` (default: the first axis), as lines, one per combination of the other axes' values
    (a sweep of one axis, or ``lines=True``); or as a heatmap over the axes ``x`` and ``y``
    (default: the next axis), the mean over any further axis. Rows that are not ``ok`` are
    left out of the value scale: hatched, or grey crosses, with a legend. A random sweep's
    values, which fill no grid, are scattered.
    Writes ``<out>/<metric>[_<x>[_<y>]].png`` (default ``out``: ``<folder>/plots``) and returns
    its path. ValueError for an unknown metric or axis, or a table that is not a sweep's."""
    from ._chaindyn import _read_results

    _check_dpi("plot_sweep", dpi)
    plt = _pyplot()
    path = Path(folder)
    table = path / "results.parquet" if path.is_dir() else path
    names, cols = _read_results(str(table))
    axes = _axes_of(names)
    if metric not in cols or metric in axes or metric in ("variant", "status", "error"):
        figures = [n for n in names if n not in axes and isinstance(cols[n], np.ndarray) and n != "variant"]
        raise ValueError(f"plot_sweep: {metric!r} is not a figure of the table; it has {', '.join(figures)}")
    value = np.asarray(cols[metric], dtype=float)
    if not axes:
        raise ValueError("plot_sweep: the sweep has no axis (a single variant)")
    for k in (x, y):
        if k is not None and k not in axes:
            raise ValueError(f"plot_sweep: {k!r} is not an axis of the sweep; its axes are {', '.join(axes)}")
    x = x or axes[0]
    if lines and y is not None:
        raise ValueError("plot_sweep: lines=True draws one axis; give x, not y")
    if y is None and not lines and len(axes) >= 2:
        y = next(a for a in axes if a != x)
    if y == x:
        raise ValueError("plot_sweep: x and y are the same axis")
    status = [str(v) for v in cols["status"]]
    ok = np.array([v == "ok" for v in status], dtype=bool)
    shown = np.where(ok, value, np.nan)  # only the runs that are ok enter the colour scale
    masked_label = _not_ok_label(status, cols.get("failed_checks"))
    out_dir = Path(out) if out is not None else (table.parent / "plots")
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = _Figures(plt, out_dir, dpi)

    def column(name: str) -> np.ndarray:
        c = cols[name]
        return np.asarray(c) if isinstance(c, np.ndarray) else np.asarray(c, dtype=object)

    xs = column(x)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if y is None:
        others = [a for a in axes if a != x]
        keys = [tuple(column(a)[i] for a in others) for i in range(len(xs))]
        for key in sorted(set(keys), key=str):
            sel = np.array([k == key for k in keys])
            good = sel & ok
            order = np.argsort(xs[good], kind="stable")
            label = ", ".join(f"{a} = {v}" for a, v in zip(others, key)) or None
            ax.plot(xs[good][order], value[good][order], marker="o", ms=3, label=label)
        if masked_label:
            # Not on the value scale: grey crosses on a strip along the bottom of the axes.
            strip = ax.get_xaxis_transform()
            ax.plot(xs[~ok], np.full(int(np.count_nonzero(~ok)), 0.03), ls="none", marker="x", ms=8, color="0.45", transform=strip, label=masked_label, clip_on=False)
        if len(set(keys)) > 1 or masked_label:
            ax.legend(fontsize=7)
        ax.yaxis.set_major_formatter(_plain_ticks())
        ax.set_xlabel(x)
        ax.set_ylabel(metric)
        _title(ax, f"{metric} over {x}")
        name = f"{metric}_{x}.png"
    else:
        ys = column(y)
        ux, uy = np.unique(xs), np.unique(ys)
        import matplotlib.patches as mpatches

        hatch: Dict[str, Any] = {"facecolor": "0.85", "edgecolor": "0.45", "hatch": "///", "lw": 0}
        scattered = len(ux) * len(uy) > len(xs) or len(ux) > 200 or len(uy) > 200
        if scattered:
            norm = _norm(shown)
            sc = ax.scatter(xs[ok], ys[ok], c=value[ok], cmap="viridis", norm=norm)
            if masked_label:
                ax.scatter(xs[~ok], ys[~ok], marker="x", color="0.45", label=masked_label)
            _colorbar(fig, sc, ax, metric, norm)
        else:
            grid = np.full((len(uy), len(ux)), np.nan)
            masked = np.zeros_like(grid, dtype=bool)
            for i, j in np.ndindex(grid.shape):
                sel = (ys == uy[i]) & (xs == ux[j])
                if sel.any():
                    # A cell with any run that is not ok is left out of the scale (its mean
                    # would pass off the runs that failed as the ones that did not).
                    masked[i, j] = bool((~ok[sel]).any())
                    if not masked[i, j] and np.isfinite(value[sel]).any():
                        grid[i, j] = np.nanmean(value[sel])
            norm = _norm(grid)
            im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap="viridis", norm=norm)
            ax.set_xticks(range(len(ux)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ux], rotation=45)
            ax.set_yticks(range(len(uy)), [f"{v:g}" if isinstance(v, float) else str(v) for v in uy])
            for i, j in zip(*np.nonzero(masked)):
                ax.add_patch(mpatches.Rectangle((j - 0.5, i - 0.5), 1, 1, **hatch))
            _colorbar(fig, im, ax, metric + (" (mean over the other axes)" if len(axes) > 2 else ""), norm)
        if masked_label:
            handles = None if scattered else [mpatches.Patch(label=masked_label, **hatch)]
            ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.2), frameon=False)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        _title(ax, f"{metric} over {x} and {y}")
        name = f"{metric}_{x}_{y}.png"
    return figs.save(fig, name.replace("/", "_"))


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``chaindyn plot LOG [--out DIR] [--times T1,T2,…]``: prints the files it wrote."""
    parser = argparse.ArgumentParser(prog="chaindyn plot", description="PNG plots of a chaindyn log, or of a sweep's results.")
    parser.add_argument("log", help="an MCAP log written by chaindyn simulate (finished or .partial), or a sweep's folder")
    parser.add_argument("--metric", default="max_pose_error_m", help="sweeps: the figure to plot (a column of results.parquet)")
    parser.add_argument("--x", help="sweeps: the axis along x (default: the first)")
    parser.add_argument("--y", help="sweeps: a second axis, for a heatmap (default: the second, if any)")
    parser.add_argument("--lines", action="store_true", help="sweeps: lines over --x, one per value of the other axes, rather than a heatmap")
    parser.add_argument("--out", help="folder for the PNGs (created; default <log stem>_plots/ beside the log)")
    parser.add_argument("--times", help="comma-separated times (s) of the scene snapshots")
    parser.add_argument("--dpi", type=int, default=110)
    args = parser.parse_args(argv)
    try:
        if Path(args.log).is_dir() or args.log.endswith(".parquet"):
            print(plot_sweep(args.log, args.metric, x=args.x, y=args.y, lines=args.lines, out=args.out, dpi=args.dpi))
            return 0
        times = [float(x) for x in args.times.split(",")] if args.times else None
        for p in plot_log(args.log, args.out, times=times, dpi=args.dpi):
            print(p)
    except (ValueError, OSError, ModuleNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
