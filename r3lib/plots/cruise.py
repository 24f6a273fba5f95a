"""The figure of a minimum-time motion with a cruise (issue 12, book chapter 5).

:func:`cruise_figure` draws, per joint, the velocity and the control: the collocation's at its grid
points against the certified motion, the cruise shaded.  On the cruise joint c rides its velocity
bound and the other two are free (:mod:`r3lib.indirect.cruise`): the collocation's controls there
are one arbitrary choice among equally fast ones, the certified motion's are the second
criterion's.  Lines carry a ``gid`` (``"collocation"``, ``"certified"``, ``"bound"``) and the shaded
spans ``"cruise"``, so that tests can find them.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..indirect import Structure
from .shooting import ARC_COLORS


def cruise_figure(colloc_t: np.ndarray, colloc_x: np.ndarray, colloc_u: np.ndarray, t: np.ndarray, x: np.ndarray,
                  u: np.ndarray, structure: Structure, qd_max, umax: float) -> Figure:
    """qd_j (top row) and u_j (bottom row) of the three joints, collocation dots and certified lines.

    ``colloc_t``, ``colloc_x``, ``colloc_u``: (N,), (N, >= 6), (N, 3) of the collocation; ``t``,
    ``x``, ``u``: (M,), (M, >= 6), (M, 3) of the certified motion; ``structure``: its structure."""
    fig = Figure(figsize=(10, 5.6), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True)
    cruises = [a for a in structure.arcs if a.kind == "velocity-bound"
               and any(b.kind == "cruise" and b.start == a.start for b in structure.arcs)]
    for j in range(3):
        top, bottom = axes[0, j], axes[1, j]
        for arc in cruises:
            for ax in (top, bottom):
                ax.axvspan(arc.start, arc.end, color=ARC_COLORS[("cruise", 0)], alpha=0.15, gid="cruise")
        for side in (1, -1):
            top.axhline(side * qd_max[j], color="0.6", lw=0.8, ls="--", gid="bound")
        top.plot(colloc_t, colloc_x[:, 3 + j], ".", ms=3, color="0.5", label="collocation", gid="collocation")
        top.plot(t, x[:, 3 + j], "-", lw=1.2, color="k", label="certified", gid="certified")
        top.set_title(rf"$\dot q_{j + 1}$ [rad/s]")
        bottom.plot(colloc_t, colloc_u[:, j], ".", ms=3, color="0.5", gid="collocation")
        bottom.plot(t, u[:, j], "-", lw=1.2, color="k", gid="certified")
        bottom.set_ylim(-1.15 * umax, 1.15 * umax)
        bottom.set_title(f"$u_{j + 1}$ [V]")
        bottom.set_xlabel("t [s]")
    axes[0, 0].legend(loc="lower left", fontsize=8)
    return fig


def between_points_figure(hermite_simpson, radau, t: np.ndarray, x: np.ndarray, u: np.ndarray, joint: int,
                          window: tuple[float, float]) -> Figure:
    """qd_j and u_j of a riding joint j (0-based) on ``window`` of a cruise, between the grid points.

    ``hermite_simpson``: a DIRCOL solution (its cubic states, dots at its grid points); ``radau``: a
    Radau IIA solution (its state polynomials, dots at its collocation points); ``t``, ``x``, ``u``:
    the certified motion.  Remark 4 of the paper in one picture: the bound holds at the grid points
    only, and where the controls alternate the cubic passes beyond it.  Lines carry a ``gid``
    (``"hermite-simpson"``, ``"radau"``, ``"certified"``, ``"bound"``)."""
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    velocity, control = fig.subplots(1, 2, sharex=True)
    a, b = window
    dense = np.linspace(a, b, 800)
    hs = (hermite_simpson.t >= a) & (hermite_simpson.t <= b)
    bound = hermite_simpson.problem.qd_max[joint]
    velocity.axhline(np.sign(hermite_simpson.x[hs, 3 + joint].mean()) * bound, color="0.6", lw=0.8, ls="--",
                gid="bound", label="bound")
    velocity.plot(dense, hermite_simpson.state(dense)[:, 3 + joint], "-", lw=0.9, color="tab:orange", gid="hermite-simpson",
             label="Hermite-Simpson (cubic)")
    velocity.plot(hermite_simpson.t[hs], hermite_simpson.x[hs, 3 + joint], ".", ms=5, color="tab:orange",
             gid="hermite-simpson")
    velocity.plot(dense, radau.state(dense)[:, 3 + joint], "-", lw=0.9, color="tab:blue", gid="radau", label="Radau IIA")
    keep = (t >= a) & (t <= b)
    velocity.plot(t[keep], x[keep, 3 + joint], "-", lw=1.6, color="k", alpha=0.6, gid="certified", label="certified")
    velocity.set_title(rf"$\dot q_{joint + 1}$ [rad/s]")
    control.plot(hermite_simpson.t[hs], hermite_simpson.u[hs, joint], ".-", ms=5, lw=0.8,
                color="tab:orange", gid="hermite-simpson")
    radau_u_t = radau.t[1:]
    keep_u = (radau_u_t >= a) & (radau_u_t <= b)
    control.plot(radau_u_t[keep_u], radau.u[keep_u, joint], ".", ms=5, color="tab:blue", gid="radau")
    control.plot(t[keep], u[keep, joint], "-", lw=1.6, color="k", alpha=0.6, gid="certified")
    control.set_title(f"$u_{joint + 1}$ [V]")
    for ax in (velocity, control):
        ax.set_xlabel("t [s]")
    fig.legend(*velocity.get_legend_handles_labels(), loc="outside lower center", ncols=4, fontsize=8)
    return fig
