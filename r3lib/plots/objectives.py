"""Figures of chapter 6: the paper's Figures 5 and 6 and the time-energy trade-off.

Every function returns a new :class:`matplotlib.figure.Figure` (not managed
by pyplot).  Lines carry a ``gid`` naming the motion (the Table 3 row) so that
tests can find them.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..studies.table3 import ROWS, Motion
from ..studies.tradeoff import TradeoffPoint
from . import animation
from . import robot as robot_plots

LINE_STYLES = {
    ROWS[0]: {"linestyle": "-", "color": "black", "linewidth": 1.6},
    ROWS[3]: {"linestyle": (0, (3, 2)), "color": "tab:green", "linewidth": 1.3},
    ROWS[2]: {"linestyle": (0, (8, 3)), "color": "tab:blue", "linewidth": 1.3},
    ROWS[1]: {"linestyle": ":", "color": "tab:red", "linewidth": 1.6},
}
"""The paper's Figure 5 legend: state-constrained minimum time (solid), minimum power
(short dashes), minimum energy (long dashes), unconstrained minimum time (dotted)."""

VARIABLES = (("q", 0, "rad"), ("qd", 3, "rad/s"), ("u", None, "V"))
"""Rows of Figure 5: angles, velocities, controls."""

SYMBOLS = {"q": "q_{%d}", "qd": r"\dot q_{%d}", "u": "u_{%d}"}
"""Mathtext symbols of the Figure 5 rows."""


def variable_label(var: str, joint: int, unit: str) -> str:
    """Axis label of a Figure 5 panel (joint counted from 1), e.g. the velocity of joint 1 with unit rad/s."""
    return f"${SYMBOLS[var] % joint}$ [{unit}]"


def _panel_values(motion: Motion, row: str, joint: int) -> np.ndarray:
    if row == "u":
        return motion.u[:, joint]
    offset = 0 if row == "q" else 3
    return motion.x[:, offset + joint]


def figure5(motions: Mapping[str, Motion], bounds: Mapping[str, Sequence[float]] | None = None) -> Figure:
    """q_i, qd_i and u_i of the four motions over time, one panel per variable (paper Fig. 5).

    ``bounds`` optionally maps 'q', 'qd', 'u' to the three bounds drawn as thin grey lines.
    """
    fig = Figure(figsize=(11.0, 8.0), constrained_layout=True)
    axes = fig.subplots(3, 3, sharex=True)
    for r, (var, _, unit) in enumerate(VARIABLES):
        for j in range(3):
            ax = axes[r, j]
            for name in ROWS:
                if name in motions:
                    m = motions[name]
                    ax.plot(m.t, _panel_values(m, var, j), label=name, gid=name, **LINE_STYLES[name])
            if bounds and var in bounds:
                for s in (1, -1):
                    ax.axhline(s * bounds[var][j], color="0.6", linewidth=0.6, gid="bound")
            ax.set_ylabel(variable_label(var, j + 1, unit))
            if r == 2:
                ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7, loc="best")
    return fig


def _increasing(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Times and angles without the repeated junction times of a shooting solution's dense output."""
    keep = np.concatenate([[True], np.diff(motion.t) > 0])
    return motion.t[keep], motion.x[keep, :3]


def figure6_snapshots(motion: Motion) -> Figure:
    """Five snapshots at t = i tf / 4 of a motion and its tip path (paper Fig. 6, left),
    in 3D and seen from above."""
    t, q = _increasing(motion)
    return robot_plots.snapshots_top_view_figure(motion.problem.robot, t, q, n=5)


def figure6_tip_paths(motions: Mapping[str, Motion]) -> Figure:
    """The tip paths of the motions, with the paper's line styles (paper Fig. 6, right),
    in 3D and seen from above."""
    first = next(iter(motions.values()))
    trajectories = {name: m.x[:, :3] for name, m in motions.items()}
    styles = {name: LINE_STYLES[name] for name in motions}
    return robot_plots.tip_paths_top_view_figure(first.problem.robot, trajectories, styles)


def figure6_animation(motions: Mapping[str, Motion], frames: int = 40):
    """The motions of Fig. 6 moving, overlaid in 3D and from above, with the paper's
    line styles (:func:`r3lib.animation.animate`); a FuncAnimation."""
    first = next(iter(motions.values()))
    paths = {name: _increasing(m) for name, m in motions.items()}
    styles = {name: LINE_STYLES[name] for name in motions}
    return animation.animate(first.problem.robot, paths, styles, frames=frames)


def tradeoff_figure(points: Sequence[TradeoffPoint], t_min: float, qd_max: Sequence[float],
                    energy_at_min_time: float | None = None) -> Figure:
    """J2 (left) and the peak |qd_i| relative to their bounds (right) against tf / t_min.

    Hybrid points are drawn filled, collocation-only points open; the energy
    integral along the minimum-time motion, if given, as a star at tf / t_min = 1.
    """
    fig = Figure(figsize=(11.0, 4.0), constrained_layout=True)
    ax_e, ax_v = fig.subplots(1, 2)
    x = np.array([p.tf for p in points]) / t_min
    energy = np.array([p.energy for p in points])
    hybrid = np.array([p.method == "hybrid" for p in points])
    ax_e.plot(x, energy, "-", color="tab:blue", gid="energy")
    ax_e.plot(x[hybrid], energy[hybrid], "o", color="tab:blue", gid="energy_hybrid")
    ax_e.plot(x[~hybrid], energy[~hybrid], "o", mfc="white", color="tab:blue", gid="energy_collocation")
    if energy_at_min_time is not None:
        ax_e.plot([1.0], [energy_at_min_time], "*", ms=12, color="black", gid="energy_min_time",
                  label="along the minimum-time motion")
        ax_e.legend(fontsize=8)
    ax_e.set_xlabel(r"$t_f$ / minimum time")
    ax_e.set_ylabel(r"minimum energy $J_2$ [V$^2$ s]")
    peaks = np.array([p.peak_velocity for p in points]) / np.asarray(qd_max)
    for j in range(3):
        ax_v.plot(x, peaks[:, j], "o-", label=rf"max $|\dot q_{j + 1}|$ / {qd_max[j]:g} rad/s", gid=f"peak_qd{j + 1}")
    ax_v.axhline(1.0, color="0.5", linewidth=0.8)
    ax_v.set_xlabel(r"$t_f$ / minimum time")
    ax_v.set_ylabel("peak velocity / bound")
    ax_v.legend(fontsize=8)
    return fig


def crossings_figure(sol, crossings: Sequence[float], joint: int = 2, half_width: float = 1.5e-3) -> Figure:
    """u_j, qd_j and W_j / qd_j^2 of a J3 collocation solution around its zeros of qd_j.

    One column per crossing time (``crossings``), the grid points as markers: where
    W_j / qd_j^2 stays finite the stationary control -W_j / (2 qd_j^2) passes the
    zero smoothly, where it blows up u_j sits on its bound (the plot clips the ratio at +-40).
    """
    if len(crossings) == 0 or not half_width > 0:
        raise ValueError("need at least one crossing time and a positive half width")
    w = sol.switching_functions()[:, joint]
    qd = sol.x[:, 3 + joint]
    fig = Figure(figsize=(4.2 * len(crossings), 6.4), layout="constrained")
    axes = fig.subplots(3, len(crossings), sharex="col", squeeze=False)
    labels = (f"$u_{joint + 1}$ [V]", rf"$\dot q_{joint + 1}$ [rad/s]", rf"$W_{joint + 1} / \dot q_{joint + 1}^2$")
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.clip(w / qd**2, -40.0, 40.0)
    for col, t_c in enumerate(crossings):
        near = np.abs(sol.t - t_c) <= half_width
        for row, (values, label) in enumerate(zip((sol.u[:, joint], qd, ratio), labels)):
            ax = axes[row, col]
            ax.plot(1e3 * (sol.t[near] - t_c), values[near], ".-", markersize=2.5, linewidth=0.8, gid=f"{row}-{col}")
            ax.axhline(0.0, color="grey", linewidth=0.5)
            ax.set_ylabel(label)
        axes[0, col].set_title(f"zero of $\\dot q_{joint + 1}$ at t = {t_c:.5f} s")
        axes[-1, col].set_xlabel(r"$(t - t_c)$ [ms]")
    return fig


EVENT_COLORS = {"junction": "C0", "zero": "C2", "singular": "C3"}
"""Colours of the event kinds of :mod:`r3lib.collocation.radau_events` in :func:`radau_mesh_figure`."""


def radau_mesh_figure(boundaries: np.ndarray, events: Sequence[dict]) -> Figure:
    """Element lengths of a fitted Radau mesh against time (log scale), with vertical lines at the
    events (dicts with 'kind' and 't', as :func:`r3lib.studies.power.event_error_bars` gives them)."""
    fig = Figure(figsize=(7.5, 3.2), layout="constrained")
    ax = fig.subplots()
    ax.semilogy(boundaries[:-1], np.diff(boundaries), ".", ms=2, color="0.2", gid="elements")
    for ev in events:
        ax.axvline(ev["t"], lw=0.6, color=EVENT_COLORS[ev["kind"]])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("element length [s]")
    ax.set_title(r"blue: junctions, green: $\dot q_i = 0$ on a saturated arc, red: the singular point", fontsize=9)
    return fig
