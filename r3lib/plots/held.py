"""The figure of a held velocity bound (book chapter 5, :mod:`r3lib.indirect.held`).

:func:`held_figure` draws the held joint i and its holder k around the held arc: qd (top) and u
(bottom), the collocation at its grid points against the certified motion, the held arc shaded.  On
it u_i stays on its bound while qd_i stays on its bound too, and u_k keeps qdd_i = 0: the
collocation's u_k rings from grid point to grid point around it (Remark 4), so its means over two
neighbouring points are drawn as well.  Lines carry a ``gid`` (``"collocation"``, ``"pair-mean"``,
``"certified"``, ``"bound"``) and the shaded spans ``"held"``, so that tests can find them.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..indirect import Structure
from .shooting import ARC_COLORS


def pair_means(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints of neighbouring grid points and the mean of u over each pair (the ringing averaged)."""
    return 0.5 * (t[:-1] + t[1:]), 0.5 * (u[:-1] + u[1:])


def held_figure(colloc_t: np.ndarray, colloc_x: np.ndarray, colloc_u: np.ndarray, t: np.ndarray, x: np.ndarray,
                u: np.ndarray, structure: Structure, qd_max, umax: float, margin: float = 0.03) -> Figure:
    """qd and u of the first held joint and its holder on the held arc and ``margin`` [s] around it.

    ``colloc_t``, ``colloc_x``, ``colloc_u``: (N,), (N, >= 6), (N, 3) of the collocation; ``t``,
    ``x``, ``u``: (M,), (M, >= 6), (M, 3) of the certified motion; ``structure``: its structure."""
    arc = next(a for a in structure.arcs if a.kind == "held")
    joints = (arc.joint - 1, structure.holder(arc) - 1)
    lo, hi = arc.start - margin, arc.end + margin
    fig = Figure(figsize=(10, 5.6), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    near = (colloc_t >= lo) & (colloc_t <= hi)
    dense = (t >= lo) & (t <= hi)
    mid, mean = pair_means(colloc_t, colloc_u)
    near_mid = (mid >= lo) & (mid <= hi)
    for col, j in enumerate(joints):
        top, bottom = axes[0, col], axes[1, col]
        for ax in (top, bottom):
            ax.axvspan(arc.start, arc.end, color=ARC_COLORS[("held", arc.side)], alpha=0.2, gid="held")
        top.axhline(arc.side * qd_max[j] if col == 0 else np.sign(colloc_x[near, 3 + j].mean()) * qd_max[j],
                    color="0.6", lw=0.8, ls="--", gid="bound")
        top.plot(colloc_t[near], colloc_x[near, 3 + j], ".", ms=4, color="0.5", label="collocation", gid="collocation")
        top.plot(t[dense], x[dense, 3 + j], "-", lw=1.2, color="k", label="certified", gid="certified")
        role = "held" if col == 0 else "holding"
        top.set_title(rf"$\dot q_{j + 1}$ [rad/s] (joint {j + 1}, {role})")
        bottom.plot(colloc_t[near], colloc_u[near, j], ".", ms=4, color="0.5", gid="collocation")
        bottom.plot(mid[near_mid], mean[near_mid, j], "x", ms=4, color="tab:red", gid="pair-mean",
                    label="collocation, mean of two points")
        bottom.plot(t[dense], u[dense, j], "-", lw=1.2, color="k", gid="certified")
        bottom.set_ylim(-1.15 * umax, 1.15 * umax)
        bottom.set_title(f"$u_{j + 1}$ [V]")
        bottom.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[1, 1].legend(loc="best", fontsize=8)
    return fig


def holding_gap(colloc_t: np.ndarray, colloc_u: np.ndarray, t: np.ndarray, u: np.ndarray, structure: Structure) -> float:
    """Largest |mean of two neighbouring collocation values - certified value| of the holder's control
    at the pair midpoints inside the first held arc [V], leaving out the pair at each end (the grid
    places the junctions up to an interval off)."""
    arc = next(a for a in structure.arcs if a.kind == "held")
    k = structure.holder(arc) - 1
    mid, mean = pair_means(colloc_t, colloc_u)
    pairs = np.flatnonzero((colloc_t[:-1] >= arc.start) & (colloc_t[1:] <= arc.end))[1:-1]
    order = np.argsort(t, kind="stable")
    return float(np.max(np.abs(mean[pairs, k] - np.interp(mid[pairs], t[order], u[order, k]))))
