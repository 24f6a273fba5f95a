"""Drawings of the Manutec r3 (paper Figs. 1 and 6) with matplotlib's mplot3d.

The robot is drawn as a stick figure from its forward kinematics
(:meth:`r3lib.Robot.elbow_position`, :meth:`r3lib.Robot.tip_position`):
joint 2 sits at the origin of the base frame, arm 2 runs to the elbow
(joint 3), arm 3 runs to the load point (tip).  The height of joint 2 above
the floor does not enter the model (body-data.md), so the pedestal below it
is drawn schematically with height :data:`PEDESTAL_HEIGHT`.

Every ``*_figure`` function returns a new :class:`matplotlib.figure.Figure`
(not managed by pyplot, so nothing leaks and nothing is shown by accident);
the ``draw_*`` and :func:`tip_paths` functions draw into a given 3D axes and
return its figure.  Artists carry a ``gid`` (``"arm"``, ``"pedestal"``,
``"tip_path"``, ``"axis_z0"``, ...) so that tests can find them.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)

from ..model import Robot

PEDESTAL_HEIGHT = 0.6
"""Drawn height of the base column below joint 2 [m] (schematic; not model data)."""

ARM_STYLE = {"color": "tab:blue", "linewidth": 5.0, "alpha": 1.0, "solid_capstyle": "round"}
"""Default style of the arms (any matplotlib Line3D keyword may be overridden)."""

JOINT_COLOR = "0.15"
"""Colour of the joint markers."""

VIEW = {"elev": 22.0, "azim": 25.0}
"""Default camera of the 3D figures (the paper's maneuver is seen from the front right)."""

FIGURE_DPI = 100
"""Resolution of the figures (also used by the notebooks' inline display)."""

POSE_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
"""Colours used in turn by :func:`robot_poses_figure`."""


def arm_points(robot: Robot, q) -> np.ndarray:
    """The 3x3 array of joint 2 (origin), elbow (joint 3) and tip (load point),
    in base coordinates [m], for the angles q (paper Fig. 1)."""
    return np.vstack([np.zeros(3), robot.elbow_position(q), robot.tip_position(q)])


def joint_axes(q) -> dict[str, np.ndarray]:
    """Unit vectors of the joint axes in base coordinates (frames of Fig. 1).

    Joint 1 turns about z0, joint 2 about x1 = Rz(q1) e_x and joint 3 about
    x2 = Rz(q1) Rx(q2) e_x, which is parallel to x1.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (3,):
        raise ValueError(f"q must be an array of 3 joint angles, got shape {q.shape}")
    x1 = np.array([np.cos(q[0]), np.sin(q[0]), 0.0])
    return {"z0": np.array([0.0, 0.0, 1.0]), "x1": x1, "x2": x1.copy()}


def new_axes3d(figsize: tuple[float, float] = (7.0, 5.0)):
    """A new figure with one 3D axes, camera :data:`VIEW`."""
    fig = Figure(figsize=figsize, dpi=FIGURE_DPI, layout="constrained")
    ax = fig.add_subplot(projection="3d")
    _style_axes(ax)
    return fig, ax


def _style_axes(ax) -> None:
    """Camera :data:`VIEW` and light grey panes."""
    ax.view_init(**VIEW)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.97, 0.97, 0.97, 1.0))


def draw_robot(ax, robot: Robot, q, *, pedestal: bool = True, label: str | None = None, **style) -> Figure:
    """Draw the robot at angles q into the 3D axes ``ax``: pedestal, joint 2,
    arm 2, elbow, arm 3 and the load point.  ``style`` overrides
    :data:`ARM_STYLE` (e.g. ``color``, ``alpha``, ``linewidth``)."""
    points = arm_points(robot, q)
    arm_style = {**ARM_STYLE, **style}
    if pedestal:
        ax.plot([0, 0], [0, 0], [-PEDESTAL_HEIGHT, 0], color="0.55", linewidth=7, gid="pedestal",
                solid_capstyle="butt", alpha=arm_style["alpha"])
    ax.plot(*points.T, gid="arm", label=label, **arm_style)
    ax.scatter(*points[:2].T, s=40, color=JOINT_COLOR, depthshade=False, gid="joints", alpha=arm_style["alpha"])
    ax.scatter(*points[2], s=60, marker="o", facecolor="white", edgecolor=arm_style["color"],
               linewidth=2, depthshade=False, gid="tip", alpha=arm_style["alpha"])
    return ax.figure


def _floor(ax, half_width: float = 0.5) -> None:
    """A square on the floor under the pedestal."""
    z = -PEDESTAL_HEIGHT
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * half_width
    ax.plot(corners[:, 0], corners[:, 1], np.full(5, z), color="0.7", linewidth=1, gid="floor")


def _equal_box(ax, points: np.ndarray, margin: float = 0.1) -> None:
    """Axis limits that enclose ``points``, with one common scale on x, y and z
    (the box aspect follows the extents, so lengths are drawn true)."""
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=0.95)
    ax.set_xlabel("x0 [m]")
    ax.set_ylabel("y0 [m]")
    ax.set_zlabel("z0 [m]")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.set_xlabel("x0 [m]")
    ax.set_ylabel("y0 [m]")
    ax.set_zlabel("z0 [m]")


def _scene_points(robot: Robot, poses: Sequence) -> np.ndarray:
    """All points the figure must show: the arms at every pose and the pedestal."""
    base = np.array([[0.0, 0.0, -PEDESTAL_HEIGHT], [0.5, 0.5, -PEDESTAL_HEIGHT], [-0.5, -0.5, -PEDESTAL_HEIGHT]])
    return np.vstack([base] + [arm_points(robot, q) for q in poses])


def robot_poses_figure(robot: Robot, poses: Sequence, labels: Sequence[str]) -> Figure:
    """The robot drawn at several poses (e.g. start q0 and end qf of eq. 27),
    one colour each, the tip labelled with its label."""
    poses = [np.asarray(q, dtype=float) for q in poses]
    if len(poses) != len(labels) or not poses:
        raise ValueError(f"need one label per pose, got {len(poses)} poses and {len(labels)} labels")
    fig, ax = new_axes3d()
    _floor(ax)
    for i, (q, lab) in enumerate(zip(poses, labels)):
        color = POSE_COLORS[i % len(POSE_COLORS)]
        draw_robot(ax, robot, q, pedestal=(i == 0), label=f"{lab}: q = ({q[0]:g}, {q[1]:g}, {q[2]:g})", color=color)
        ax.text(*(robot.tip_position(q) + [0, 0, 0.08]), lab, color=color, fontsize=12, fontweight="bold")
    _equal_box(ax, _scene_points(robot, poses))
    ax.legend(loc="upper left", fontsize=9)
    return fig


def _sample_path(t: np.ndarray, q_of_t: Callable | np.ndarray, times: np.ndarray) -> np.ndarray:
    """q at ``times``: from a callable q(t) or by linear interpolation of rows q[k] at t[k]."""
    if callable(q_of_t):
        return np.array([np.asarray(q_of_t(s), dtype=float).ravel() for s in times])
    q = np.asarray(q_of_t, dtype=float)
    if q.shape != (len(t), 3):
        raise ValueError(f"q_of_t must be a callable or an array of shape ({len(t)}, 3) matching t, got {q.shape}")
    return np.column_stack([np.interp(times, t, q[:, i]) for i in range(3)])


def snapshot_times(t, n: int = 5) -> np.ndarray:
    """The n equidistant snapshot times t0 + i (tf - t0)/(n - 1), i = 0..n-1 (Fig. 6: t = i tf/4)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be a strictly increasing 1D array of at least 2 times")
    if n < 2:
        raise ValueError(f"need at least 2 snapshots (start and end), got n = {n}")
    return np.linspace(t[0], t[-1], n)


def draw_snapshots(ax, robot: Robot, t, q_of_t: Callable | np.ndarray, n: int = 5) -> Figure:
    """Draw n snapshots of a motion at t = i tf/(n-1) and the tip path into ``ax``.

    ``t`` are the sample times (strictly increasing), ``q_of_t`` is either a
    callable q(t) -> 3 angles or an (N, 3) array of angles at the times ``t``.
    The snapshots fade from light (t = 0, pose A) to dark (t = tf, pose B).
    """
    t = np.asarray(t, dtype=float)
    times = snapshot_times(t, n)
    path_q = _sample_path(t, q_of_t, t)
    snaps = _sample_path(t, q_of_t, times)
    _floor(ax)
    for i, (s, q) in enumerate(zip(times, snaps)):
        draw_robot(ax, robot, q, pedestal=(i == 0), alpha=0.35 + 0.65 * i / (n - 1), label=f"t = {s:.3f} s")
    tip_paths(ax, robot, {"tip path": path_q}, {"tip path": {"color": "tab:red", "linewidth": 1.5}})
    _label_ends(ax, robot, snaps[0], snaps[-1])
    _equal_box(ax, np.vstack([_scene_points(robot, snaps), _tip_curve(robot, path_q)]))
    ax.legend(loc="upper left", fontsize=8)
    return ax.figure


def snapshots_figure(robot: Robot, t, q_of_t: Callable | np.ndarray, n: int = 5) -> Figure:
    """Snapshots of a motion at t = i tf/(n-1) and the path of the tip (paper
    Fig. 6, left); arguments as in :func:`draw_snapshots`."""
    fig, ax = new_axes3d()
    return draw_snapshots(ax, robot, t, q_of_t, n)


def _label_ends(ax, robot: Robot, start, end) -> None:
    """Letters A (start) and B (end) just above the tip, as in Fig. 6."""
    for name, q in (("A", start), ("B", end)):
        ax.text(*(robot.tip_position(q) + [0, 0, 0.08]), name, fontsize=12, fontweight="bold", gid=f"label_{name}")


def _tip_curve(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Tip positions (N, 3) along the angles q (N, 3)."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 3:
        raise ValueError(f"a trajectory must be an (N, 3) array of joint angles, got shape {q.shape}")
    return np.array([robot.tip_position(row) for row in q])


def tip_paths(ax, robot: Robot, trajectories: Mapping[str, np.ndarray], styles: Mapping[str, dict] | None = None) -> Figure:
    """Draw the tip path of each trajectory {label: (N, 3) angles} into ``ax``
    (paper Fig. 6, right: comparison of the four motions).  ``styles`` maps a
    label to Line3D keywords (colour, linestyle, ...)."""
    styles = styles or {}
    for label, q in trajectories.items():
        curve = _tip_curve(robot, q)
        ax.plot(*curve.T, label=label, gid="tip_path", **styles.get(label, {}))
    return ax.figure


def draw_tip_comparison(ax, robot: Robot, trajectories: Mapping[str, np.ndarray],
                        styles: Mapping[str, dict] | None = None) -> Figure:
    """The tip paths of several motions and, in grey, the robot at their common
    start and end poses (first and last rows of the first trajectory)."""
    if not trajectories:
        raise ValueError("need at least one trajectory")
    first = np.asarray(next(iter(trajectories.values())), dtype=float)
    _floor(ax)
    for i, q in enumerate((first[0], first[-1])):
        draw_robot(ax, robot, q, pedestal=(i == 0), color="0.6", alpha=0.6)
    tip_paths(ax, robot, trajectories, styles)
    _label_ends(ax, robot, first[0], first[-1])
    curves = [_tip_curve(robot, q) for q in trajectories.values()]
    _equal_box(ax, np.vstack([_scene_points(robot, (first[0], first[-1]))] + curves))
    ax.legend(loc="upper left", fontsize=8)
    return ax.figure


def tip_paths_figure(robot: Robot, trajectories: Mapping[str, np.ndarray], styles: Mapping[str, dict] | None = None) -> Figure:
    """A figure of :func:`draw_tip_comparison` (paper Fig. 6, right)."""
    fig, ax = new_axes3d()
    return draw_tip_comparison(ax, robot, trajectories, styles)


def figure6(robot: Robot, t, q_of_t: Callable | np.ndarray, trajectories: Mapping[str, np.ndarray],
            styles: Mapping[str, dict] | None = None, n: int = 5) -> Figure:
    """The paper's Figure 6: five snapshots of one motion at t = i tf/4 (left)
    and the tip paths of several motions compared (right)."""
    fig = Figure(figsize=(13.0, 5.5), dpi=FIGURE_DPI, layout="constrained")
    left = fig.add_subplot(1, 2, 1, projection="3d")
    right = fig.add_subplot(1, 2, 2, projection="3d")
    for ax in (left, right):
        _style_axes(ax)
    draw_snapshots(left, robot, t, q_of_t, n)
    draw_tip_comparison(right, robot, trajectories, styles)
    return fig


def draw_robot_top(ax, robot: Robot, q, *, label: str | None = None, **style) -> Figure:
    """Draw the robot at angles q into the 2D axes ``ax`` seen from above: the
    projections of arm 2 and arm 3 on the floor plane (x0, y0)."""
    points = arm_points(robot, q)[:, :2]
    arm_style = {**ARM_STYLE, **style}
    ax.plot(*points.T, gid="arm_top", label=label, **arm_style)
    ax.scatter(*points[:2].T, s=30, color=JOINT_COLOR, gid="joints_top", alpha=arm_style["alpha"], zorder=3)
    ax.scatter(*points[2], s=45, facecolor="white", edgecolor=arm_style["color"], linewidth=1.5,
               gid="tip_top", alpha=arm_style["alpha"], zorder=3)
    return ax.figure


def _style_top(ax, robot: Robot, start, end, points: np.ndarray, margin: float = 0.1) -> None:
    """Equal axes around ``points`` (x0, y0), the base marked, A and B next to the tip."""
    ax.plot([0.0], [0.0], "s", color="0.55", ms=9, gid="base_top", zorder=1)
    for name, q in (("A", start), ("B", end)):
        x, y = robot.tip_position(q)[:2]
        ax.text(x + 0.04, y + 0.04, name, fontsize=12, fontweight="bold", gid=f"label_top_{name}")
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x0 [m]")
    ax.set_ylabel("y0 [m]")
    ax.set_title("top view", fontsize=10)
    ax.grid(alpha=0.3)


def draw_snapshots_top(ax, robot: Robot, t, q_of_t: Callable | np.ndarray, n: int = 5) -> Figure:
    """The snapshots and tip path of :func:`draw_snapshots`, seen from above (2D axes ``ax``)."""
    t = np.asarray(t, dtype=float)
    times = snapshot_times(t, n)
    path = _tip_curve(robot, _sample_path(t, q_of_t, t))[:, :2]
    snaps = _sample_path(t, q_of_t, times)
    for i, q in enumerate(snaps):
        draw_robot_top(ax, robot, q, alpha=0.35 + 0.65 * i / (n - 1))
    ax.plot(*path.T, color="tab:red", linewidth=1.5, gid="tip_path_top")
    points = np.vstack([path] + [arm_points(robot, q)[:, :2] for q in snaps])
    _style_top(ax, robot, snaps[0], snaps[-1], points)
    return ax.figure


def draw_tip_comparison_top(ax, robot: Robot, trajectories: Mapping[str, np.ndarray],
                            styles: Mapping[str, dict] | None = None) -> Figure:
    """The tip paths of :func:`draw_tip_comparison`, seen from above (2D axes ``ax``)."""
    if not trajectories:
        raise ValueError("need at least one trajectory")
    styles = styles or {}
    first = np.asarray(next(iter(trajectories.values())), dtype=float)
    for q in (first[0], first[-1]):
        draw_robot_top(ax, robot, q, color="0.6", alpha=0.6)
    curves = []
    for label, q in trajectories.items():
        curve = _tip_curve(robot, q)[:, :2]
        ax.plot(*curve.T, label=label, gid="tip_path_top", **styles.get(label, {}))
        curves.append(curve)
    points = np.vstack(curves + [arm_points(robot, q)[:, :2] for q in (first[0], first[-1])])
    _style_top(ax, robot, first[0], first[-1], points)
    return ax.figure


def _with_top_view(width: float = 12.0, height: float = 5.0):
    """A figure with a 3D axes (left, camera :data:`VIEW`) and a 2D top view (right)."""
    fig = Figure(figsize=(width, height), dpi=FIGURE_DPI, layout="constrained")
    grid = fig.add_gridspec(1, 2, width_ratios=(1.35, 1.0))
    ax3 = fig.add_subplot(grid[0], projection="3d")
    _style_axes(ax3)
    return fig, ax3, fig.add_subplot(grid[1])


def snapshots_top_view_figure(robot: Robot, t, q_of_t: Callable | np.ndarray, n: int = 5) -> Figure:
    """:func:`snapshots_figure` (left) with the same snapshots seen from above (right):
    in 3D the snapshots overlap, from above they fan out with q1."""
    fig, ax3, top = _with_top_view()
    draw_snapshots(ax3, robot, t, q_of_t, n)
    draw_snapshots_top(top, robot, t, q_of_t, n)
    return fig


def tip_paths_top_view_figure(robot: Robot, trajectories: Mapping[str, np.ndarray],
                              styles: Mapping[str, dict] | None = None) -> Figure:
    """:func:`tip_paths_figure` (left) with the tip paths seen from above (right)."""
    fig, ax3, top = _with_top_view()
    draw_tip_comparison(ax3, robot, trajectories, styles)
    draw_tip_comparison_top(top, robot, trajectories, styles)
    return fig


def _arrow(ax, start: np.ndarray, direction: np.ndarray, name: str, color: str, length: float = 0.35) -> None:
    ax.quiver(*start, *(length * direction), color=color, linewidth=2, arrow_length_ratio=0.2, gid=f"axis_{name}")
    ax.text(*(start + 1.12 * length * direction), name, color=color, fontsize=11, fontweight="bold")


def arm_direction(q1: float, angle: float) -> np.ndarray:
    """Unit vector Rz(q1) Rx(angle) e_z: the direction of an arm that is tilted by
    ``angle`` about the joint axis x1 from the vertical (arm 2 for angle = q2,
    arm 3 for angle = q2 + q3)."""
    return np.array([np.sin(q1) * np.sin(angle), -np.cos(q1) * np.sin(angle), np.cos(angle)])


def _angle_arc(ax, centre: np.ndarray, points: np.ndarray, name: str, label_at: float = 1.3) -> None:
    """An arc through ``points`` (relative to ``centre``) labelled with the angle's
    name at ``label_at`` times the arc's radius."""
    arc = centre + points
    ax.plot(*arc.T, color="0.25", linewidth=1.2, gid=f"arc_{name}")
    mid = centre + label_at * points[len(points) // 2]
    ax.text(*mid, name, color="0.1", fontsize=11, fontstyle="italic")


def _joint_angle_arcs(ax, q: np.ndarray, elbow: np.ndarray, radius: float = 0.3) -> None:
    """Arcs for q1 (about z0, from x0 to x1), q2 (about x1, from the vertical to
    arm 2) and q3 (about x2, from the extension of arm 2 to arm 3)."""
    s = np.linspace(0.0, 1.0, 30)
    level = np.array([0.0, 0.0, -PEDESTAL_HEIGHT / 2])
    ring = np.column_stack([np.cos(s * q[0]), np.sin(s * q[0]), 0 * s]) * 1.5 * radius
    ax.plot(*np.column_stack([level, level + [2 * radius, 0, 0]]), color="0.4", linestyle="--", linewidth=1, gid="x0_reference")
    _angle_arc(ax, level, ring, "q1")
    _angle_arc(ax, np.zeros(3), radius * np.array([arm_direction(q[0], a) for a in s * q[1]]), "q2", label_at=0.5)
    _angle_arc(ax, elbow, radius * np.array([arm_direction(q[0], q[1] + a) for a in s * q[2]]), "q3")


def frames_figure(robot: Robot, q) -> Figure:
    """The joint axes of Fig. 1 at the pose q: z0 (joint 1) through the base,
    x1 (joint 2) at the origin and x2 (joint 3) at the elbow, with the angles
    q1, q2, q3 drawn as arcs from their dashed zero references (x0, the
    vertical, the extension of arm 2)."""
    q = np.asarray(q, dtype=float)
    axes = joint_axes(q)
    joint2, elbow, _ = arm_points(robot, q)
    fig, ax = new_axes3d()
    _floor(ax)
    draw_robot(ax, robot, q)
    extension = elbow + 0.5 * arm_direction(q[0], q[1])
    ax.plot(*np.column_stack([joint2, [0, 0, 0.5]]), color="0.4", linestyle="--", linewidth=1, gid="vertical")
    ax.plot(*np.column_stack([elbow, extension]), color="0.4", linestyle="--", linewidth=1, gid="arm2_extension")
    _arrow(ax, np.array([0.0, 0.0, -PEDESTAL_HEIGHT]), axes["z0"], "z0", "tab:green")
    _arrow(ax, joint2, axes["x1"], "x1", "tab:red")
    _arrow(ax, elbow, axes["x2"], "x2", "tab:red")
    _joint_angle_arcs(ax, q, elbow)
    ax.view_init(elev=18, azim=np.degrees(q[0]) - 55)
    _equal_box(ax, np.vstack([_scene_points(robot, [q]), extension, [0, 0, 0.5]]))
    return fig
