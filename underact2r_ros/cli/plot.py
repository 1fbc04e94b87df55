"""Figures in the style of the paper's Fig. 3, the open-loop view, and an animation of the arm.

Needs the ``plot`` extra (matplotlib, which brings Pillow for the GIF). Angles in rad,
velocities in rad/s, torques in N·m, times in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from underact2r_ros.core.model import ArmParams, forward_kinematics, held_link2_coupling
from underact2r_ros.core.trajectory import Trajectory

if TYPE_CHECKING:
    from underact2r_ros.identification.fit import Validation

STAGE_COLOURS = {"STAGE1A": "#dbe9f6", "COAST": "#e6dcf5", "STAGE1B": "#fde2c8", "STAGE2": "#dff2d8",
                 "RECOVER": "#f6d5e5", "STOPPING": "#eeeeee"}
STAGE_NAMES = {"STAGE1A": "Stage 1a: place link 2", "COAST": "coast: link 1 throws link 2, link 2 coasts to rest",
               "STAGE1B": "Stage 1b: brake link 1", "STAGE2": "Stage 2: move link 1, link 2 held",
               "RECOVER": "recovery", "STOPPING": "stopping"}


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError("plots need matplotlib: pip install 'underact2r_ros[plot]'") from exc
    return plt


def stage_spans(traj: Trajectory) -> list[tuple[str, float, float]]:
    """(stage, t_start, t_end) runs of the recorded stage names."""
    t, spans, start = traj.t, [], 0
    for k in range(1, len(t) + 1):
        if k == len(t) or traj.stage[k] != traj.stage[start]:
            spans.append((traj.stage[start], float(t[start]), float(t[min(k, len(t) - 1)])))
            start = k
    return spans


def _shade(axes, spans) -> list:
    from matplotlib.patches import Patch

    for ax in axes:
        for name, a, b in spans:
            if name in STAGE_COLOURS:
                ax.axvspan(a, b, color=STAGE_COLOURS[name], lw=0)
        ax.grid(True, alpha=0.3)
    seen = [n for n in STAGE_COLOURS if any(s[0] == n for s in spans)]
    return [Patch(color=STAGE_COLOURS[n], label=STAGE_NAMES[n]) for n in seen]


def _legend(ax, extra=()) -> None:
    # Beside the axes, never over a curve.
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(list(handles) + list(extra), list(labels) + [p.get_label() for p in extra], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)


def plot_trajectory(traj: Trajectory, path: str, title: str = "", arm: ArmParams | None = None,
                    goal: Sequence[float] | None = None, margin: float | None = None) -> None:
    """Write a PNG: q1; q2; velocities; torque; and, given the arm, the coupling torque on link 2 while it
    is held (Stages 1b and 2) against ±(F2 − c) and ±F2. Stages shaded, goal angles dashed."""
    plt = _pyplot()
    panels = 5 if arm is not None else 4
    fig, axes = plt.subplots(panels, 1, sharex=True, figsize=(9, 2.1 * panels + 0.6))
    t, x = traj.t, traj.x
    keys = _shade(axes, stage_spans(traj))
    axes[0].plot(t, x[:, 0], label="q1", color="C0")
    axes[1].plot(t, x[:, 1], label="q2", color="C1")
    if goal is not None:
        # The goal as the same turn the angle ends on (angles are not wrapped: a move may end 2π away from it).
        lines = [goal_line(goal[i], float(x[-1, i])) for i in (0, 1)]
        axes[0].axhline(lines[0], ls="--", color="C0", lw=1, label="q1 goal")
        axes[1].axhline(lines[1], ls="--", color="C1", lw=1, label="q2 goal")
    axes[0].set_ylabel("q1 (rad)")
    axes[1].set_ylabel("q2 (rad)")
    axes[2].plot(t, x[:, 2], label="dq1", color="C0")
    axes[2].plot(t, x[:, 3], label="dq2", color="C1")
    axes[2].set_ylabel("velocity (rad/s)")
    axes[3].step(t, traj.tau, where="post", label="tau", color="k")
    axes[3].set_ylabel("torque (N m)")
    if arm is not None:
        ax = axes[4]
        held = np.array([s in ("STAGE1B", "STAGE2") for s in traj.stage])
        c = np.array([held_link2_coupling(arm, q2, dq1, tau) if h else np.nan
                      for q2, dq1, tau, h in zip(x[:, 1], x[:, 2], traj.tau, held, strict=True)])
        ax.plot(t, c, color="C2", label="coupling on link 2")
        for level, style, name in ((arm.F2, "-", "±F2 (static friction)"),
                                   (arm.F2 - (margin or 0.0), ":", "±(F2 − c)")):
            ax.axhline(level, color="C3", ls=style, lw=1, label=name)
            ax.axhline(-level, color="C3", ls=style, lw=1)
        ax.set_ylim(-1.25 * arm.F2, 1.25 * arm.F2)
        ax.set_ylabel("coupling (N m)")
    axes[-1].set_xlabel("time (s)")
    for k, ax in enumerate(axes):
        _legend(ax, keys if k == 0 else ())
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_open_loop(traj: Trajectory, events: Sequence[tuple[float, int, str]], path: str, title: str) -> None:
    """Write a PNG of an open-loop run: angles, velocities, applied torque, with every stick/slip event
    of each joint marked (▼ stick, ▲ slip) at its located time, on the zero-velocity line where every
    such event happens."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    t, x = traj.t, traj.x
    for j, colour in ((0, "C0"), (1, "C1")):
        axes[0].plot(t, x[:, j], color=colour, label=f"q{j + 1}")
        axes[1].plot(t, x[:, 2 + j], color=colour, label=f"dq{j + 1}")
        for kind, marker in (("stick", "v"), ("slip", "^")):
            te = [e[0] for e in events if e[1] == j and e[2] == kind]
            if te:
                axes[1].plot(te, np.zeros(len(te)), marker, color=colour, ms=7, ls="none",
                             label=f"joint {j + 1} {kind}s")
    axes[2].step(t, traj.tau, where="post", color="k", label="tau applied")
    axes[0].set_ylabel("angle (rad)")
    axes[1].set_ylabel("velocity (rad/s)")
    axes[2].set_ylabel("torque (N m)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _legend(ax)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def goal_line(goal: float, end: float) -> float:
    """The goal angle (rad) shifted by whole turns to the turn of the angle a move ended at."""
    return goal + 2.0 * math.pi * round((end - goal) / (2.0 * math.pi))


def animate_arm(traj: Trajectory, arm: ArmParams, path: str, goal: Sequence[float] | None = None,
                fps: int = 15, max_frames: int = 300) -> int:
    """Write a GIF of the arm moving: both links, the elbow green while stuck and red while sliding,
    the goal pose dashed, the stage and the time. Returns the number of frames."""
    plt = _pyplot()
    from PIL import Image

    t, x = traj.t, traj.x
    n = len(t)
    # Real time where it fits in max_frames at fps, faster otherwise (the clock on the frame says which).
    dt = max((t[-1] - t[0]) / max_frames, 1.0 / fps) if n > 1 else 1.0
    frames = [int(k) for k in np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-12, dt)).clip(0, n - 1))]
    if frames[-1] != n - 1:
        frames.append(n - 1)
    reach = arm.l1 + arm.l2
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.set_xlim(-1.1 * reach, 1.1 * reach)
    ax.set_ylim(-1.1 * reach, 1.1 * reach)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if goal is not None:
        gx, gy = forward_kinematics(arm, *goal)
        ex, ey = arm.l1 * math.cos(goal[0]), arm.l1 * math.sin(goal[0])
        ax.plot([0, ex, gx], [0, ey, gy], "--", color="0.6", lw=1.5, label="goal")
    ax.plot([], [], "-", color="C1", lw=1, alpha=0.6, label="end effector")  # the legend's entry
    ax.legend(loc="lower right", fontsize=8)
    # The axes, grid, labels and legend are drawn once and each frame restores them: redrawing every tick
    # label for every frame took nine tenths of the time.
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    # Drawn in this order on the background: the path, the links, the base over them, the elbow, the text.
    (path_line,) = ax.plot([], [], "-", color="C1", lw=1, alpha=0.6, animated=True)
    (links,) = ax.plot([], [], "-", color="C0", lw=5, solid_capstyle="round", animated=True)
    (base,) = ax.plot([0], [0], "s", color="k", ms=10, animated=True)
    (elbow,) = ax.plot([], [], "o", ms=12, animated=True)
    text = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9, family="monospace",
                   animated=True)
    tips = np.array([forward_kinematics(arm, q1, q2) for q1, q2 in x[:, :2]])
    width, height = fig.canvas.get_width_height()
    images = []
    for k in frames:
        q1, q2, _, dq2 = x[k]
        ex, ey = arm.l1 * math.cos(q1), arm.l1 * math.sin(q1)
        links.set_data([0.0, ex, tips[k, 0]], [0.0, ey, tips[k, 1]])
        path_line.set_data(tips[: k + 1, 0], tips[: k + 1, 1])
        stuck = dq2 == 0.0  # the exact plant holds a stuck joint exactly still
        elbow.set_data([ex], [ey])
        elbow.set_color("#2ca02c" if stuck else "#d62728")
        text.set_text(f"t = {t[k] - t[0]:6.2f} s\n{traj.stage[k]:<9}\nelbow {'stuck' if stuck else 'SLIDING'}")
        fig.canvas.restore_region(background)
        for artist in (path_line, links, base, elbow, text):
            ax.draw_artist(artist)
        rgba = Image.frombuffer("RGBA", (width, height), bytes(fig.canvas.buffer_rgba()), "raw", "RGBA", 0, 1)
        # A frame's own 256-colour palette by octree: five times faster than GIF's default median cut, and the
        # frames look the same side by side.
        images.append(rgba.quantize(colors=256, method=Image.Quantize.FASTOCTREE))
    plt.close(fig)
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return len(frames)


def plot_validation(validations: Sequence[tuple[str, Validation]], path: str, title: str) -> None:
    """Measured joint angles of a held-out excitation against each model's open-loop prediction.
    validations: (label, :class:`~underact2r_ros.identification.fit.Validation`) pairs on the same recording."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    first = validations[0][1]
    t = first.t - first.t[0]
    for i, name in enumerate(("q1", "q2")):
        ax = axes[i]
        ax.plot(t, first.measured[:, i], color="black", lw=1.2, label="measured")
        for label, v in validations:
            ax.plot(t, v.predicted[:, i], lw=1.0, ls="--", label=label)
        ax.set_ylabel(f"{name} (rad)")
        ax.grid(alpha=0.3)
    for label, v in validations:
        axes[2].plot(t, np.abs(v.predicted - v.measured).max(axis=1), lw=1.0, label=label)
    axes[2].set_ylabel("max |error| (rad)")
    axes[2].set_yscale("log")
    axes[2].set_xlabel("t (s)")
    axes[2].grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[2].legend(loc="upper left", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
