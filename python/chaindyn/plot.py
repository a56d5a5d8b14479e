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
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .log import Log, read_log

__all__ = ["plot_log", "main"]

_EPS = 1e-16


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
        path = self.out / name
        fig.tight_layout()
        fig.savefig(path, dpi=self.dpi)
        self.plt.close(fig)
        return path


def _meta_json(log: Log, key: str) -> Any:
    text = log.metadata.get("chaindyn", {}).get(key)
    if not text:
        return None
    try:
        return json.loads(text)
    except ValueError:
        return None


def _limit_lines(ax: Any, lo: Optional[float], hi: Optional[float], label: str) -> None:
    """Dashed red lines at the finite limits."""
    drawn = False
    for v in (lo, hi):
        if v is not None and np.isfinite(v):
            ax.axhline(v, color="tab:red", ls="--", lw=0.9, label=None if drawn else label)
            drawn = True


# --- two-arm logs -------------------------------------------------------------------------

def _dual_arm(figs: _Figures, log: Log) -> List[Path]:
    plt = figs.plt
    written = []
    te = log["/tracking_error"]
    t = te["log_time"]
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    ax[0].semilogy(t, np.maximum(te["position_norm"], _EPS))
    ax[0].set_ylabel("position error (m)")
    ax[1].semilogy(t, np.maximum(te["angle_deg"], _EPS))
    ax[1].set_ylabel("orientation error (deg)")
    ax[1].set_xlabel("time (s)")
    ax[0].set_title("object pose error against its reference")
    written.append(figs.save(fig, "object_error.png"))

    w = log["/internal_wrench"]
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    for k, name in enumerate("xyz"):
        ax[0].plot(w["log_time"], w["force"][:, k], label=f"ε f{name}")
        ax[0].plot(w["log_time"], w["force_ref"][:, k], "--", color=ax[0].lines[-1].get_color(), label=f"ε_d f{name}")
        ax[1].plot(w["log_time"], w["torque"][:, k], label=f"ε n{name}")
        ax[1].plot(w["log_time"], w["torque_ref"][:, k], "--", color=ax[1].lines[-1].get_color(), label=f"ε_d n{name}")
    ax[0].set_ylabel("force (N)")
    ax[1].set_ylabel("torque (N·m)")
    ax[1].set_xlabel("time (s)")
    ax[0].legend(ncol=3, fontsize=7)
    ax[1].legend(ncol=3, fontsize=7)
    ax[0].set_title("internal wrench ε against ε_d (world axes, at the centre of mass)")
    written.append(figs.save(fig, "internal_wrench.png"))

    arms = sorted(t.split("/", 2)[2] for t in log.topics if t.startswith("/contact_wrench/"))
    if arms:
        fig, ax = plt.subplots(2, len(arms), sharex=True, figsize=(5 * len(arms), 5), squeeze=False)
        for col, arm in enumerate(arms):
            c = log[f"/contact_wrench/{arm}"]
            for k, name in enumerate("xyz"):
                ax[0, col].plot(c["log_time"], c["force"][:, k], label=f"f{name}")
                ax[1, col].plot(c["log_time"], c["torque"][:, k], label=f"n{name}")
            ax[0, col].set_title(f"{arm}: wrench on the object (world axes)")
            ax[0, col].set_ylabel("force (N)")
            ax[1, col].set_ylabel("torque (N·m)")
            ax[1, col].set_xlabel("time (s)")
            ax[0, col].legend(fontsize=7)
            ax[1, col].legend(fontsize=7)
        written.append(figs.save(fig, "contact_wrenches.png"))

    grasps = sorted(t.split("/", 2)[2] for t in log.topics if t.startswith("/grasp/"))
    if grasps:
        fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
        for arm in grasps:
            g = log[f"/grasp/{arm}"]
            line = ax[0].plot(g["log_time"], g["margin"], label=arm)[0]
            lost = np.asarray(g["margin"]) < 0
            if np.any(lost):
                ax[0].plot(g["log_time"][lost], g["margin"][lost], ".", ms=2, color=line.get_color())
            ax[1].plot(g["log_time"], g["normal_force"], label=f"{arm} normal force", color=line.get_color())
        ax[0].axhline(0.0, color="tab:red", ls="--", lw=0.9, label="edge of the contact (below: lost)")
        ax[0].set_ylabel("grasp margin (1)")
        ax[0].set_title("grasp margins against their contact models (dots: the grasp cannot hold)")
        ax[0].legend(fontsize=7)
        ax[1].set_ylabel("normal force (N)")
        ax[1].set_xlabel("time (s)")
        ax[1].legend(fontsize=7)
        written.append(figs.save(fig, "grasp_margins.png"))

    ce = log["/closure_error"]
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 4.5))
    ax[0].semilogy(ce["log_time"], np.maximum(np.linalg.norm(ce["linear"], axis=1), 1e-18), label="position (m)")
    ax[0].semilogy(ce["log_time"], np.maximum(np.linalg.norm(ce["angular"], axis=1), 1e-18), label="orientation (rad)")
    ax[0].set_ylabel("closure error (m, rad)")
    ax[0].legend(fontsize=7)
    ax[0].set_title("closure error removed by the projection at each step")
    if "/energy" in log:
        e = log["/energy"]
        ax[1].plot(e["log_time"], e["total"])
        ax[1].set_ylabel("total energy (J)")
    ax[1].set_xlabel("time (s)")
    written.append(figs.save(fig, "closure_error.png"))
    return written


# --- contact logs -------------------------------------------------------------------------

def _shade_separation(ax: Any, t: np.ndarray, separated: Optional[np.ndarray]) -> None:
    if separated is None or not np.any(separated > 0.5):
        return
    s = separated > 0.5
    edges = np.flatnonzero(np.diff(np.r_[0, s.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="tab:orange", alpha=0.2, lw=0)


def _contact(figs: _Figures, log: Log) -> List[Path]:
    plt = figs.plt
    written = []
    er = log["/contact/errors"]
    t = er["log_time"]
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    me = np.atleast_2d(er["motion_error"].T).T
    for k in range(me.shape[1]):
        ax[0].plot(t, me[:, k], label=f"e₁[{k}]")
    ax[0].set_ylabel("motion error (m | rad)")
    ax[0].set_title("errors in the motion and force coordinates of the contact")
    ax[0].legend(fontsize=7, ncol=3)
    fe = np.atleast_2d(er["force_error"].T).T
    for k in range(fe.shape[1]):
        ax[1].plot(t, fe[:, k], label=f"e₂[{k}]")
    ax[1].set_ylabel("force error (N | N·m)")
    ax[1].legend(fontsize=7, ncol=3)
    ax[2].semilogy(t, np.maximum(np.abs(er["drift"]), 1e-18))
    ax[2].set_ylabel("contact drift (m)")
    ax[2].set_xlabel("time (s)")
    written.append(figs.save(fig, "contact_errors.png"))

    f = log["/contact/force"]
    t = f["log_time"]
    sep = f.get("separated")
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    for k, name in enumerate("xyz"):
        ax[0].plot(t, f["force"][:, k], label=f"f{name}")
        ax[1].plot(t, f["torque"][:, k], label=f"n{name}")
    f2 = np.atleast_2d(f["f2c"].T).T
    f2r = np.atleast_2d(f["f2c_ref"].T).T
    for k in range(f2.shape[1]):
        ax[2].plot(t, f2[:, k], label=f"f₂[{k}]")
        ax[2].plot(t, f2r[:, k], "--", color=ax[2].lines[-1].get_color(), label=f"f₂,ref[{k}]")
    ax[0].set_title("contact force fᶜ, the robot on the environment (world axes, at the contact point); separation shaded", fontsize=9)
    ax[0].set_ylabel("force (N)")
    ax[1].set_ylabel("torque (N·m)")
    ax[2].set_ylabel("constraint force (N | N·m)")
    ax[2].set_xlabel("time (s)")
    for a in ax:
        _shade_separation(a, t, sep)
        a.legend(fontsize=7, ncol=3)
    written.append(figs.save(fig, "contact_force.png"))
    return written


# --- joints against their limits ------------------------------------------------------------

def _joints(figs: _Figures, log: Log, chains: Optional[Dict[str, Any]]) -> List[Path]:
    plt = figs.plt
    written = []
    topics = [t for t in log.topics if t.endswith("/joint_states")]
    for topic in topics:
        chain = topic[1:-len("/joint_states")]
        js = log[topic]
        t = js["log_time"]
        q = np.atleast_2d(js["position"].T).T
        n = q.shape[1]
        meta = (chains or {}).get(chain, {}).get("joints", {})
        names = meta.get("name") or [f"joint {i}" for i in range(n)]
        kinds = meta.get("kind") or ["revolute"] * n

        def lim(key: str, i: int) -> Optional[float]:
            values = meta.get(key)
            if not values or values[i] is None:
                return None
            return float(values[i])

        qd = js.get("velocity")
        tau = js.get("effort")
        columns = [("position", q)]
        if qd is not None and qd.size:
            columns.append(("velocity", np.atleast_2d(qd.T).T))
        if tau is not None and tau.size:
            columns.append(("effort", np.atleast_2d(tau.T).T))
        fig, ax = plt.subplots(n, len(columns), sharex=True, figsize=(4.2 * len(columns), 1.5 * n + 1.2), squeeze=False)
        for i in range(n):
            unit = "m" if kinds[i] == "prismatic" else "rad"
            for c, (what, x) in enumerate(columns):
                a = ax[i, c]
                a.plot(t, x[:, i], lw=1.0)
                if what == "position":
                    _limit_lines(a, lim("lower", i), lim("upper", i), "limit")
                    a.set_ylabel(f"{names[i]}\n({unit})", fontsize=8)
                elif what == "velocity":
                    v = lim("velocity", i)
                    _limit_lines(a, -v if v is not None else None, v, "limit")
                    a.set_ylabel(f"({unit}/s)", fontsize=8)
                else:
                    e = lim("effort", i)
                    _limit_lines(a, -e if e is not None else None, e, "limit")
                    a.set_ylabel("(N)" if unit == "m" else "(N·m)", fontsize=8)
                a.tick_params(labelsize=7)
                if i == 0:
                    a.set_title({"position": "position", "velocity": "velocity", "effort": "torque / force"}[what]
                                + " (red dashed: limits)", fontsize=9)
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


def _frame(tf: Dict[str, np.ndarray], name: str, k: int) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    p = tf.get(f"transforms.{name}.translation")
    r = tf.get(f"transforms.{name}.rotation")
    if p is None or r is None or k >= len(p):
        return None
    return p[k], _rotation(r[k])


def _scene(figs: _Figures, log: Log, chains: Optional[Dict[str, Any]], times: Optional[Sequence[float]]) -> List[Path]:
    plt = figs.plt
    if "/tf" not in log or not chains:
        return []
    tf = log["/tf"]
    keys = [k for k in tf if k.endswith(".translation")]
    if not keys:
        return []
    t = tf["log_time"]
    chosen = list(np.linspace(t[0], t[-1], 4)) if times is None else list(times)
    index = [int(np.argmin(np.abs(t - s))) for s in chosen]
    boxes = _meta_json(log, "boxes") or []
    from mpl_toolkits.mplot3d import Axes3D  # type: ignore[import-untyped]  # noqa: F401  (registers the 3-D projection)

    fig = plt.figure(figsize=(4.2 * len(index), 4.6))
    colors = ["tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:gray"]
    points_all = []
    axes = []
    for j, k in enumerate(index):
        ax = fig.add_subplot(1, len(index), j + 1, projection="3d")
        axes.append(ax)
        for c, (name, chain) in enumerate(sorted(chains.items())):
            frames, bodies = chain.get("frames", []), chain.get("frame_body", [])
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
                s = np.array(spine)
                ax.plot(s[:, 0], s[:, 1], s[:, 2], "-o", color=color, ms=3, lw=2, label=name if j == 0 else None)
                points_all.append(s)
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
            pose = _frame(tf, box.get("frame", ""), k)
            if pose is None:
                continue
            p, r = pose
            half = np.asarray(box.get("size", [0.1, 0.1, 0.1]), float) / 2
            center = np.asarray(box.get("center", [0.0, 0.0, 0.0]), float)
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half + center
            world = corners @ r.T + p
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
        axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle("the scene (link frames joined body to body; tool frames as x/y/z = red/green/blue)", fontsize=10)
    return [figs.save(fig, "scene.png")]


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

    Raises ValueError for a file that is not a chaindyn log, and ModuleNotFoundError naming the
    ``plot`` extra when matplotlib is missing."""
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
    out.mkdir(parents=True, exist_ok=True)
    figs = _Figures(plt, out, dpi)
    chains = _meta_json(data, "chains")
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


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``chaindyn plot LOG [--out DIR] [--times T1,T2,…]``: prints the files it wrote."""
    parser = argparse.ArgumentParser(prog="chaindyn plot", description="PNG plots of a chaindyn log.")
    parser.add_argument("log", help="an MCAP log written by chaindyn simulate (finished or .partial)")
    parser.add_argument("--out", help="folder for the PNGs (created; default <log stem>_plots/ beside the log)")
    parser.add_argument("--times", help="comma-separated times (s) of the scene snapshots")
    parser.add_argument("--dpi", type=int, default=110)
    args = parser.parse_args(argv)
    try:
        times = [float(x) for x in args.times.split(",")] if args.times else None
        for p in plot_log(args.log, args.out, times=times, dpi=args.dpi):
            print(p)
    except (ValueError, OSError, ModuleNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
