"""The regularized minimum time tf + epsilon int sum u_i^2 (issue 12): problem, collocation, BVP."""
import numpy as np
import pytest

from r3lib import cli, paper
from r3lib.collocation import refine, solve_collocation
from r3lib.errors import StructureError
from r3lib.hybrid import solve
from r3lib.indirect import regularization as rg
from r3lib.indirect.reader import Tolerances, read_structure
from r3lib.indirect.solution import shoot
from r3lib.indirect.structure import Structure
from r3lib.problem import Problem

PAPER = Problem.paper()


@pytest.mark.parametrize("kwargs, message", [
    ({"objective": "regularized"}, "positive weight epsilon"),
    ({"objective": "regularized", "epsilon": -1.0}, "positive weight epsilon"),
    ({"objective": "regularized", "epsilon": 1e-3, "tf": 0.5}, "free final time"),
    ({"objective": "time", "epsilon": 1e-3}, "belong to the 'regularized' objective"),
    ({"objective": "regularized", "epsilon": 1e-3, "regularized_joints": (4,)}, "joints 1, 2 or 3"),
])
def test_bad_regularized_problems_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Problem.paper(**kwargs)


def test_running_cost_and_weights():
    """epsilon sum w_i u_i^2 with w_i = 1 on the regularized joints; all three is the default."""
    u = np.array([1.0, 2.0, 3.0])
    full = rg.regularized(PAPER, 0.5)
    one = full.with_(regularized_joints=(2,))
    assert full.running_cost(np.zeros(3), u) == pytest.approx(0.5 * 14.0)
    assert one.running_cost(np.zeros(3), u) == pytest.approx(0.5 * 4.0)
    assert full.with_(regularized_joints=(3, 1, 2)).regularized_joints is None
    assert full.free_tf and one.energy_weights == (0.0, 1.0, 0.0)


def test_collocation_value_is_concave_in_epsilon_with_slope_the_energy():
    """V(eps) = min tf + eps E: by the envelope theorem dV/deps = E(eps), checked by central
    differences on one grid; tf(eps) lies above the minimum time on that grid; H = -1 as well as
    the minimum-time collocation's adjoint estimates give it on the same grid."""
    grid, eps, h = 21, 1e-3, 1e-5
    t_min = refine(PAPER, (7, 13, grid))[-1]
    base = solve_collocation(rg.regularized(PAPER, eps), grid, guess=t_min)
    v = {s: solve_collocation(rg.regularized(PAPER, eps + s * h), grid, guess=base).objective for s in (-1, 1)}
    assert (v[1] - v[-1]) / (2 * h) == pytest.approx(base.x[-1, 6], rel=1e-4)
    assert base.objective == pytest.approx(base.tf + eps * base.x[-1, 6], rel=1e-12)
    assert t_min.tf < base.tf < t_min.tf + eps * base.x[-1, 6]
    assert np.abs(base.hamiltonian() + 1).max() < 2 * np.abs(t_min.hamiltonian() + 1).max()


def test_one_joint_regularized_carries_its_energy_only():
    """x7 is the Hermite-Simpson quadrature of u1^2 alone (the midpoint control is the mean)."""
    sol = refine(rg.regularized(PAPER, 1e-3).with_(regularized_joints=(1,)), (7, 13, 21))[-1]
    u1, h = sol.u[:, 0], np.diff(sol.t)
    simpson = np.sum(h / 6 * (u1[:-1] ** 2 + (u1[:-1] + u1[1:]) ** 2 + u1[1:] ** 2))
    assert sol.x[-1, 6] == pytest.approx(simpson, rel=1e-8)
    assert sol.x[-1, 6] < 0.5 * np.sum(h[:, None] / 6 * (sol.u[:-1] ** 2 + (sol.u[:-1] + sol.u[1:]) ** 2 + sol.u[1:] ** 2))


@pytest.fixture(scope="module")
def certified():
    """The paper's maneuver, regularized with epsilon = 1e-3, by the hybrid method."""
    outcome = solve(rg.regularized(PAPER, 1e-3))
    assert outcome.certified, outcome.reason
    return outcome


def test_regularized_problem_is_certified_and_brackets_the_minimum_time(certified):
    """The BVP with the clipped stationary controls and H(tf) = -1 converges and verifies; its
    bracket contains the paper's multiple-shooting t_min, and its value agrees with the finest
    collocation."""
    sh = certified.result.shooting
    lower, upper = rg.bracket(sh)
    assert lower < paper.TABLE1_SHOOTING["tf"] < upper == sh.tf
    assert abs(sh.trajectory.H + 1).max() < 1e-8
    assert sh.objective == pytest.approx(certified.finest.objective, rel=1e-5)


def test_structure_read_again_from_a_certified_solution_is_its_own(certified):
    sh = certified.result.shooting
    again = read_structure(rg.trajectory_sample(sh), Tolerances())
    assert [(a.joint, a.kind, a.side) for a in again.arcs] == [(a.joint, a.kind, a.side) for a in sh.structure.arcs]
    assert np.allclose(again.switching_times, sh.switching_times, atol=2e-3)


def test_continuation_steps_are_certified_and_their_brackets_shrink(certified):
    """epsilon 1e-3 -> 8.1e-4 in steps of 0.9: every step certified; tf falls and E grows as
    epsilon falls (V concave); every bracket contains the paper's t_min and lies inside the one
    before."""
    steps = rg.continuation(certified.result.shooting, epsilon_min=8.1e-4, factor=0.9)
    assert steps.last.problem.epsilon == pytest.approx(8.1e-4) and all(s.certified for s in steps.solutions)
    rows = steps.rows()
    for (_, tf0, e0, lo0, hi0), (_, tf1, e1, lo1, hi1) in zip(rows[:-1], rows[1:]):
        assert tf1 < tf0 and e1 > e0 and lo0 < lo1 < paper.TABLE1_SHOOTING["tf"] < hi1 < hi0


def test_partial_regularization_is_refused_by_the_bvp(certified):
    one = rg.regularized(PAPER, 1e-3).with_(regularized_joints=(1,))
    with pytest.raises(StructureError, match="needs all three"):
        shoot(one, certified.result.shooting.structure.with_times(
            certified.result.shooting.switching_times, certified.result.shooting.tf), certified.finest)


def test_empty_arcs_are_dropped_and_alike_neighbours_merge():
    """A saturated arc of negative predicted length between two free arcs: one free arc remains;
    a free arc of negative length between two saturated ones of opposite sides: they meet in its
    middle."""
    kinds = [("control-bound", 1), ("free", 0), ("control-bound", 1), ("free", 0)]
    arcs = rg._without_empty_arcs(kinds, [0.0, 0.2, 0.3, 0.29, 0.5], 2)
    assert [(a.kind, a.side, a.start, a.end) for a in arcs] == [("control-bound", 1, 0.0, 0.2), ("free", 0, 0.2, 0.5)]
    arcs = rg._without_empty_arcs([("control-bound", 1), ("free", 0), ("control-bound", -1)], [0.0, 0.3, 0.28, 0.5], 1)
    assert [(a.side, a.end) for a in arcs] == [(1, pytest.approx(0.29)), (-1, 0.5)]
    Structure(tuple(arcs) + tuple(rg._without_empty_arcs([("free", 0)], [0.0, 0.5], j)[0] for j in (2, 3)), 0.5,
              "regularized")
    arcs = rg._without_empty_arcs([("free", 0), ("control-bound", 1)], [0.0, 0.52, 0.5], 3)
    assert [(a.kind, a.start, a.end) for a in arcs] == [("free", 0.0, 0.5)]  # the last arc dropped: still ends at tf


def test_cli_regularized_needs_epsilon(capsys):
    assert cli.main(["solve", "--objective", "regularized", "--grids", "7"]) == 2
    assert "epsilon" in capsys.readouterr().err
    assert cli.main(["solve", "--objective", "regularized", "--epsilon", "1e-3", "--grids", "7,13"]) == 0
    assert "regularized" in capsys.readouterr().out


def test_regularized_controls_figure_has_a_line_per_epsilon():
    from r3lib.plots.regularization import regularized_controls_figure
    from r3lib.studies.regularization import epsilon_chain
    chain = epsilon_chain(PAPER, grid=21, epsilons=(1e-2, 1e-3))
    fig = regularized_controls_figure({s.epsilon: s.solution for s in chain}, refine(PAPER, (7, 13, 21))[-1], 7.5)
    for ax in fig.axes:
        assert sorted(line.get_gid() for line in ax.lines) == ["epsilon=0.001", "epsilon=0.01", "minimum time"]


def test_uncertified_minimum_time_comes_with_the_certified_regularized_motion(monkeypatch):
    """A maneuver of the random set whose minimum time is not certified from its minimum-time
    collocations (maneuver 18 of ``benchmarks/maneuvers.py``, seed 1: Newton fails on its singular
    hypotheses; the last stage, which certifies it from the regularized collocation, left out):
    the outcome carries the regularized problem's certified motion, whose bracket holds the
    collocation's minimum time, in the JSON and the summary line."""
    from r3lib import hybrid

    monkeypatch.setattr(hybrid, "_regularized_limit", lambda *args: (None, None))
    outcome = solve(Problem((-1.623, -0.835, -0.866), (-0.773, -0.526, 0.307), load=14.58))
    assert not outcome.certified and outcome.regularized.certified
    out = outcome.as_dict()["regularized"]
    lo, hi = out["t_min_bracket"]
    assert out["certified"] and out["epsilon"] == 1e-3 and lo < outcome.finest.tf < hi == out["tf"]
    assert "regularized (epsilon = 0.001) certified: t_min in" in outcome.summary()


def test_a_chain_step_that_stops_short_from_its_warm_start_is_solved_from_the_refinement(monkeypatch):
    """epsilon_chain warm-starts each epsilon from the last; where IPOPT stops short of its
    tolerance from there, the step is solved from the paper's grid refinement as the first one is
    (and an infeasible problem is still an error)."""
    from r3lib.collocation.solve import InfeasibleProblemError
    from r3lib.errors import ConvergenceError
    from r3lib.studies import regularization as sr
    calls = []

    def refined(problem, grid):
        calls.append(("refined", problem.epsilon))
        return "cold"

    def warm(problem, grid, guess):
        calls.append(("warm", problem.epsilon))
        raise ConvergenceError("IPOPT did not converge: Solved_To_Acceptable_Level")

    monkeypatch.setattr(sr, "_refined_to", refined)
    monkeypatch.setattr(sr, "solve_collocation", warm)
    reg = rg.regularized(Problem.paper(), 1e-4)
    assert sr._chain_step(reg, 21, None) == "cold" and calls == [("refined", 1e-4)]
    assert sr._chain_step(reg, 21, "previous") == "cold" and calls[1:] == [("warm", 1e-4), ("refined", 1e-4)]

    def infeasible(problem, grid, guess):
        raise InfeasibleProblemError("no feasible point")

    monkeypatch.setattr(sr, "solve_collocation", infeasible)
    with pytest.raises(InfeasibleProblemError):
        sr._chain_step(reg, 21, "previous")


def test_solve_reads_every_hypothesis_last_from_the_regularized_collocation_as_the_minimum_time(monkeypatch):
    """_regularized_limit: the chain's last collocation, relabelled as the minimum time (its tf the
    objective), goes through every reader; the singular ones also through the bang readings; each
    attempt says where it was read.  Without a chain it says so and returns nothing."""
    from r3lib import hybrid
    from r3lib.indirect.hypotheses import FREE_BOUNDS_TOLERANCES, READER_TOLERANCES, SINGULAR_TOLERANCES
    from r3lib.indirect.singular_estimates import BANG_READINGS

    reg = solve_collocation(rg.regularized(PAPER, 1e-3), 13)
    calls = []

    def attempt(problem, sols, tol, nodes, options, attempts, tried, transform=None):
        calls.append((sols[-1].problem, sols[-1].objective, tol, transform))
        attempts.append("13 points: refused")
        return None, [], []

    monkeypatch.setattr(hybrid, "regularized_chain", lambda problem, grid, guess: [reg])
    monkeypatch.setattr(hybrid, "_attempt", attempt)
    monkeypatch.setattr(hybrid, "LIMIT_READ", (1e-3,))
    attempts = []
    result, limit = hybrid._regularized_limit(PAPER, [reg], 15, hybrid.NewtonOptions(), attempts, [])
    assert result is None and limit.problem == PAPER and limit.objective == reg.tf
    assert all(c[0] == PAPER and c[1] == reg.tf for c in calls)
    readers = READER_TOLERANCES + FREE_BOUNDS_TOLERANCES
    assert len(calls) == len(readers) + len(SINGULAR_TOLERANCES) * (1 + len(BANG_READINGS))
    assert [c[3] for c in calls if c[2] is SINGULAR_TOLERANCES[0]] == [None, *BANG_READINGS]
    assert set(attempts) == {"collocation of tf + 0.001 int sum u^2, 13 points: refused"}
    monkeypatch.setattr(hybrid, "regularized_chain", lambda problem, grid, guess: [])
    attempts = []
    assert hybrid._regularized_limit(PAPER, [reg], 15, hybrid.NewtonOptions(), attempts, []) == (None, None)
    assert attempts == ["collocation of tf + epsilon int sum u^2 on 321 points failed for (0.001,)"]
