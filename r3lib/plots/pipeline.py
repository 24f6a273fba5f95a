"""The hybrid method as a pipeline (the paper's Fig. 2, sec. 3.4), drawn as boxes and arrows.

:data:`STAGES` names the five stages, what each takes and gives, and the chapter that shows it;
:func:`pipeline_figure` draws them.  Each box is a patch with ``gid`` ``"stage1"`` ... and each
arrow an annotation with ``gid`` ``"arrow1"`` ..., so that tests can find them.
"""
from __future__ import annotations

from dataclasses import dataclass

from matplotlib.figure import Figure
from matplotlib.patches import FancyBboxPatch


@dataclass(frozen=True)
class Stage:
    """One stage of the hybrid method: its name, how it is done, what it passes on, where it is shown."""

    name: str
    method: str
    passes_on: str
    chapter: str


STAGES = (
    Stage("collocation", "Hermite-Simpson,\nIPOPT, 7 → 81 points", "$x$, $u$, $\\tilde\\lambda$, $t_f$", "chapter 3"),
    Stage("structure", "arcs and switches\nread off the grid", "switching\npoints", "chapter 4"),
    Stage("BDD", "$\\tilde\\lambda$ → $\\lambda$, $\\nu$, $\\eta$\n(Remark 5)", "adjoint\nguess", "chapters 2, 5"),
    Stage("shooting", "multipoint BVP,\nCVODES, Newton", "$t_f$ to\n8 digits", "chapter 5"),
    Stage("verification", "necessary conditions\nnot imposed", "certified optimum", "chapter 5"),
)
"""The stages of Fig. 2 in order (collocation -> structure -> BDD -> shooting -> verification)."""


def pipeline_figure(stages=STAGES) -> Figure:
    """Fig. 2 redone: one box per stage (name, method, chapter) and arrows labelled with what passes."""
    if not stages:
        raise ValueError("pipeline_figure needs at least one stage")
    n = len(stages)
    fig = Figure(figsize=(2.2 * n, 2.4), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-0.15, 3 * n - 0.85)
    ax.set_ylim(0, 2.4)
    ax.set_axis_off()
    for i, stage in enumerate(stages):
        x = 3 * i
        ax.add_patch(FancyBboxPatch((x + 0.05, 0.55), 1.9, 1.4, boxstyle="round,pad=0.05",
                                    facecolor="#e8eef7", edgecolor="#34558b", gid=f"stage{i + 1}"))
        ax.text(x + 1, 1.65, stage.name, ha="center", va="center", weight="bold", fontsize=11)
        ax.text(x + 1, 1.1, stage.method, ha="center", va="center", fontsize=8)
        ax.text(x + 1, 0.3, stage.chapter, ha="center", va="center", fontsize=8, style="italic")
        if i + 1 < n:
            ax.annotate("", xy=(x + 3.0, 1.25), xytext=(x + 2.05, 1.25), gid=f"arrow{i + 1}",
                        arrowprops={"arrowstyle": "-|>", "color": "#34558b", "lw": 1.5})
            ax.text(x + 2.5, 1.5, stage.passes_on, ha="center", va="bottom", fontsize=8)
    return fig
