"""Tests of r3lib.studies.survey (the hybrid method on several maneuvers, refusals kept as outcomes) and of hybrid.Outcome's short reason."""
import pytest

from r3lib.studies.survey import survey
from r3lib.indirect import without_failure_details
from r3lib.problem import Problem


@pytest.fixture(scope="module")
def outcomes():
    return survey({"paper": Problem.paper(), "load 1 kg": Problem.paper(load=1.0)})


def test_paper_maneuver_is_solved_and_verified(outcomes):
    paper = outcomes[0]
    assert paper.refusal is None and paper.structure.ns == 8
    assert paper.result.tf == pytest.approx(0.49518904, abs=5e-9)
    name, tf, structure, outcome = paper.row()
    assert (name, tf) == ("paper", "0.49523")
    assert structure.startswith("8 points: en2, en3, en1")
    assert "verified: True" in outcome


def test_load_1kg_is_refused_by_the_verification_with_its_message(outcomes):
    one = outcomes[1]
    assert one.structure is not None and one.result is None
    assert one.refusal and one.row()[2].endswith("shooting refused")
    assert one.row()[3] == without_failure_details(one.refusal)  # the table's text: the same on every machine


def test_a_paper_grid_that_does_not_converge_is_skipped(monkeypatch):
    """IPOPT stopping on one paper grid (here 47 points, as on one maneuver of chapter 7's slice)
    does not cost the maneuver its result: the grid is named in the attempts and the next grid is
    warm-started from the last one that converged."""
    import r3lib.hybrid as hy
    from r3lib.errors import ConvergenceError

    real = hy.solve_collocation

    def flaky(problem, grid, **kw):
        if grid == 47:
            raise ConvergenceError("IPOPT did not converge on 47 grid points: Solved_To_Acceptable_Level")
        return real(problem, grid, **kw)

    monkeypatch.setattr(hy, "solve_collocation", flaky)
    outcome = hy.solve(hy.Problem(), regularize=False)
    assert outcome.certified
    assert [s.stats.grid for s in outcome.collocation][:4] == [7, 13, 21, 81]
    assert any("collocation on 47 points skipped" in a for a in outcome.attempts)


def test_ipopt_infeasible_on_one_grid_only_is_skipped_and_on_two_in_a_row_is_bad_input(monkeypatch):
    """IPOPT's infeasibility on the 7-point grid alone (a maneuver of chapter 7's sweep, feasible on 13
    points and finer) skips that grid; on two grids in a row it is an infeasible problem."""
    import r3lib.hybrid as hy
    from r3lib.collocation import InfeasibleProblemError

    real = hy.solve_collocation

    def infeasible_on(grids):
        def fake(problem, grid, **kw):
            if grid in grids:
                raise InfeasibleProblemError(f"IPOPT found no feasible point on {grid} grid points")
            return real(problem, grid, **kw)
        return fake

    attempts = []
    monkeypatch.setattr(hy, "solve_collocation", infeasible_on({7}))
    sols = hy._paper_collocations(hy.Problem(), (7, 13, 21), attempts)
    assert [s.stats.grid for s in sols] == [13, 21] and "collocation on 7 points skipped" in attempts[0]
    monkeypatch.setattr(hy, "solve_collocation", infeasible_on({7, 13}))
    with pytest.raises(InfeasibleProblemError, match="13 grid points"):
        hy._paper_collocations(hy.Problem(), (7, 13, 21), [])


def test_the_obstacle_of_an_uncertified_outcome_is_the_arc_finding_and_the_first_singular_refusal():
    from r3lib.hybrid import NOT_SHRINKING, Outcome

    attempts = ["81 points: u1 lies between its bounds at consecutive grid points t = 0.1, 0.2: ...",
                f"{NOT_SHRINKING} over 0.1 s on a mesh refined twice there (before 0.1 s): not a short arc",
                "120 points (singular arcs): the first refusal", "120 points (bridging reader, singular arcs): later"]
    outcome = Outcome(None, [], None, attempts)
    assert outcome.obstacle == f"{attempts[1]}; {attempts[2]}"
    assert Outcome(None, [], None, attempts[:1]).obstacle == attempts[0]


def test_singular_attempts_are_those_of_a_reader_with_singular_arcs_not_those_that_mention_them():
    from r3lib.hybrid import singular_attempts

    attempts = ["81 points: a singular arc or a cluster of switches the grid does not resolve (singular arcs)",
                "120 points (singular arcs): refused", "120 points (cruises, singular arcs): refused too"]
    assert singular_attempts(attempts) == attempts[1:]


def test_a_refined_mesh_where_ipopt_fails_is_solved_with_a_small_energy_term(monkeypatch):
    import r3lib.hybrid as hy
    from r3lib.collocation import refine
    from r3lib.errors import ConvergenceError

    sol = refine(hy.Problem.paper(), (7, 13))[-1]
    real = hy.solve_collocation

    def flaky(problem, grid, guess=None, **kw):
        if problem.objective != "regularized":
            raise ConvergenceError("IPOPT did not converge: Maximum_Iterations_Exceeded after 3000 iterations")
        return real(problem, grid, guess=guess, **kw)

    monkeypatch.setattr(hy, "solve_collocation", flaky)
    attempts = []
    out = hy._refined_collocation(hy.Problem.paper(), sol, [0.2], attempts)
    assert out.problem == hy.Problem.paper() and out.objective == out.tf and out.stats.grid > 13
    assert len(attempts) == 1 and f"solved as tf + {hy.MESH_EPSILON:g} int sum u^2" in attempts[0]
    with pytest.raises(ConvergenceError):  # only a minimum time gets the energy term
        hy._refined_collocation(hy.Problem.paper("energy", tf=0.6), sol, [0.2], [])
