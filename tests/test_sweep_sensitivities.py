"""The sweep's sensitivities from multipliers against finite differences on the paper's maneuver (issue 13)."""
import pytest

from r3lib.hybrid import solve
from r3lib.problem import Problem
from r3lib.sweep import fd_check


@pytest.fixture(scope="module")
def rows():
    outcome = solve(Problem.paper())
    assert outcome.certified
    return fd_check.check_outcome(outcome, shooting=True)


def test_multipliers_match_the_nlp_finite_differences(rows):
    """The same NLP at p +- h: agreement to NLP_RTOL (1e-3) relative plus NLP_ATOL (1e-6) absolute."""
    bad = [r for r in rows if not r["nlp_agrees"]]
    assert not bad, bad


def test_multipliers_match_the_exact_optimum_as_elasticities(rows):
    """The certified BVP at p +- h: the elasticities (dtf/dp) p/tf agree within ELASTICITY_ATOL (1e-3)."""
    bad = [r for r in rows if not r["shooting_agrees"]]
    assert not bad, bad


def test_signs(rows):
    """Faster joints and a larger control bound shorten the motion, a load lengthens it."""
    sign = {r["parameter"]: r["fd_shooting"] for r in rows}
    assert all(sign[p] < 0 for p in ("vmax1", "vmax2", "vmax3", "umax")) and sign["load"] > 0
