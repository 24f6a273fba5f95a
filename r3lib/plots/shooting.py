"""Figures of the hybrid method: the paper's Fig. 3 (collocation against shooting)
and Fig. 4 (the switching structure).

Each function returns a new :class:`matplotlib.figure.Figure` (not managed by
pyplot).  Lines and bars carry a ``gid`` so that tests can find them:
``"collocation"``, ``"shooting"``, ``"collocation-bdd"`` in Fig. 3, and
``"arc:<kind>:<side>"`` and ``"touch:<kind>"`` in Fig. 4, ``"touch"`` and ``"bound"`` in the
figure of an angle touch point (:func:`touch_figure`).
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..indirect import ShootingSolution, Structure, collocation_adjoints

ARC_STYLE = {
    ("control-bound", 1): ("tab:red", r"$u_i = +u_{max}$"),
    ("control-bound", -1): ("tab:blue", r"$u_i = -u_{max}$"),
    ("velocity-bound", 1): ("tab:orange", r"$\dot q_i = +\dot q_{i,max}$"),
    ("velocity-bound", -1): ("tab:cyan", r"$\dot q_i = -\dot q_{i,max}$"),
    ("angle-bound", 1): ("tab:purple", r"$q_i = +q_{i,max}$"),
    ("angle-bound", -1): ("tab:pink", r"$q_i = -q_{i,max}$"),
    ("free", 0): ("0.8", r"$|u_i| < u_{max}$"),
    ("clipped", 0): ("0.6", "clip law"),
    ("singular", 0): ("tab:green", r"singular $u_i$"),
    ("cruise", 0): ("tab:olive", r"cruise: $u_i$ by the second criterion"),
    ("held", 1): ("gold", r"$\dot q_i = +\dot q_{i,max}$ held by $u_k$, $|u_i| = u_{max}$"),
    ("held", -1): ("tab:gray", r"$\dot q_i = -\dot q_{i,max}$ held by $u_k$, $|u_i| = u_{max}$"),
    ("holding", 0): ("tab:brown", r"holding: $u_i$ keeps $\ddot q_k = 0$"),
}
"""Colour and legend label of each kind of arc (kind, side) in Fig. 4."""

ARC_COLORS = {key: color for key, (color, _) in ARC_STYLE.items()}

_ROWS = (
    ("qd", r"$\dot q_{%d}$ [rad/s]"),
    ("u", r"$u_{%d}$ [V]"),
    ("lam1", r"$\lambda_{%d}$ [%s]"),
    ("lam2", r"$\lambda_{%d}$ [%s]"),
)

HAMILTONIAN_UNITS = {"time": "", "energy": r"V^2", "power": r"rad^2\,V^2/s^2"}
"""Units of H (eq. 16) per objective: the integrand's (J1 = tf: H = -1 is dimensionless, eq. 25)."""

MIN_RELATIVE_RANGE = 0.1
"""Smallest y range of an adjoint panel, relative to the largest |value| drawn in it."""


def adjoint_units(objective: str) -> tuple[str, str]:
    """Mathtext units of lambda_1..3 (adjoints of q) and lambda_4..6 (of qd).

    H = lambda_q^T qd + lambda_qd^T qdd + L has the units of L, so lambda_q has
    those of L times s/rad and lambda_qd those of L times s^2/rad: for the
    minimum time (H = -1 dimensionless) s/rad and s^2/rad.
    """
    if objective not in HAMILTONIAN_UNITS:
        raise ValueError(f"unknown objective {objective!r}: expected one of {tuple(HAMILTONIAN_UNITS)}")
    h = HAMILTONIAN_UNITS[objective]
    prefix = h + r"\," if h else ""
    return rf"${prefix}\mathrm{{s/rad}}$", rf"${prefix}\mathrm{{s^2/rad}}$"


def readable_range(ax, values: list[np.ndarray], fraction: float = MIN_RELATIVE_RANGE) -> None:
    """Widen the y range to at least ``fraction`` of the largest |value| (centred on the
    data), so that a tiny gap (lambda_1: 2e-4 relative) is not blown up to full height."""
    data = np.concatenate([np.ravel(v) for v in values])
    lo, hi = float(np.min(data)), float(np.max(data))
    need = fraction * float(np.max(np.abs(data)))
    if hi - lo < need:
        mid = (lo + hi) / 2
        ax.set_ylim(mid - need / 2, mid + need / 2)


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
    units = dict(zip(("lam1", "lam2"), adjoint_units(shooting.problem.objective)))
    for r, (key, label) in enumerate(_ROWS):
        adjoint = key.startswith("lam")
        for j in range(3):
            ax = axes[r, j]
            drawn = [raw[key][:, j], shoot_rows[key][:, j]]
            ax.plot(colloc.t, raw[key][:, j], "-.", color="tab:blue", lw=1.2, gid="collocation",
                    label=f"collocation ({len(colloc.t)} points)" + (r", estimate $\tilde\lambda$" if adjoint else ""))
            if show_bdd and adjoint:
                ax.plot(colloc.t, bdd[key][:, j], ":", color="tab:green", lw=2.2, gid="collocation-bdd",
                        label=r"$\tilde\lambda$ converted to BDD (Remark 5)")
                drawn.append(bdd[key][:, j])
            ax.plot(shooting.trajectory.t, shoot_rows[key][:, j], "-", color="black", lw=1.0, gid="shooting",
                    label=r"multiple shooting, $\lambda$ (BDD)" if adjoint else "multiple shooting")
            index = j + 1 + (3 if key == "lam2" else 0)
            if adjoint:
                ax.set_ylabel(label % (index, units[key]))
                readable_range(ax, drawn)
            else:
                ax.set_ylabel(label % index)
            ax.grid(alpha=0.3)
            if r == len(_ROWS) - 1:
                ax.set_xlabel("t [s]")
    handles, labels = axes[2, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside upper center", ncols=3)
    return fig


def touch_figure(colloc, shooting: ShootingSolution, joint: int) -> Figure:
    """Fig. 3 for the joint of an angle touch point: q_joint against its bound, qd_joint,
    u_joint and the q-adjoint lambda_joint of the collocation (estimate, converted to BDD on
    velocity arcs) and of the shooting solution (BDD), whose lambda_joint jumps by -2 nu q_joint
    at every angle touch of the joint (marked, gid ``"touch"``)."""
    problem, traj, j = shooting.problem, shooting.trajectory, joint - 1
    lam = collocation_adjoints(colloc, shooting.structure)[0]
    unit = adjoint_units(problem.objective)[0]
    rows = ((colloc.x[:, j], traj.y[:, j], f"$q_{joint}$ [rad]"),
            (colloc.x[:, 3 + j], traj.y[:, 3 + j], rf"$\dot q_{joint}$ [rad/s]"),
            (colloc.u[:, j], traj.u[:, j], f"$u_{joint}$ [V]"),
            (lam[:, j], traj.y[:, 6 + j], rf"$\lambda_{joint}$ [{unit}]"))
    fig = Figure(figsize=(9, 8), layout="constrained")
    axes = fig.subplots(len(rows), 1, sharex=True)
    for ax, (c, s, label) in zip(axes, rows):
        ax.plot(colloc.t, c, "-.", color="tab:blue", lw=1.2, gid="collocation", label=f"collocation ({len(colloc.t)} points)")
        ax.plot(traj.t, s, "-", color="black", lw=1.0, gid="shooting", label=r"multiple shooting, $\lambda$ (BDD)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for jump in shooting.jumps():
        if (jump["kind"], jump["joint"]) != ("angle-touch", joint):
            continue
        side = int(np.sign(shooting.state([jump["time"]])[0, j]))
        axes[0].axhline(side * problem.q_max[j], color=ARC_COLORS[("angle-bound", side)], ls="--", gid="bound",
                        label=f"bound $q_{joint} = {side * problem.q_max[j]:+g}$")
        for ax in axes:
            ax.axvline(jump["time"], color=ARC_COLORS[("angle-bound", side)], lw=0.8, ls=":", gid="touch")
        axes[-1].annotate(rf"touch: $\nu$ = {jump['nu']:.3g}", (jump["time"], 0.9), xycoords=("data", "axes fraction"),
                          xytext=(4, 0), textcoords="offset points", fontsize=8)
    readable_range(axes[-1], [rows[-1][0], rows[-1][1]])
    axes[-1].set_xlabel("t [s]")
    handles = [h for ax in axes[:1] for h in ax.get_legend_handles_labels()[0]]
    fig.legend(handles=handles, loc="outside upper center", ncols=3)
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
    for s in structure.touches:  # touch points: a diamond on the bar of their joint
        ax.plot([s.time], [3 - s.joint], "D", color="black", ms=5, gid=f"touch:{s.kind}")
    ax.set_yticks([2, 1, 0], ["joint 1", "joint 2", "joint 3"])
    ax.set_xlim(0, structure.tf)
    ax.set_xlabel("t [s]")
    if title:
        ax.set_title(title)
    handles = [Patch(facecolor=color, edgecolor="black", label=label)
               for k, (color, label) in ARC_STYLE.items() if k in seen]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.28), ncols=len(handles), fontsize=8)
    return fig


OVERLAY_ROWS = (("estimated", 0.5, 0.18), ("final", 1.0, -0.18))
"""Fig. 4 overlay: (which structure, bar alpha, offset of its bar from the joint's row)."""


def _arc_bars(ax, structure: Structure, alpha: float, offset: float, half_height: float) -> set:
    """One bar per arc of ``structure`` in the row of its joint, shifted by ``offset``; the kinds drawn."""
    seen = set()
    for arc in structure.arcs:
        key = (arc.kind, arc.side)
        y = 3 - arc.joint + offset
        ax.broken_barh([(arc.start, arc.end - arc.start)], (y - half_height, 2 * half_height),
                       facecolors=ARC_COLORS[key], alpha=alpha, edgecolor="black", linewidth=0.5,
                       gid=f"arc:{arc.kind}:{arc.side}")
        seen.add(key)
    return seen


def figure4_overlay(estimated: Structure, final: Structure, title: str | None = None) -> Figure:
    """Paper Fig. 4 with both structures in one axes: per joint the estimated arcs
    (upper, light) above the final ones (lower), and the final switching points
    numbered 1 to NS in time order, as the columns of Table 2."""
    if estimated.ns != final.ns:
        raise ValueError(f"the structures differ: {estimated.ns} estimated against {final.ns} final switching points")
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    ax = fig.add_subplot()
    seen = set()
    for (which, alpha, offset), structure in zip(OVERLAY_ROWS, (estimated, final)):
        seen |= _arc_bars(ax, structure, alpha, offset, 0.15)
    for n, t in enumerate(final.switching_times, start=1):
        ax.axvline(t, color="0.3", lw=0.6, ls=":", gid="switch")
        ax.text(t, 2.62, str(n), ha="center", va="bottom", fontsize=9, fontweight="bold", gid=f"point:{n}")
    ticks = [3 - j + off for j in (1, 2, 3) for _, _, off in OVERLAY_ROWS]
    ax.set_yticks(ticks, [f"joint {j}, {which}" for j in (1, 2, 3) for which, _, _ in OVERLAY_ROWS], fontsize=8)
    ax.set_ylim(-0.45, 2.85)
    ax.set_xlim(0, max(estimated.tf, final.tf))
    ax.set_xlabel("t [s]")
    if title:
        ax.set_title(title, fontsize=10)
    handles = [Patch(facecolor=color, edgecolor="black", label=label)
               for k, (color, label) in ARC_STYLE.items() if k in seen]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncols=len(handles), fontsize=9)
    return fig


def hamiltonian_figure(sol: ShootingSolution) -> Figure:
    """H + 1 along the shooting solution (zero for the minimum-time motion, eq. 25)."""
    fig = Figure(figsize=(7, 2.6), layout="constrained")
    ax = fig.add_subplot()
    time = sol.problem.objective == "time"
    ref = -1.0 if time else float(np.mean(sol.trajectory.H))
    ax.plot(sol.trajectory.t, sol.trajectory.H - ref, lw=0.8, gid="hamiltonian")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$H(t) + 1$" if time else r"$H(t) - \bar H$ (mean)")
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
