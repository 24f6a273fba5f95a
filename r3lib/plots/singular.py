"""The figure of a minimum-time motion with singular arcs (issue 12, book chapter 5).

:func:`singular_arc_figure` draws, per joint, the collocation's control at its
grid points against the shooting solution's control, with the singular arcs
shaded, and below them |W~_j| on a log scale: zero on a singular arc, and for a
joint that barely affects tf small everywhere.  Lines carry a ``gid``
(``"collocation"``, ``"shooting"``, ``"switching"``) and the shaded spans
``"singular"``, so that tests can find them.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..indirect import Structure
from .shooting import ARC_COLORS

W_FLOOR = 1e-16
"""|W~| below this is drawn at this value (the log scale has no zero)."""


def singular_arc_figure(colloc_t: np.ndarray, colloc_u: np.ndarray, t: np.ndarray, u: np.ndarray,
                        w_tilde: np.ndarray, structure: Structure, umax: float) -> Figure:
    """Controls (collocation dots, shooting lines) and |W~_j| of the three joints, singular arcs shaded.

    ``colloc_t``, ``colloc_u``: (N,), (N, 3) grid of the collocation; ``t``, ``u``, ``w_tilde``:
    (M,), (M, 3), (M, 3) dense shooting output; ``structure``: the certified structure."""
    fig = Figure(figsize=(10, 5.6), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True)
    for j in range(3):
        top, bottom = axes[0, j], axes[1, j]
        for arc in structure.joint_arcs(j + 1):
            if arc.kind == "singular":
                for ax in (top, bottom):
                    ax.axvspan(arc.start, arc.end, color=ARC_COLORS[("singular", 0)], alpha=0.2, gid="singular")
        top.plot(colloc_t, colloc_u[:, j], ".", ms=3, color="0.5", label="collocation", gid="collocation")
        top.plot(t, u[:, j], "-", lw=1.2, color="k", label="shooting", gid="shooting")
        top.set_ylim(-1.15 * umax, 1.15 * umax)
        top.set_title(f"$u_{j + 1}$ [V]")
        bottom.semilogy(t, np.maximum(np.abs(w_tilde[:, j]), W_FLOOR), "-", lw=1.0, color="tab:purple",
                        gid="switching")
        bottom.set_title(rf"$|\tilde W_{j + 1}|$")
        bottom.set_xlabel("t [s]")
    axes[0, 0].legend(loc="lower left", fontsize=8)
    return fig


def split_bang_arcs(rejected: Structure, certified: Structure, joint: int) -> list:
    """The bang arcs of ``joint`` in ``certified`` that lie inside a singular arc of ``rejected``:
    those that split it (:func:`r3lib.indirect.structure_update.with_split_singular`)."""
    singular = [a for a in rejected.joint_arcs(joint) if a.kind == "singular"]
    return [a for a in certified.joint_arcs(joint)
            if a.kind == "control-bound" and any(s.start < a.start and a.end < s.end for s in singular)]


def split_singular_figure(rejected, certified, joint: int) -> Figure:
    """A singular arc of ``joint`` through other joints' junctions: the rejected shooting solution
    (one singular arc across them) against the certified one (split by short bang arcs,
    :func:`r3lib.indirect.structure_update.with_split_singular`).  Top: u_joint of both [V], the
    certified bang arcs inside the rejected singular arcs shaded (gid ``"split"``); bottom:
    |W~_joint| of both on a log scale, the other joints' junctions inside the rejected singular arcs
    dotted (gid ``"junction"``).  Lines carry the gids ``"rejected"`` and ``"certified"``.

    ``rejected``, ``certified``: shooting solutions (``trajectory`` and ``structure``)."""
    fig = Figure(figsize=(9, 5.4), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    singular = [a for a in rejected.structure.joint_arcs(joint) if a.kind == "singular"]
    for arc in split_bang_arcs(rejected.structure, certified.structure, joint):
        for ax in (top, bottom):
            ax.axvspan(arc.start, arc.end, color=ARC_COLORS[("control-bound", arc.side)], alpha=0.35, gid="split")
    for event in rejected.structure.events:
        if event.joint != joint and any(s.start < event.time < s.end for s in singular):
            for ax in (top, bottom):
                ax.axvline(event.time, ls=":", lw=0.8, color="0.3", gid="junction")
    for sol, style, name in ((rejected, "--", "rejected"), (certified, "-", "certified")):
        traj = sol.trajectory
        top.plot(traj.t, traj.u[:, joint - 1], style, lw=1.1, label=f"{name}: singular arcs through the junctions", gid=name)
        bottom.semilogy(traj.t, np.maximum(np.abs(traj.W_tilde[:, joint - 1]), W_FLOOR), style, lw=1.1, gid=name)
    top.lines[-1].set_label("certified: split by short bang arcs")
    top.set_ylabel(f"$u_{joint}$ [V]")
    bottom.set_ylabel(rf"$|\tilde W_{joint}|$")
    bottom.set_xlabel("t [s]")
    top.legend(loc="lower left", fontsize=8)
    return fig


def singular_fit_figure(sol, joint: int) -> Figure:
    """Does a singular arc of joint ``joint`` (1-based) fit the collocation ``sol``?  Top: the
    collocation's control u_j (dots) and, where joint j is off its velocity bound, |u_j| of the
    singular control that the collocation's states and adjoints give
    (:func:`~r3lib.indirect.singular_estimates.singular_estimates`), both relative to u_max, with
    the points where the Legendre-Clebsch condition fails marked; bottom: |W_j| of the collocation
    relative to its largest value.  Lines carry the ``gid`` ``"collocation"``, ``"singular control"``,
    ``"legendre fails"`` and ``"switching"``."""
    from ..indirect.singular_estimates import singular_estimates

    j = joint - 1
    t, ratio, kelley = singular_estimates(sol, j)
    w = np.abs(sol.switching_functions()[:, j])
    fig = Figure(figsize=(8, 5.2), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.semilogy(sol.t, np.maximum(np.abs(sol.u[:, j]) / sol.problem.umax, W_FLOOR), ".", ms=4, color="0.5",
                 label=f"collocation $|u_{joint}|$", gid="collocation")
    gaps = np.flatnonzero(np.diff(np.searchsorted(sol.t, t)) > 1) + 1  # no line across the points left out
    top.semilogy(np.insert(t, gaps, np.nan), np.insert(np.abs(ratio), gaps, np.nan), ".-", ms=3, lw=1.0,
                 color="tab:blue", label="singular control, from the collocation's states and adjoints",
                 gid="singular control")
    bad = kelley < 0
    top.semilogy(t[bad], np.abs(ratio[bad]), "x", ms=5, color="tab:red",
                 label="Kelley (Legendre-Clebsch) condition fails", gid="legendre fails")
    top.axhline(1.0, color="k", lw=0.8)
    top.set_ylim(1e-2, 1e4)
    top.set_ylabel(r"$|u_%d| / u_{max}$" % joint)
    fig.legend(loc="outside upper center", ncols=3, fontsize=8)
    bottom.semilogy(sol.t, np.maximum(w / w.max(), W_FLOOR), ".-", ms=3, lw=0.8, color="tab:purple", gid="switching")
    bottom.set_ylabel(r"$|W_%d| / \max |W_%d|$" % (joint, joint))
    bottom.set_xlabel("t [s]")
    return fig
