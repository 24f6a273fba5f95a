"""Tests of the pipeline figure (the paper's Fig. 2 redone)."""
import matplotlib

matplotlib.use("Agg")

import pytest
from matplotlib.patches import FancyBboxPatch

from r3lib.plots.pipeline import STAGES, Stage, pipeline_figure


def test_the_five_stages_in_the_papers_order():
    assert [s.name for s in STAGES] == ["collocation", "structure", "BDD", "shooting", "verification"]


def test_one_box_per_stage_and_an_arrow_between_neighbours():
    fig = pipeline_figure()
    ax = fig.axes[0]
    boxes = [p for p in ax.patches if isinstance(p, FancyBboxPatch)]
    assert [b.get_gid() for b in boxes] == [f"stage{i}" for i in range(1, 6)]
    arrows = [c for c in ax.texts if c.get_gid() and c.get_gid().startswith("arrow")]
    assert [a.get_gid() for a in arrows] == [f"arrow{i}" for i in range(1, 5)]
    # boxes left to right, each arrow from one box to the next
    lefts = [b.get_x() for b in boxes]
    assert lefts == sorted(lefts)
    for i, a in enumerate(arrows):
        assert boxes[i].get_x() + boxes[i].get_width() < a.xy[0] <= boxes[i + 1].get_x() + 0.1
    names = {t.get_text() for t in ax.texts}
    assert {s.name for s in STAGES} <= names
    fig.canvas.draw()  # renders without error


def test_a_custom_pipeline_and_an_empty_one():
    fig = pipeline_figure((Stage("a", "m", "p", "c"), Stage("b", "m", "p", "c")))
    assert len([p for p in fig.axes[0].patches if p.get_gid()]) == 2
    with pytest.raises(ValueError, match="at least one stage"):
        pipeline_figure(())
