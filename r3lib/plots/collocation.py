"""Figures of the collocation solution (paper Fig. 3 and Remark 4): states, controls, adjoint estimates, H.

Every function returns a new :class:`matplotlib.figure.Figure` (not managed
by pyplot).  Lines carry a ``gid`` (``"qd1"``, ``"u2"``, ``"lambda4"``,
``"bound"``, ``"H"``, ``"W3"``, ...) so that tests can find them.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..collocation import CollocationSolution, active_velocity_bounds
from .shooting import adjoint_units

FIGURE_DPI = 100


def _grid_figure(rows: int, cols: int, height: float = 2.1) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(10, height * rows), dpi=FIGURE_DPI, layout="constrained")
    return fig, np.array(fig.subplots(rows, cols, sharex=True, squeeze=False))


def _shade_arcs(ax, sol: CollocationSolution, joint: int) -> None:
    """Grey bands where the velocity bound of ``joint`` is active at consecutive grid points."""
    active = active_velocity_bounds(sol)[:, joint]
    for k in np.flatnonzero(active[:-1] & active[1:]):
        ax.axvspan(sol.t[k], sol.t[k + 1], color="0.9", lw=0, gid="arc")


def solution_figure(sol: CollocationSolution) -> Figure:
    """Fig. 3 style: qd_i, u_i, lambda_i and lambda_{3+i} (columns: joints), constrained arcs shaded."""
    fig, axes = _grid_figure(4, 3)
    t_fine = np.linspace(0.0, sol.tf, 400)
    qd_fine = sol.state(t_fine)[:, 3:6]
    unit_q, unit_qd = (u.replace("{", "{{").replace("}", "}}") for u in adjoint_units(sol.problem.objective))
    rows = (
        (r"$\dot q_{{{j}}}$ [rad/s]", lambda j: (t_fine, qd_fine[:, j], "-"), "qd"),
        (r"$u_{{{j}}}$ [V]", lambda j: (sol.t, sol.u[:, j], ".-"), "u"),
        (r"$\tilde\lambda_{{{j}}}$ [" + unit_q + "]", lambda j: (sol.t, sol.costate[:, j], ".-"), "lambda"),
        (r"$\tilde\lambda_{{{j3}}}$ [" + unit_qd + "]", lambda j: (sol.t, sol.costate[:, 3 + j], ".-"), "lambda3"),
    )
    for r, (label, data, name) in enumerate(rows):
        for j in range(3):
            ax = axes[r, j]
            _shade_arcs(ax, sol, j)
            t, y, style = data(j)
            gid = f"lambda{j + 4}" if name == "lambda3" else f"{name}{j + 1}"
            ax.plot(t, y, style, ms=2.5, lw=1.0, gid=gid)
            _readable_limits(ax, y)
            ax.set_ylabel(label.format(j=j + 1, j3=j + 4))
    _bounds(axes, sol)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"Collocation solution on {sol.stats.grid} grid points (grey: velocity bound active)")
    return fig


def _readable_limits(ax, y: np.ndarray) -> None:
    """A nearly constant curve (lambda1: q1 does not enter the dynamics) gets a 10 % band, not 1e-10."""
    mid, spread = float(np.mean(y)), float(np.ptp(y))
    if spread < 1e-6 * max(abs(mid), 1e-300):
        ax.set_ylim(mid - 0.1 * abs(mid), mid + 0.1 * abs(mid))


def _bounds(axes: np.ndarray, sol: CollocationSolution) -> None:
    for j in range(3):
        if sol.problem.qd_max is not None:
            for sign in (-1, 1):
                axes[0, j].axhline(sign * sol.problem.qd_max[j], color="k", ls=":", lw=0.8, gid="bound")
        for sign in (-1, 1):
            axes[1, j].axhline(sign * sol.problem.umax, color="k", ls=":", lw=0.8, gid="bound")


def angles_figure(sol: CollocationSolution) -> Figure:
    """q_i(t) from the piecewise cubic state, grid points marked."""
    fig, axes = _grid_figure(1, 3, height=2.4)
    t_fine = np.linspace(0.0, sol.tf, 400)
    q_fine = sol.state(t_fine)[:, :3]
    for j, ax in enumerate(axes[0]):
        ax.plot(t_fine, q_fine[:, j], "-", lw=1.0, gid=f"q{j + 1}")
        ax.plot(sol.t, sol.x[:, j], ".", ms=3, color="C0")
        ax.set_ylabel(f"$q_{{{j + 1}}}$ [rad]")
        ax.set_xlabel("t [s]")
    return fig


def hamiltonian_figure(sol: CollocationSolution) -> Figure:
    """H along the grid (eq. 25: -1 for the minimum-time motion) and the switching functions W_j (eq. 24)."""
    fig, axes = _grid_figure(1, 2, height=3.0)
    ax_h, ax_w = axes[0]
    ax_h.plot(sol.t, sol.hamiltonian(), ".-", ms=3, lw=1.0, gid="H")
    if sol.problem.objective == "time":
        ax_h.axhline(-1.0, color="k", ls=":", lw=0.8, gid="minus_one")
    ax_h.set_ylabel("$H$")
    w = sol.switching_functions()
    for j in range(3):
        scale = np.abs(w[:, j]).max() or 1.0
        ax_w.plot(sol.t, w[:, j] / scale, ".-", ms=2.5, lw=1.0, label=rf"$W_{j + 1} / \max|W_{j + 1}|$", gid=f"W{j + 1}")
    ax_w.axhline(0.0, color="k", lw=0.6)
    ax_w.legend(fontsize=8)
    for ax in axes[0]:
        ax.set_xlabel("t [s]")
    return fig


def smoothing_figure(plain: CollocationSolution, smoothed: CollocationSolution) -> Figure:
    """The controls u_i (top) and velocities qd_i (bottom) of a minimum-time collocation and of the
    same grid solved again with the controls' total variation in the objective
    (:func:`~r3lib.collocation.transcription.smoothing_terms`); velocity bounds dotted."""
    if plain.t.shape != smoothed.t.shape or not np.allclose(plain.t / plain.tf, smoothed.t / smoothed.tf, atol=1e-12):
        raise ValueError("the two solutions must share their normalized grid")
    fig, axes = _grid_figure(2, 3, height=2.6)
    for sol, name in ((plain, "plain"), (smoothed, "smoothed")):
        t_fine = np.linspace(0.0, sol.tf, 600)
        qd_fine = sol.state(t_fine)[:, 3:6]
        for j in range(3):
            axes[0, j].plot(sol.t, sol.u[:, j], ".-", ms=2.5, lw=0.9, label=name, gid=f"u{j + 1}-{name}")
            axes[1, j].plot(t_fine, qd_fine[:, j], "-", lw=1.0, label=name, gid=f"qd{j + 1}-{name}")
    for j in range(3):
        axes[0, j].set_ylabel(f"$u_{{{j + 1}}}$ [V]")
        axes[1, j].set_ylabel(rf"$\dot q_{{{j + 1}}}$ [rad/s]")
        axes[1, j].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    _bounds(axes[::-1], plain)  # _bounds puts the velocity bounds in row 0: the rows are swapped
    rho = smoothed.stats.smoothing
    fig.suptitle(f"Minimum-time collocation on {plain.stats.grid} points, plain and with "
                 f"rho = {rho:g} s/V times the controls' total variation (dotted: bounds)")
    return fig
