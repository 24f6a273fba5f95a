"""The figures of chapter 7 from a sweep's rows (issue 13).

Every function returns a new :class:`matplotlib.figure.Figure` (not managed by
pyplot).  Uncertified maneuvers are drawn too, in their own colour or marker,
never left out.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .study import column, elasticities

COLORS = {True: "tab:blue", False: "tab:orange"}
LABELS = {True: "certified", False: "uncertified (finest collocation)"}


def _split(rows: list[dict]) -> dict[bool, list[dict]]:
    return {c: [r for r in rows if r["certified"] == c] for c in (True, False)}


def active_figure(rows: list[dict]) -> Figure:
    """Per joint, the histogram of the share of tf its velocity bound is active (maneuvers where it is)."""
    fig = Figure(figsize=(9, 2.8), layout="constrained")
    axes = fig.subplots(1, 3, sharey=True)
    bins = np.linspace(0, 1, 11)
    for j, ax in enumerate(axes, start=1):
        parts = _split(rows)
        data = [column(parts[c], f"active_share_qd{j}") for c in (True, False)]
        data = [d[d > 0] for d in data]
        ax.hist(data, bins=bins, stacked=True, color=[COLORS[True], COLORS[False]],
                label=[LABELS[True], LABELS[False]])
        ax.set_xlabel(rf"share of $t_f$ with $|\dot q_{j}| = \dot q_{{{j},\max}}$ [-]")
        ax.set_title(f"joint {j}")
    axes[0].set_ylabel("maneuvers [-]")
    axes[0].legend(fontsize="small")
    return fig


def tf_figure(rows: list[dict]) -> Figure:
    """The distribution of the minimum time, certified and uncertified stacked."""
    fig = Figure(figsize=(6, 3), layout="constrained")
    ax = fig.subplots()
    parts = _split(rows)
    bins = np.linspace(0, max(column(rows, "tf").max(), 1e-9), 21)
    ax.hist([column(parts[c], "tf") for c in (True, False)], bins=bins, stacked=True,
            color=[COLORS[True], COLORS[False]], label=[LABELS[True], LABELS[False]])
    ax.set_xlabel(r"minimum time $t_f$ [s]")
    ax.set_ylabel("maneuvers [-]")
    ax.legend(fontsize="small")
    return fig


def slice_figure(rows: list[dict]) -> Figure:
    """The minimum time over the (q1, q2) targets of a slice sweep, as a map; uncertified cells marked x."""
    q1, q2 = np.unique(column(rows, "qf_1")), np.unique(column(rows, "qf_2"))
    tf = np.full((len(q2), len(q1)), np.nan)
    for r in rows:
        tf[np.searchsorted(q2, r["qf_2"]), np.searchsorted(q1, r["qf_1"])] = r["tf"]
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    mesh = ax.pcolormesh(q1, q2, tf, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=r"minimum time $t_f$ [s]")
    bad = [r for r in rows if not r["certified"]]
    ax.plot([r["qf_1"] for r in bad], [r["qf_2"] for r in bad], "x", color="white", ms=5, label="uncertified")
    ax.plot(rows[0]["q0_1"], rows[0]["q0_2"], "*", color="red", ms=10, label="start $q_0$")
    ax.set_xlabel(r"target $q_{1,f}$ [rad]")
    ax.set_ylabel(r"target $q_{2,f}$ [rad]")
    ax.legend(fontsize="small", loc="upper right")
    return fig


def load_figure(rows: list[dict]) -> Figure:
    """Minimum time against the load, and the multiplier sensitivity dtf/dload against the load."""
    fig = Figure(figsize=(9, 3), layout="constrained")
    ax_tf, ax_d = fig.subplots(1, 2)
    for c, part in _split(rows).items():
        ax_tf.plot(column(part, "load"), column(part, "tf"), "o", ms=3, color=COLORS[c], label=LABELS[c])
        ax_d.plot(column(part, "load"), 1e3 * column(part, "dtf_dload"), "o", ms=3, color=COLORS[c])
    ax_tf.set_xlabel("load [kg]")
    ax_tf.set_ylabel(r"minimum time $t_f$ [s]")
    ax_tf.legend(fontsize="small")
    ax_d.set_xlabel("load [kg]")
    ax_d.set_ylabel(r"$\partial t_f / \partial m_L$ [ms/kg]")
    return fig


def elasticity_figure(rows: list[dict]) -> Figure:
    """Per joint, the distribution of the elasticity of tf to its velocity bound, in percent."""
    fig = Figure(figsize=(6, 3), layout="constrained")
    ax = fig.subplots()
    e = 100 * elasticities(rows)
    ax.boxplot([e[:, j] for j in range(3)], tick_labels=["joint 1", "joint 2", "joint 3"])
    ax.set_ylabel(r"$-\frac{\partial t_f}{\partial \dot q_{j,\max}} \frac{\dot q_{j,\max}}{t_f}$ [%/100 %]")
    return fig
