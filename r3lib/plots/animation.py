"""The robot moving: an animation of several motions side by side (paper Fig. 6, animated).

Every motion is drawn as the stick figure of :mod:`r3lib.plots.robot` in one 3D
axes (overlaid, each in its own colour and line style) and in a top view;
the tip leaves a trace.  All motions run on one clock, t from 0 to the
largest t_f; a motion that has arrived stays at its end pose.

:func:`animate` returns a :class:`matplotlib.animation.FuncAnimation` on a
figure not managed by pyplot; :func:`animation_html` turns it into the
self-contained JavaScript player of ``FuncAnimation.to_jshtml`` (frames
embedded as PNG images, no video codec, plays offline).
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..model import Robot
from . import robot as robot_plots

ANIMATION_DPI = 60
"""Resolution of the animation's frames (modest, to keep the HTML small)."""

MAX_FRAMES = 60
"""Most frames :func:`animate` accepts (each is a PNG embedded in the HTML)."""


def _check_motions(motions: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> None:
    if not motions:
        raise ValueError("need at least one motion to animate")
    for name, (t, q) in motions.items():
        t, q = np.asarray(t), np.asarray(q)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError(f"motion {name!r}: t must be strictly increasing with at least 2 times")
        if q.shape != (len(t), 3):
            raise ValueError(f"motion {name!r}: q must have shape ({len(t)}, 3), got {q.shape}")


def sample_motion(t: np.ndarray, q: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Angles (len(times), 3) at ``times`` by linear interpolation; after t_f the end pose."""
    return np.column_stack([np.interp(times, t, q[:, i]) for i in range(3)])


def _scene_limits(robot: Robot, poses: np.ndarray) -> np.ndarray:
    """(3, 2) axis limits enclosing every pose, the pedestal and the floor."""
    pts = robot_plots._scene_points(robot, list(poses))
    return np.column_stack([pts.min(axis=0) - 0.1, pts.max(axis=0) + 0.1])


def _setup_axes(fig: Figure, limits: np.ndarray, top_limits: np.ndarray):
    grid = fig.add_gridspec(1, 2, width_ratios=(1.5, 1.0))
    ax3 = fig.add_subplot(grid[0], projection="3d")
    robot_plots._style_axes(ax3)
    ax3.set_xlim(*limits[0])
    ax3.set_ylim(*limits[1])
    ax3.set_zlim(*limits[2])
    ax3.set_box_aspect(tuple(limits[:, 1] - limits[:, 0]))
    ax3.set_xlabel("x0 [m]")
    ax3.set_ylabel("y0 [m]")
    ax3.set_zlabel("z0 [m]")
    ax3.plot([0, 0], [0, 0], [-robot_plots.PEDESTAL_HEIGHT, 0], color="0.55", linewidth=6, gid="pedestal")
    top = fig.add_subplot(grid[1])
    top.set_xlim(*top_limits[0])
    top.set_ylim(*top_limits[1])
    top.set_aspect("equal", adjustable="box")
    top.set_xlabel("x0 [m]")
    top.set_ylabel("y0 [m]")
    top.set_title("top view", fontsize=9)
    top.grid(alpha=0.3)
    top.plot([0.0], [0.0], "s", color="0.55", ms=8, gid="base_top")
    return ax3, top


def animate(robot: Robot, motions: Mapping[str, tuple[np.ndarray, np.ndarray]],
            styles: Mapping[str, dict] | None = None, frames: int = 40, interval_ms: float = 100.0,
            dpi: int = ANIMATION_DPI) -> FuncAnimation:
    """An animation of the motions {label: (t, q)} (q: (N, 3) joint angles at the times t),
    overlaid in 3D (left) and from above (right), on ``frames`` equidistant times from
    0 to the largest t_f.  ``styles`` maps a label to line keywords (color, linestyle)."""
    _check_motions(motions)
    if not 2 <= int(frames) <= MAX_FRAMES:
        raise ValueError(f"frames must be between 2 and {MAX_FRAMES}, got {frames}")
    styles = styles or {}
    times = np.linspace(0.0, max(float(t[-1]) for t, _ in motions.values()), int(frames))
    samples = {name: sample_motion(np.asarray(t), np.asarray(q), times) for name, (t, q) in motions.items()}
    arms = {name: np.array([robot_plots.arm_points(robot, row) for row in s]) for name, s in samples.items()}
    fig = Figure(figsize=(9.0, 4.2), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    every = np.vstack([a.reshape(-1, 3) for a in arms.values()])[:, :2]
    top_limits = np.column_stack([every.min(axis=0) - 0.1, every.max(axis=0) + 0.1])
    ax3, top = _setup_axes(fig, _scene_limits(robot, np.vstack(list(samples.values()))), top_limits)
    artists = {}
    for name in motions:
        style = {"color": "tab:blue", **styles.get(name, {})}
        line = {"color": style["color"], "linestyle": style.get("linestyle", "-")}
        artists[name] = (
            ax3.plot([], [], [], marker="o", lw=3.0, ms=4, label=name, gid="arm", **line)[0],
            ax3.plot([], [], [], lw=1.0, gid="tip_trace", color=style["color"])[0],
            top.plot([], [], marker="o", lw=2.5, ms=4, gid="arm_top", **line)[0],
            top.plot([], [], lw=1.0, gid="tip_trace_top", color=style["color"])[0],
        )
    ax3.legend(loc="upper left", fontsize=7)
    clock = fig.suptitle("", fontsize=10)

    def update(k: int):
        for name, (arm, trace, arm_top, trace_top) in artists.items():
            a, tips = arms[name][k], arms[name][: k + 1, 2]
            arm.set_data_3d(a[:, 0], a[:, 1], a[:, 2])
            trace.set_data_3d(tips[:, 0], tips[:, 1], tips[:, 2])
            arm_top.set_data(a[:, 0], a[:, 1])
            trace_top.set_data(tips[:, 0], tips[:, 1])
        clock.set_text(f"t = {times[k]:.3f} s")
        return [a for group in artists.values() for a in group] + [clock]

    return FuncAnimation(fig, update, frames=len(times), interval=interval_ms, blit=False)


def animation_html(animation: FuncAnimation) -> str:
    """The self-contained JavaScript player (``to_jshtml``): frames as embedded PNGs."""
    return animation.to_jshtml(default_mode="once")
