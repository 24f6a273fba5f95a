"""The chapter 7 numbers from sweep rows (issue 13): counts, active bounds, shadow prices, the limiting joint."""
import math

import pytest

from r3lib.model import QD_MAX
from r3lib.sweep import figures, study


def _row(tf, d, shares, certified=True, load=0.0, status=None):
    return {"objective": "time", "status": status or ("certified" if certified else "uncertified"),
            "certified": certified, "tf": tf, "load": load, "dtf_dload": 0.01, "dtf_dumax": -0.02,
            **{f"dtf_dvmax{j + 1}": d[j] for j in range(3)},
            **{f"active_share_qd{j + 1}": shares[j] for j in range(3)}}


ROWS = [_row(1.0, (-0.1, -0.5, 0.0), (0.2, 0.8, 0.0)), _row(2.0, (-1.0, -0.1, -1e-9), (0.9, 0.1, 0.0), False, 10.0),
        _row(1.0, (-1e-8, -1e-8, -1e-8), (0.0, 0.0, 0.0), load=5.0), _row(math.nan, (0, 0, 0), (0, 0, 0), status="failed")]


def test_counts_and_rows_with_a_result():
    assert study.counts(ROWS) == {"total": 4, "certified": 2, "uncertified": 1, "failed": 1, "lost": 0}
    assert len(study.with_result(ROWS)) == 3


def test_limiting_joint_by_elasticity():
    rows = study.with_result(ROWS)
    # elasticities: row 1 (0.3, 0.75, 0), row 2 (1.5, 0.075, ~0), row 3 all below LIMITING_ELASTICITY
    assert study.limiting_joints(rows) == ["joint 2", "joint 1", "none"]


def test_shadow_price_is_the_first_order_change_of_the_mean_tf():
    rows = study.with_result(ROWS)
    expected = 100 * 0.1 * QD_MAX[1] * (-0.5 - 0.1 - 1e-8) / 3 / (4.0 / 3)
    assert study.shadow_prices(rows)["vmax2"] == pytest.approx(expected, rel=1e-12)


def test_active_summary():
    a = study.active_summary(study.with_result(ROWS))
    assert a[1]["maneuvers with the bound active"] == pytest.approx(2 / 3)
    assert a[0]["active over most of the motion"] == pytest.approx(1 / 3)
    assert a[2]["mean share where active"] == 0.0


def test_figures_draw_certified_and_uncertified():
    rows = study.with_result(ROWS)
    for draw in (figures.active_figure, figures.tf_figure, figures.load_figure, figures.elasticity_figure):
        assert draw(rows).axes


def test_structure_text_has_a_code_for_every_arc_kind():
    """A new kind of arc (e.g. singular, issue 12) must not make a sweep row fail."""
    from r3lib.indirect.structure import ARC_KINDS
    from r3lib.sweep.row import structure_text
    from r3lib.indirect import Arc, Structure

    arcs = [Arc("control-bound", 1, 0, 0.1, 1), Arc("singular", 1, 0.1, 0.2, 0), Arc("control-bound", 1, 0.2, 0.5, -1),
            Arc("control-bound", 2, 0, 0.5, 1), Arc("control-bound", 3, 0, 0.5, -1)]
    assert structure_text(Structure(tuple(arcs), 0.5)) == "1: b+ s b- | 2: b+ | 3: b-"
    from r3lib.sweep import row
    assert set(row._ARC_CODES) == set(ARC_KINDS)


def test_version_change_matches_maneuvers_by_their_inputs():
    from r3lib.sweep.maneuvers import INPUT_COLUMNS

    def versioned(k, certified, tf, structure="s"):
        return {**dict(zip(INPUT_COLUMNS, (k, 0, 0, 1, 1, 1, 5.0, 7.5))), "certified": certified, "tf": tf,
                "structure": structure}

    old = [versioned(0, True, 1.0), versioned(1, False, 2.0), versioned(2, True, 0.5, "a"), versioned(3, True, 0.7),
           versioned(9, True, 3.0)]
    new = [versioned(3, False, 0.7), versioned(2, True, 0.5 + 1e-6, "b"), versioned(1, True, 2.0),
           versioned(0, True, 1.0 + 1e-12), versioned(8, True, 1.0)]
    v = study.version_change(old, new)
    assert (v["shared"], v["certified old"], v["certified new"], v["gained"], v["lost"]) == (4, 3, 3, 1, 1)
    assert [(key[0], a, b, sa, sb) for key, a, b, sa, sb in v["other extremal"]] == [(2, 0.5, 0.5 + 1e-6, "a", "b")]


def test_differing_joints_of_two_structure_texts():
    assert study.differing_joints("1: b+ b- | 2: b+ v+ b- | 3: b-", "1: b+ b- | 2: b+ b- | 3: b-") == [2]
    assert study.differing_joints("1: b+ | 2: b+ | 3: b-", "1: b+ | 2: b+ | 3: b-") == []
