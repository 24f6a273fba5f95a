"""Tests of r3lib.studies.seven_points (the checks of Table 1's 7-point row)."""
import numpy as np
import pytest

from r3lib.studies import seven_points as sp
from r3lib.collocation import solve_collocation
from r3lib.problem import Problem


@pytest.fixture(scope="module")
def problem() -> Problem:
    return Problem.paper()


@pytest.fixture(scope="module")
def ours(problem):
    return solve_collocation(problem, 7)


def test_the_rebuilt_nlp_is_the_library_nlp(problem, ours):
    r = sp.solve_variant(problem, sp.Variant())
    assert r["status"] == "solved" and r["tf"] == pytest.approx(ours.tf, abs=1e-9)
    v = sp.violation(problem, sp.Variant(), ours.x, ours.u, ours.tf)
    assert v["defect"] < 1e-9 and v["bounds"] == 0.0 and v["boundary"] < 1e-12


def test_variants_change_the_nlp(problem, ours):
    midpoints = sp.solve_variant(problem, sp.Variant(midpoint_bounds=True))
    assert midpoints["tf"] > ours.tf + 1e-4  # more constraints, a larger minimum time
    # our point violates the midpoint bounds (the velocities overshoot between grid points)
    assert sp.violation(problem, sp.Variant(midpoint_bounds=True), ours.x, ours.u, ours.tf)["bounds"] > 1e-3
    no_x7 = sp.solve_variant(problem, sp.Variant(x7=False))
    assert no_x7["x"].shape == (7, 6) and no_x7["tf"] == pytest.approx(ours.tf, abs=1e-9)


def test_fixed_tf_gives_a_feasible_point(problem):
    r = sp.solve_variant(problem, sp.Variant(), tf=0.6)
    v = sp.violation(problem, sp.Variant(), r["x"], r["u"], r["tf"])
    assert r["status"] == "solved" and r["tf"] == 0.6 and v["defect"] < 1e-8 and v["bounds"] < 1e-9


def test_iterates_end_with_the_solution(problem, ours):
    its = sp.iterates(problem, 7, "sqp", max_iter=20)
    assert [it["iteration"] for it in its] == list(range(1, len(its) + 1))
    assert its[-1]["status"] == "Solve_Succeeded" and its[-1]["tf"] == pytest.approx(ours.tf, abs=1e-8)
    assert all(it["max_defect"] > 0 for it in its[:-1]) and np.isnan(its[-1]["max_defect"])


def test_variant_checks_its_controls():
    with pytest.raises(ValueError, match="controls must be one of"):
        sp.Variant(controls="cubic")
