"""r3lib.collocation.aligned: direct collocation on meshes holding a certified motion's switching times."""
import numpy as np
import pytest

from r3lib.collocation.aligned import AlignedCheck, aligned_check, aligned_grid
from r3lib.hybrid import CROSS_CHECK_TOL, hybrid
from r3lib.problem import Problem


def test_the_aligned_grid_holds_the_events_and_no_point_crowds_them():
    events = np.array([0.0, 0.1234, 0.5, 0.9, 1.0])
    grid = aligned_grid(11, events)
    assert grid[0] == 0.0 and grid[-1] == 1.0 and np.all(np.diff(grid) > 0)
    assert set(events) <= set(grid)
    others = np.setdiff1d(grid, events)
    assert np.all(np.abs(others[:, None] - events[None, :]) > 0.25 / 10)
    assert 0.1 not in grid and 0.2 in grid  # 0.1 lies within a quarter spacing of 0.1234


def test_the_ratio_allows_the_regularized_bias_above_and_nothing_below():
    below = AlignedCheck("radau", 1.0, 1.0 - 2e-9, 1e-9)
    assert below.ratio() == pytest.approx(2.0) and below.ratio(floor=4e-9) == pytest.approx(0.5)
    above = AlignedCheck("radau", 1.0, 1.0 + 3e-9, 1e-9, bias=2.5e-9)
    assert above.ratio() == pytest.approx(0.5)
    assert AlignedCheck("radau", 1.0, 1.0 + 3e-9, 1e-9).ratio() == pytest.approx(3.0)


def test_an_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method must be one of"):
        aligned_check(Problem.paper(), None, "trapezoid")


@pytest.fixture(scope="module")
def paper():
    """The paper's certified minimum time and its Radau check."""
    result = hybrid(Problem.paper())
    return result, aligned_check(Problem.paper(), result.shooting, "radau")


def test_radau_on_the_aligned_meshes_agrees_with_the_papers_certified_minimum_time(paper):
    result, check = paper
    shooting = result.shooting
    assert check.failure is None and check.bias == 0.0
    assert check.agrees() and check.ratio() <= 1.0  # within its estimate
    assert abs(check.tf - shooting.tf) < CROSS_CHECK_TOL  # and within the certified tf's stated accuracy


def test_agreement_is_the_estimate_or_eight_significant_digits():
    assert AlignedCheck("radau", 0.5, 0.5 - 2e-9, 1e-10).agrees()  # within 8 digits, estimate below them
    assert not AlignedCheck("radau", 0.5, 0.5 - 4e-9, 1e-10).agrees()
    assert AlignedCheck("radau", 0.5, 0.5 - 4e-8, 5e-8).agrees()  # within the estimate


def test_the_arc_mesh_holds_the_events_with_at_least_four_elements_on_every_arc():
    from r3lib.collocation.aligned import arc_mesh

    events = np.array([0.02, 0.5, 0.97])
    tau = arc_mesh(40, events)
    assert tau[0] == 0.0 and tau[-1] == 1.0 and np.all(np.diff(tau) > 0) and set(events) <= set(tau)
    ends = np.array([0.0, *events, 1.0])
    per_arc = [np.sum((tau > a + 1e-12) & (tau < b - 1e-12)) + 1 for a, b in zip(ends[:-1], ends[1:])]
    assert per_arc == [4, 19, 19, 4]


def test_midpoint_excess_reads_the_cubic_between_the_grid_points(paper):
    from r3lib.collocation.diagnostics import midpoint_excess

    sol = paper[0].collocation[-1]
    excess = midpoint_excess(sol)
    mid = sol.state(sol.t_mid)[:, 3:6]
    assert excess.shape == (3,) and np.allclose(excess, (np.abs(mid) - np.array(sol.problem.qd_max)).max(axis=0))
    assert excess[1] > -1e-3  # joint 2 rides its bound for most of the motion: its midpoints come close to it


def test_the_between_points_figure_draws_both_collocations_and_the_certified_motion(paper):
    from r3lib.plots.cruise import between_points_figure

    result, check = paper
    sh = result.shooting
    fig = between_points_figure(result.collocation[-1], check.solution, sh.t, np.asarray(sh.x), np.asarray(sh.u), 1,
                                (0.1, 0.3))
    gids = {line.get_gid() for ax in fig.axes for line in ax.lines}
    assert gids == {"hermite-simpson", "radau", "certified", "bound"}
    (bound,) = [line for line in fig.axes[0].lines if line.get_gid() == "bound"]
    assert bound.get_ydata()[0] == -1.5  # joint 2 rides its lower bound on [0.1, 0.3] s


def test_events_that_differ_by_round_off_are_one():
    from r3lib.collocation.aligned import arc_mesh, distinct_events

    events = np.array([0.3621, 0.3621 + 6e-15, 0.7, 1.0])
    assert list(distinct_events(events)) == [0.3621, 0.7]
    assert np.diff(arc_mesh(40, events)).min() > 1e-3 and np.diff(aligned_grid(41, events)).min() > 1e-3
