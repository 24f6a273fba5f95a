"""Figures of the hybrid method: the paper's Fig. 3 (collocation against shooting)
and Fig. 4 (the switching structure).

Each function returns a new :class:`matplotlib.figure.Figure` (not managed by
pyplot).  Lines and bars carry a ``gid`` so that tests can find them:
``"collocation"``, ``"shooting"``, ``"collocation-bdd"`` in Fig. 3, and
``"arc:<kind>:<side>"`` in Fig. 4.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..indirect import ShootingSolution, Structure, collocation_adjoints

ARC_STYLE = {
    ("control-bound", 1): ("tab:red", "u = +u_max"),
    ("control-bound", -1): ("tab:blue", "u = -u_max"),
    ("velocity-bound", 1): ("tab:orange", "qd on upper bound"),
    ("velocity-bound", -1): ("tab:cyan", "qd on lower bound"),
    ("angle-bound", 1): ("tab:purple", "q on upper bound"),
    ("angle-bound", -1): ("tab:pink", "q on lower bound"),
    ("free", 0): ("0.8", "u inside its bounds"),
}
"""Colour and legend label of each kind of arc (kind, side) in Fig. 4."""

ARC_COLORS = {key: color for key, (color, _) in ARC_STYLE.items()}

_ROWS = (
    ("qd", r"$\dot q_{%d}$ [rad/s]"),
    ("u", r"$u_{%d}$ [V]"),
    ("lam1", r"$\lambda_{%d}$"),
    ("lam2", r"$\lambda_{%d}$"),
)


def _shooting_rows(sol: ShootingSolution) -> dict:
    y = sol.trajectory.y
    return {"qd": y[:, 3:6], "u": sol.trajectory.u, "lam1": y[:, 6:9], "lam2": y[:, 9:12]}


def _collocation_rows(colloc, lam) -> dict:
    return {"qd": colloc.x[:, 3:6], "u": colloc.u, "lam1": lam[:, 0:3], "lam2": lam[:, 3:6]}


def figure3(colloc, shooting: ShootingSolution, show_bdd: bool = True) -> Figure:
    """Paper Fig. 3: velocities, controls and adjoints of the 81-point collocation
    (its estimates lambda~ of the direct-adjoining adjoints) against the shooting
    solution (BDD adjoints); with ``show_bdd`` also the estimates converted to BDD
    (Remark 5)."""
    fig = Figure(figsize=(11, 11), layout="constrained")
    axes = fig.subplots(len(_ROWS), 3, sharex=True)
    shoot_rows = _shooting_rows(shooting)
    raw = _collocation_rows(colloc, colloc.costate)
    bdd = _collocation_rows(colloc, collocation_adjoints(colloc, shooting.structure)[0])
    for r, (key, label) in enumerate(_ROWS):
        for j in range(3):
            ax = axes[r, j]
            ax.plot(colloc.t, raw[key][:, j], "-.", color="tab:blue", lw=1.2, gid="collocation",
                    label="collocation (81 points)" + (" , estimate of lambda~" if key.startswith("lam") else ""))
            if show_bdd and key.startswith("lam"):
                ax.plot(colloc.t, bdd[key][:, j], ":", color="tab:green", lw=2.2, gid="collocation-bdd",
                        label="estimate converted to BDD (Remark 5)")
            ax.plot(shooting.trajectory.t, shoot_rows[key][:, j], "-", color="black", lw=1.0, gid="shooting",
                    label="multiple shooting")
            index = j + 1 + (3 if key == "lam2" else 0)
            ax.set_ylabel(label % index)
            ax.grid(alpha=0.3)
            if r == len(_ROWS) - 1:
                ax.set_xlabel("t [s]")
    handles, labels = axes[2, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside upper center", ncols=3)
    return fig


def figure4(structure: Structure, title: str | None = None) -> Figure:
    """Paper Fig. 4: which control or state bound is active when, per joint."""
    fig = Figure(figsize=(9, 3.2), layout="constrained")
    ax = fig.add_subplot()
    seen = set()
    for arc in structure.arcs:
        key = (arc.kind, arc.side)
        y = 3 - arc.joint
        ax.broken_barh([(arc.start, arc.end - arc.start)], (y - 0.35, 0.7), facecolors=ARC_COLORS[key],
                       edgecolor="black", linewidth=0.5, gid=f"arc:{arc.kind}:{arc.side}")
        seen.add(key)
    for t in structure.switching_times:
        ax.axvline(t, color="0.4", lw=0.6, ls=":")
    ax.set_yticks([2, 1, 0], ["joint 1", "joint 2", "joint 3"])
    ax.set_xlim(0, structure.tf)
    ax.set_xlabel("t [s]")
    if title:
        ax.set_title(title)
    handles = [Patch(facecolor=color, edgecolor="black", label=label)
               for k, (color, label) in ARC_STYLE.items() if k in seen]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.28), ncols=len(handles), fontsize=8)
    return fig


def hamiltonian_figure(sol: ShootingSolution) -> Figure:
    """H + 1 along the shooting solution (zero for the minimum-time motion, eq. 25)."""
    fig = Figure(figsize=(7, 2.6), layout="constrained")
    ax = fig.add_subplot()
    ref = -1.0 if sol.problem.objective == "time" else float(np.mean(sol.trajectory.H))
    ax.plot(sol.trajectory.t, sol.trajectory.H - ref, lw=0.8, gid="hamiltonian")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("H - H_ref")
    ax.grid(alpha=0.3)
    return fig


def structure_evidence_figure(colloc, structure: Structure) -> Figure:
    """What the structure reader sees: qd_j / qd_max and u_j / u_max of a collocation
    solution per joint, with the arcs it found shaded (velocity bounds) and the
    switching points marked."""
    problem = colloc.problem
    fig = Figure(figsize=(10, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for j, ax in enumerate(axes):
        if problem.qd_max is not None:
            ax.plot(colloc.t, colloc.x[:, 3 + j] / problem.qd_max[j], ".-", ms=3, lw=0.8, gid="qd",
                    label=r"$\dot q_j / \dot q_{j,max}$")
        ax.plot(colloc.t, colloc.u[:, j] / problem.umax, ".-", ms=3, lw=0.6, alpha=0.6, gid="u",
                label=r"$u_j / u_{max}$")
        for arc in structure.joint_arcs(j + 1):
            if arc.kind in ("velocity-bound", "angle-bound"):
                ax.axvspan(arc.start, arc.end, color=ARC_COLORS[(arc.kind, arc.side)], alpha=0.25, gid="arc")
        for e in structure.events:
            if e.joint == j + 1:
                ax.axvline(e.time, color="black", lw=0.7, ls="--", gid="event")
        ax.set_ylabel(f"joint {j + 1}")
        ax.set_ylim(-1.1, 1.1)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower left", fontsize=8, ncols=2)
    axes[-1].set_xlabel("t [s]")
    return fig
