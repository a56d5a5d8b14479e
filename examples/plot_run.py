"""Turn a chaindyn log into PNG plots.

    python examples/plot_run.py run.mcap [OUT_DIR]

Writes object_error.png (position and orientation error of the object against its reference),
internal_wrench.png (ε against its reference), contact_wrenches.png (both tools' forces and
torques on the object) and closure_error.png into OUT_DIR (default: beside the log).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import chaindyn  # noqa: E402


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot(log_path, out_dir=None):
    log = chaindyn.read_log(log_path)
    out = Path(out_dir) if out_dir else Path(log_path).parent
    out.mkdir(parents=True, exist_ok=True)
    written = []

    te = log["/tracking_error"]
    t = te["log_time"]
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    ax[0].semilogy(t, np.maximum(te["position_norm"], 1e-16))
    ax[0].set_ylabel("position error (m)")
    ax[1].semilogy(t, np.maximum(te["angle_deg"], 1e-16))
    ax[1].set_ylabel("orientation error (deg)")
    ax[1].set_xlabel("time (s)")
    ax[0].set_title("object pose error")
    written.append(_save(fig, out / "object_error.png"))

    w = log["/internal_wrench"]
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    for k, name in enumerate("xyz"):
        ax[0].plot(w["log_time"], w["force"][:, k], label=f"ε f{name}")
        ax[0].plot(w["log_time"], w["force_ref"][:, k], "--", color=ax[0].lines[-1].get_color(), label=f"ref f{name}")
        ax[1].plot(w["log_time"], w["torque"][:, k], label=f"ε n{name}")
        ax[1].plot(w["log_time"], w["torque_ref"][:, k], "--", color=ax[1].lines[-1].get_color())
    ax[0].set_ylabel("force (N)")
    ax[1].set_ylabel("torque (N m)")
    ax[1].set_xlabel("time (s)")
    ax[0].legend(ncol=3, fontsize=7)
    ax[0].set_title("internal wrench against its reference (world, at the centre of mass)")
    written.append(_save(fig, out / "internal_wrench.png"))

    fig, ax = plt.subplots(2, 2, sharex=True, figsize=(10, 5))
    for col, arm in enumerate(["arm1", "arm2"]):
        c = log[f"/contact_wrench/{arm}"]
        for k, name in enumerate("xyz"):
            ax[0, col].plot(c["log_time"], c["force"][:, k], label=f"f{name}")
            ax[1, col].plot(c["log_time"], c["torque"][:, k], label=f"n{name}")
        ax[0, col].set_title(f"{arm}: wrench on the object")
        ax[0, col].set_ylabel("force (N)")
        ax[1, col].set_ylabel("torque (N m)")
        ax[1, col].set_xlabel("time (s)")
        ax[0, col].legend(fontsize=7)
    written.append(_save(fig, out / "contact_wrenches.png"))

    ce = log["/closure_error"]
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.semilogy(ce["log_time"], np.maximum(ce["norm"], 1e-18))
    ax.set_ylabel("closure error removed per step")
    ax.set_xlabel("time (s)")
    written.append(_save(fig, out / "closure_error.png"))
    return written


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    for p in plot(*sys.argv[1:]):
        print(p)
