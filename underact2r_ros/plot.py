"""Figures in the style of the paper's Fig. 3 (needs the ``plot`` extra: matplotlib)."""

from __future__ import annotations

from .predict import Trajectory

_COLOURS = {"STAGE1A": "#dbe9f6", "STAGE1B": "#fde2c8", "STAGE2": "#dff2d8"}


def plot_trajectory(traj: Trajectory, path: str, title: str = "") -> None:
    """Write a PNG: q1, q2; dq1, dq2; tau against time, stages shaded."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError("--plot needs matplotlib: pip install 'underact2r_ros[plot]'") from exc
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    t = traj.t
    spans, start = [], 0
    for k in range(1, len(t) + 1):
        if k == len(t) or traj.stage[k] != traj.stage[start]:
            spans.append((traj.stage[start], t[start], t[min(k, len(t) - 1)]))
            start = k
    for ax in axes:
        for name, a, b in spans:
            if name in _COLOURS:
                ax.axvspan(a, b, color=_COLOURS[name], lw=0)
        ax.grid(True, alpha=0.3)
    axes[0].plot(t, traj.x[:, 0], label="q1")
    axes[0].plot(t, traj.x[:, 1], label="q2")
    axes[0].set_ylabel("angle (rad)")
    axes[1].plot(t, traj.x[:, 2], label="dq1")
    axes[1].plot(t, traj.x[:, 3], label="dq2")
    axes[1].set_ylabel("velocity (rad/s)")
    axes[2].step(t, traj.tau, where="post", label="tau", color="k")
    axes[2].set_ylabel("torque (N m)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
    names = [n for n in _COLOURS if any(s[0] == n for s in spans)]
    if names:
        axes[0].set_title((title + "  " if title else "") + "shaded: " + ", ".join(names), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
