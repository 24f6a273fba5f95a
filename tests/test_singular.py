"""Singular arcs of minimum-time motions (issue 12): the singular control, its order, the
generalized Legendre-Clebsch condition, the junction conditions and the reader."""
import casadi as ca
import numpy as np
import pytest

from r3lib.errors import StructureError
from r3lib.indirect import conditions as cond
from r3lib.indirect import state_arcs
from r3lib.indirect.bvp import build_residual, make_layout
from r3lib.indirect.reader import Tolerances, _singular_segments
from r3lib.indirect.singular_estimates import singular_estimates, singular_guess_notes
from r3lib.indirect.structure import Arc, Structure
from r3lib.problem import Problem

PAPER = Problem.paper()
LAWS = [("singular", "bang+", "bang-"), ("singular", "velocity-", "bang-"), ("bang+", "bang-", "singular")]


def point(law, seed: int = 7) -> np.ndarray:
    """A state/adjoint point (qd on its bound for a velocity-constrained joint)."""
    rng = np.random.default_rng(seed)
    q = np.array([0.4, -1.6, 0.5]) + 0.3 * rng.standard_normal(3)
    qd = rng.uniform(-1, 1, 3) * np.array([3.0, 1.5, 5.2])
    for j, entry in enumerate(law):
        if cond.law_kind(entry) == "velocity":
            qd[j] = cond.law_side(entry) * PAPER.qd_max[j]
    lam = np.r_[0.3 * rng.standard_normal(3), 1e-2 * rng.standard_normal(3)]
    return np.r_[q, qd, lam, 0.0, 0.0]


def flow(law, y0: np.ndarray, h: float) -> np.ndarray:
    """y(t0 + h) on an arc of ``law`` from y(t0) = y0, h of either sign (CVODES, tight tolerances)."""
    y = ca.SX.sym("y", cond.NY)
    ode = np.sign(h) * cond.arc_functions(PAPER, law).rhs(y)
    f = ca.integrator("F", "cvodes", {"x": y, "ode": ode}, 0.0, abs(h), {"abstol": 1e-14, "reltol": 1e-13})
    return np.array(f(x0=y0)["xf"]).ravel()


def singular_values(law, y) -> tuple[float, float, float]:
    """(W~_s, phi1, gain) of the first singular joint at y."""
    return tuple(float(np.array(v).ravel()[0]) for v in cond.singular_functions(PAPER, law)(y))


@pytest.mark.parametrize("law", LAWS)
def test_first_derivative_of_the_switching_function_does_not_contain_u(law):
    """phi1 = dW~/dt, built with u_s left free, does not change with u_s: the arc is of order 1."""
    y = ca.SX.sym("y", cond.NY)
    x, lam = y[:6], y[6:12]
    u_s = ca.SX.sym("u_s")
    j = cond.singular_joints(law)
    u, eta = cond.solve_controls_given(PAPER, law, x, lam, {j[0]: u_s})
    _, phi1, phi2 = cond.singular_derivatives(PAPER, law, x, lam, u, eta, j)
    f = ca.Function("f", [y, u_s], [ca.jacobian(phi1, u_s), ca.jacobian(ca.jacobian(phi2, u_s), u_s)])
    d1, d2 = (float(v) for v in f(point(law), 1.3))
    assert d1 == pytest.approx(0.0, abs=1e-14) and d2 == pytest.approx(0.0, abs=1e-14)  # phi2 affine in u_s


@pytest.mark.parametrize("law", LAWS)
def test_the_singular_control_keeps_the_switching_function_constant(law):
    """Along the singular law's flow dW~/dt = phi1 and d(phi1)/dt = phi2 = 0 (central differences)."""
    y0, h = point(law), 1e-4
    ahead, behind = flow(law, y0, h), flow(law, y0, -h)
    _, phi1, gain = singular_values(law, y0)
    np.testing.assert_allclose((singular_values(law, ahead)[0] - singular_values(law, behind)[0]) / (2 * h),
                               phi1, rtol=1e-6)
    slope = (singular_values(law, ahead)[1] - singular_values(law, behind)[1]) / (2 * h)
    assert abs(slope) < 1e-6 * abs(gain) * PAPER.umax  # |phi2| would be about |gain| u_max off the singular law


def one_singular_arc(tf: float = 0.5) -> Structure:
    """bang+ -> singular on [0.1, 0.2] -> bang- of u1, one switch each of u2 and u3."""
    return Structure((Arc("control-bound", 1, 0, 0.1, 1), Arc("singular", 1, 0.1, 0.2, 0),
                      Arc("control-bound", 1, 0.2, tf, -1), Arc("control-bound", 2, 0, 0.25, -1),
                      Arc("control-bound", 2, 0.25, tf, 1), Arc("control-bound", 3, 0, 0.3, 1),
                      Arc("control-bound", 3, 0.3, tf, -1)), tf)


def test_singular_laws_need_minimum_time():
    with pytest.raises(ValueError, match="minimum-time"):
        cond.arc_functions(Problem.paper("energy", tf=0.53), ("singular", "bang+", "bang-"))
    with pytest.raises(ValueError, match="adjoints"):
        state_arcs.state_arc_functions(PAPER, ("singular", "bang+", "bang-"))


def test_a_singular_arc_adds_two_conditions_at_its_entry_and_none_at_its_exit():
    """bang+ -> singular -> bang- of u1: the BVP stays square (two times, two conditions)."""
    structure = one_singular_arc()
    assert [e.kind for e in structure.events] == ["singular-entry", "singular-exit", "switch", "switch"]
    layout = make_layout(PAPER, structure, nodes=8)
    assert build_residual(PAPER, layout).size1_out(0) == layout.size


@pytest.mark.parametrize("seed, named", [(2, False), (3, True), (1, True)])
def test_a_failed_singular_bvp_names_an_arc_that_the_guess_does_not_make_singular(seed, named):
    """With every shooting node of u1's singular arc at one point: a singular control within
    2 u_max that keeps the Legendre-Clebsch condition (seed 2: 1.8 u_max) gets no note; one far
    beyond (seed 3: 99 u_max) or one against the condition (seed 1: 4.2 u_max, d(phi2)/du1 > 0) does."""
    layout = make_layout(PAPER, one_singular_arc(), nodes=12)
    z = np.zeros(layout.size)
    singular = [s for s, seg in enumerate(layout.segments) if cond.singular_joints(seg.law)]
    assert len(singular) >= 2 and layout.segments[singular[0]].law == ("singular", "bang-", "bang+")
    for s in singular:
        z[layout.node(s)] = point(("singular", "bang-", "bang+"), seed)[:12]
    notes = singular_guess_notes(PAPER, layout, z)
    assert bool(notes) == named
    assert not named or notes[0].startswith(f"no singular arc of u1 from t = 0.1 s by the collocation's adjoints: "
                                            f"at each of its {len(singular)} shooting nodes")


def test_reader_reads_runs_inside_the_bounds_as_singular_arcs():
    """Two or more unsaturated grid points are a singular arc, bridged across one saturated point;
    a single one is a bang-bang switch."""
    t = np.linspace(0, 1.0, 13)
    sat = np.array([1, 1, 0, 0, 1, 0, 0, 1, 1, 0, -1, -1, -1])
    arcs = _singular_segments(t, sat, 0, 12, 1.0, 1, 12)
    assert [(a.kind, a.side) for a in arcs] == [("control-bound", 1), ("singular", 0), ("control-bound", 1),
                                                ("control-bound", -1)]
    assert arcs[1].start == t[2] and arcs[1].end == t[7] and arcs[3].start == t[9]  # the first point off +u_max
    with pytest.raises(StructureError, match="start or end"):
        _singular_segments(t, np.r_[0, 0, sat[2:]], 0, 12, 1.0, 1, 12)
    after_a_bound = _singular_segments(t, np.r_[0, 0, sat[2:]], 1, 12, 1.0, 1, 12)  # a part after a velocity arc
    assert after_a_bound[0].kind == "singular" and after_a_bound[0].start == t[1]
    assert Tolerances(singular=True).singular and not Tolerances().singular


def test_a_singular_run_at_either_end_of_the_motion_gets_a_short_bang_arc_there():
    """A singular arc from t = 0 (to tf) would need W~ = dW~/dt = 0 with no junction time: the reader
    puts a bang arc of half a grid interval, on the side of the control at that end, before (after)
    it, and refined_time keeps that junction where the reader put it (benchmark maneuver 26)."""
    from types import SimpleNamespace

    from r3lib.indirect.junction_times import refined_time

    t = np.linspace(0, 1.0, 13)
    sat = np.array([0, 0, 0, 1, 1, -1, -1, -1, -1, 0, 0, 0, 0])
    arcs = _singular_segments(t, sat, 0, 12, 1.0, 1, 12, edges=(-1, 1))
    assert [(a.kind, a.side, a.start, a.end) for a in arcs] == [
        ("control-bound", -1, 0.0, t[1] / 2), ("singular", 0, t[1] / 2, t[3]), ("control-bound", 1, t[3], t[5]),
        ("control-bound", -1, t[5], t[9]), ("singular", 0, t[9], (t[11] + t[12]) / 2),
        ("control-bound", 1, (t[11] + t[12]) / 2, 1.0)]
    sol = SimpleNamespace(t=t, u=np.zeros((13, 3)), x=np.zeros((13, 7)))
    assert refined_time(sol, arcs[0], arcs[1]) == t[1] / 2 and refined_time(sol, arcs[3], arcs[4]) == t[9]
    with pytest.raises(StructureError, match="start or end"):
        _singular_segments(t, sat, 0, 12, 1.0, 1, 12, edges=(0, 1))


def test_velocity_bound_junctions_with_a_singular_arc_keep_the_bvp_square():
    """qd2 leaves its bound into a singular arc of u2 (eta = dW~/dt = 0), and u3 ends a singular arc
    on a velocity bound (tangency only)."""
    tf = 0.5
    arcs = [Arc("control-bound", 1, 0, 0.2, 1), Arc("control-bound", 1, 0.2, tf, -1),
            Arc("control-bound", 2, 0, 0.1, -1), Arc("velocity-bound", 2, 0.1, 0.25, -1),
            Arc("singular", 2, 0.25, 0.3, 0), Arc("control-bound", 2, 0.3, tf, 1),
            Arc("control-bound", 3, 0, 0.05, 1), Arc("singular", 3, 0.05, 0.15, 0),
            Arc("velocity-bound", 3, 0.15, 0.35, 1), Arc("control-bound", 3, 0.35, tf, -1)]
    structure = Structure(tuple(arcs), tf)
    layout = make_layout(PAPER, structure, nodes=12)
    assert build_residual(PAPER, layout).size1_out(0) == layout.size


def test_singular_arc_figure_shades_the_singular_arcs():
    import matplotlib

    matplotlib.use("Agg")
    from r3lib.plots.singular import singular_arc_figure

    t = np.linspace(0, 0.5, 50)
    u, w = np.ones((50, 3)), np.ones((50, 3)) * 1e-3
    fig = singular_arc_figure(t[::5], u[::5], t, u, w, one_singular_arc(0.5), PAPER.umax)
    spans = [p for ax in fig.axes for p in ax.patches if p.get_gid() == "singular"]
    assert len(spans) == 2  # the one singular arc, above (u1) and below (|W~1|)
    assert all(p in fig.axes[0].patches + fig.axes[3].patches for p in spans)
    assert sum(line.get_gid() == "shooting" for ax in fig.axes for line in ax.lines) == 3


def test_split_singular_figure_shades_the_bang_arcs_inside_the_rejected_singular_arcs():
    import matplotlib

    matplotlib.use("Agg")
    from types import SimpleNamespace

    from r3lib.plots.singular import split_singular_figure

    tf = 0.5
    others = [Arc("control-bound", 2, 0, 0.15, -1), Arc("control-bound", 2, 0.15, tf, 1),
              Arc("control-bound", 3, 0, 0.3, 1), Arc("control-bound", 3, 0.3, tf, -1)]
    through = [Arc("control-bound", 1, 0, 0.1, 1), Arc("singular", 1, 0.1, 0.2, 0), Arc("control-bound", 1, 0.2, tf, -1)]
    split = [through[0], Arc("singular", 1, 0.1, 0.14, 0), Arc("control-bound", 1, 0.14, 0.16, 1),
             Arc("singular", 1, 0.16, 0.2, 0), through[2]]
    t = np.linspace(0, tf, 50)
    trajectory = SimpleNamespace(t=t, u=np.ones((50, 3)), W_tilde=np.ones((50, 3)) * 1e-3)
    rejected, certified = (SimpleNamespace(structure=Structure(tuple(arcs + others), tf), trajectory=trajectory)
                           for arcs in (through, split))
    fig = split_singular_figure(rejected, certified, 1)
    gids = [[a.get_gid() for a in ax.patches + ax.lines] for ax in fig.axes]
    assert all(g.count("split") == 1 and g.count("junction") == 1 for g in gids)  # bang arc, and joint 2's switch
    assert all(g.count("rejected") == g.count("certified") == 1 for g in gids)
    assert fig.axes[0].patches[0].get_x() == pytest.approx(0.14)


def test_a_failed_integration_prints_nothing(capfd):
    """CasADi prints the inputs of an integrator that fails inside an MX function; Newton's
    evaluations silence it (stdout carries the CLI's JSON)."""
    from r3lib.indirect.newton import safe_eval

    x, p = ca.SX.sym("x"), ca.SX.sym("p")
    f = ca.integrator("seg", "cvodes", {"x": x, "p": p, "ode": ca.sqrt(x - 1)}, 0, 1.0,
                      {"disable_internal_warnings": True, "show_eval_warnings": False})
    z = ca.MX.sym("z")
    fun = ca.Function("F", [z], [f(x0=z, p=1)["xf"]])
    assert safe_eval(fun, np.array([0.5])) is None
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_a_switch_at_the_final_grid_point_starts_in_the_last_interval():
    """Both readers: a control that leaves its bound at the last grid point switches inside the last
    grid interval (a zero-length arc at tf was a ValueError that the CLI took for bad input)."""
    from r3lib.indirect.reader import _bang_segments

    t = np.linspace(0, 1.0, 9)
    bang = _bang_segments(t, np.array([1, 1, 1, 1, 1, 1, 1, 1, -1]), 0, 8, 1.0, 1)
    assert [(a.side, a.start) for a in bang] == [(1, 0.0), (-1, 0.9375)]
    singular = _singular_segments(t, np.array([1, 1, 1, 1, 1, 1, 0, 0, -1]), 0, 8, 1.0, 1, 8)
    assert [a.kind for a in singular] == ["control-bound", "singular", "control-bound"]
    assert singular[-1].start == 0.9375 and singular[1].start == t[6]


def test_singular_reader_separates_junctions_of_two_joints_on_one_grid_point():
    from r3lib.indirect.reader import _separated

    tf, t = 0.5, np.linspace(0, 0.5, 11)
    arcs = [Arc("control-bound", 1, 0, 0.2, 1), Arc("singular", 1, 0.2, 0.3, 0), Arc("control-bound", 1, 0.3, tf, -1),
            Arc("control-bound", 2, 0, 0.2, -1), Arc("control-bound", 2, 0.2, tf, 1),
            Arc("control-bound", 3, 0, tf, 1)]
    moved = _separated(Structure(tuple(arcs), tf), t)
    times = moved.switching_times
    assert times[0] == 0.2 and times[1] == pytest.approx(0.2 + 0.01 * 0.05) and times[2] == 0.3


def test_touch_points_keep_their_bang_control_in_the_singular_reader():
    from r3lib.indirect.reader import _bang_through_touches

    sat = np.array([1, 1, 0, 0, 1, 1, 0, 0, -1])
    np.testing.assert_array_equal(_bang_through_touches(sat, (3,)), [1, 1, 1, 1, 1, 1, 0, 0, -1])
    np.testing.assert_array_equal(_bang_through_touches(sat, (5,)), [1, 1, 0, 0, 1, 1, 1, 1, -1])
    np.testing.assert_array_equal(_bang_through_touches(sat, ()), sat)


def test_a_defect_of_one_hypothesis_leaves_the_maneuver_its_result(monkeypatch):
    """A ValueError inside the reader is an internal error of that hypothesis: solve still returns
    the finest collocation, uncertified, and says so (the CLI must not call it bad input)."""
    from r3lib import hybrid

    def broken(sol, tol=None):
        raise ValueError("an arc needs start < end")

    monkeypatch.setattr(hybrid, "read_structure", broken)
    outcome = hybrid.solve(PAPER, grids=(7, 13), rounds=0)
    assert not outcome.certified and "internal error of the structure reader" in outcome.reason
    assert outcome.finest.stats.grid == 13


def synthetic_collocation(n: int = 8):
    """A stand-in for a collocation solution of the paper's problem, adjoints of point(): joint 2 on
    its velocity bound at point 1, joint 1 on its upper one at points 2 to 4 (off it by 1e-3 at
    point 3, Remark 4's oscillation), joint 3 on its lower one from point 5 on."""
    from types import SimpleNamespace

    y = point(("singular", "bang-", "bang+"), 2)
    x = np.tile(np.r_[y[:6], 0.0], (n, 1))
    x[1, 4] = PAPER.qd_max[1]
    x[2:5, 3] = PAPER.qd_max[0]
    x[3, 3] -= 1e-3
    x[5:, 5] = -PAPER.qd_max[2]
    u = np.tile([3.0, -2.0, 1.0], (n, 1))
    w = np.tile([1.0, 1e-3, 0.5], (n, 1))
    return SimpleNamespace(t=np.linspace(0, 0.5, n), x=x, u=u, costate=np.tile(np.r_[y[6:12], 0.0], (n, 1)),
                           problem=PAPER, switching_functions=lambda: w,
                           bound_multipliers={"qd": np.zeros((n, 3))})


def test_collocation_law_reads_the_bounds_and_the_control_signs_at_each_grid_point():
    from r3lib.indirect.singular_estimates import collocation_law

    laws = collocation_law(synthetic_collocation(), 1)
    assert laws[0] == ("bang+", "singular", "bang+")
    assert laws[1] is None  # joint 2 itself on its bound
    assert laws[2] == laws[3] == laws[4] == ("velocity+", "singular", "bang+")  # point 3 bridged
    assert laws[5] == ("bang+", "singular", "velocity-")


def test_singular_estimates_leave_out_the_points_where_the_joint_or_both_others_ride_their_bounds():
    sol = synthetic_collocation()
    sol.x[6:, 3] = PAPER.qd_max[0]  # joints 1 and 3 both ride from point 5 on (5 bridged): a cruise of joint 2
    t, ratio, kelley = singular_estimates(sol, 1)
    assert list(t) == list(sol.t[[0, 2, 3, 4]])
    from r3lib.indirect.singular_estimates import singular_check

    y = np.r_[sol.x[0, :6], sol.costate[0, :6], 0.0, 0.0]
    assert (ratio[0], kelley[0]) == singular_check(PAPER, ("bang+", "singular", "bang+"), y, 1)
    assert np.all(np.isfinite(ratio)) and np.all(np.isfinite(kelley))


def test_bdd_adjoints_shift_lambda_qd_on_velocity_bound_runs_by_eta():
    """lambda_qd1 = lambda~_qd1 - 2 qd1 eta1 on joint 1's run (points 2 to 4), eta1 from the bound
    multiplier at its inner point 3; unchanged elsewhere (Remark 5)."""
    from r3lib.indirect.singular_estimates import bdd_adjoints

    sol = synthetic_collocation()
    sol.bound_multipliers["qd"][3, 0] = 0.2
    lam = bdd_adjoints(sol)
    eta = 0.2 / (2 * sol.x[3, 3])
    for k in (2, 3):
        assert lam[k, 3] == pytest.approx(sol.costate[k, 3] - 2 * sol.x[k, 3] * eta, rel=1e-12)
    assert np.array_equal(np.delete(lam, [2, 3], axis=0), np.delete(sol.costate[:, :6], [2, 3], axis=0))
    assert np.array_equal(lam[:, [0, 1, 2, 4, 5]], sol.costate[:, [0, 1, 2, 4, 5]])


def test_singular_fit_figure_draws_the_estimates_and_marks_where_kelley_fails():
    from r3lib.plots.singular import singular_fit_figure

    sol = synthetic_collocation()
    fig = singular_fit_figure(sol, 2)
    top = fig.axes[0]
    lines = {line.get_gid(): line for line in top.get_lines()}
    t, ratio, kelley = singular_estimates(sol, 1)
    assert len(lines["collocation"].get_xdata()) == 8
    drawn = np.asarray(lines["singular control"].get_ydata(), dtype=float)
    assert np.allclose(drawn[np.isfinite(drawn)], np.abs(ratio))  # a gap (nan) where point 1 is left out
    assert len(lines["legendre fails"].get_xdata()) == int((kelley < 0).sum())


def test_a_singular_bvp_that_does_not_converge_reports_the_test_at_its_guess(monkeypatch):
    """shoot appends singular_guess_notes to Newton's failure (seed 3: the singular control of u1 at
    99 u_max at every node of its arc)."""
    from r3lib.errors import ConvergenceError
    from r3lib.indirect import solution

    structure = one_singular_arc()
    layout = make_layout(PAPER, structure, nodes=12)
    z = np.full(layout.size, 0.1)
    for s in range(1, layout.n_segments):
        z[layout.node(s)] = point(("singular", "bang-", "bang+"), 3)[:12]

    def fails(*args, **kwargs):
        raise ConvergenceError("damped Newton failed", {"z": z})

    monkeypatch.setattr(solution, "damped_newton", fails)
    with pytest.raises(ConvergenceError, match=r"damped Newton failed, and no singular arc of u1 from t = 0.1 s") as err:
        solution.shoot(PAPER, structure, z, nodes=12)
    assert err.value.diagnostics["z"] is z


def _sliver_structure(tf: float = 0.5) -> Structure:
    """u2 bang- with a 'singular' arc [0.2, 0.3] inside it; one arc each of u1 and u3."""
    return Structure((Arc("control-bound", 1, 0, tf, 1), Arc("control-bound", 2, 0, 0.2, -1),
                      Arc("singular", 2, 0.2, 0.3, 0), Arc("control-bound", 2, 0.3, tf, -1),
                      Arc("control-bound", 3, 0, tf, 1)), tf)


@pytest.mark.parametrize("ratios, kelleys, fits", [((5.0, -3.0), (1.0, 1.0), False),  # beyond 2 u_max
                                                   ((0.5, 0.5), (-1.0, -1.0), False),  # Kelley fails
                                                   ((5.0, 0.5), (1.0, 1.0), True)])  # fits at one point
def test_a_singular_arc_that_fits_at_no_grid_point_is_read_as_a_bang_arc(monkeypatch, ratios, kelleys, fits):
    """Replaced by a bang arc on the side -sign W2 of the collocation's mean switching function
    there and merged with its neighbours, or on the other side between them; left alone (None)
    where the singular control fits at one point."""
    from r3lib.indirect import singular_estimates as se

    sol = synthetic_collocation(11)  # grid points 0.05 apart: 0.2, 0.25, 0.3 on the arc
    t = np.array([0.1, 0.2, 0.25, 0.4])
    monkeypatch.setattr(se, "singular_estimates", lambda s, j: (t, np.r_[0.1, ratios, 0.1], np.r_[1.0, kelleys, 1.0]))
    sol.switching_functions()[4:7, 1] = [-1e-3, 2e-3, 1e-3]  # their mean is positive: u2 = -u_max
    sol.u[4:7, 1] = 2.0  # the side follows W, not the collocation's control
    changed, other = (se.bang_for_unfit_singular(sol, _sliver_structure(), opposite) for opposite in (False, True))
    if fits:
        assert changed is None and other is None
    else:
        assert [(a.kind, a.start, a.end, a.side) for a in changed.joint_arcs(2)] == [("control-bound", 0, 0.5, -1)]
        assert [(a.kind, a.side) for a in other.joint_arcs(2)] == [("control-bound", s) for s in (-1, 1, -1)]
