"""Cruise arcs: joints that minimum time leaves free while another joint rides its velocity bound (issue 12).

The lemma of :mod:`r3lib.indirect.cruise` (eq. C1) is checked against the library's general BDD
velocity law, which was written without it; the certified minimum time of a random maneuver with
a cruise is checked against finite differences of tf in the riding joint's velocity bound
(the envelope theorem: d tf / d qd_c,max = -(t2 - t1) / qd_c,max for a cruise of t2 - t1).
"""
from __future__ import annotations

import numpy as np
import pytest

from r3lib.errors import StructureError
from r3lib.hybrid import solve
from r3lib.indirect import conditions as cond
from r3lib.indirect.cruise import (BOUND_MARGIN, CONNECTION_TARGET, RK_STEPS, connect, connection_samples,
                                   cruise_joints, cruise_ode, free_slots)
from r3lib.indirect.structure import Arc, Structure
from r3lib.problem import Problem

RIDING = 1  # joint 2 (0-based) rides its lower velocity bound
LAW = ("cruise", "velocity-", "cruise")
MANEUVER = {"q0": (-0.293, 0.521, -1.376), "qf": (-0.475, -1.351, -1.674), "load": 3.25, "umax": 7.5}
"""Maneuver 36 of benchmarks/maneuvers.py (seed 1): qd2 on its bound over 90 % of the motion."""


def _random_y(rng, free_zero: bool = True) -> np.ndarray:
    """y (14) on qd2's lower bound with random q, qd1, qd3 and adjoints; lambda_F = 0 if ``free_zero``."""
    y = np.zeros(cond.NY)
    y[:3] = rng.uniform(-1, 1, 3)
    y[3:6] = [rng.uniform(-2, 2), -1.5, rng.uniform(-3, 3)]
    y[6:12] = rng.uniform(-1, 1, 6)
    if free_zero:
        y[[6 + i for i in free_slots([0, 2])]] = 0.0
    return y


@pytest.mark.parametrize("bangs", [("bang+", "bang+"), ("bang-", "bang+"), ("bang+", "bang-")])
def test_general_velocity_law_agrees_with_eq_c1(bangs):
    """Under the general law (joint 2 on its bound, joints 1 and 3 bang either way) with lambda_F = 0:
    W~_F = 0, lambda' of the cruise law, and H = lambda_q2 qd2, whatever u_F is (eq. C1)."""
    problem = Problem(objective="time", load=5.0)
    general = cond.arc_functions(problem, (bangs[0], "velocity-", bangs[1]))
    cruise = cond.arc_functions(problem, LAW)
    rng = np.random.default_rng(3)
    for _ in range(5):
        y = _random_y(rng)
        _, w_tilde = general.switching(y)
        assert np.max(np.abs(np.array(w_tilde)[[0, 2]])) < 1e-12
        lamdot_general = np.array(general.rhs(y)).ravel()[6:12]
        lamdot_cruise = np.array(cruise.rhs(y)).ravel()[6:12]
        assert np.allclose(lamdot_general, lamdot_cruise, atol=1e-12)
        assert abs(float(general.hamiltonian(y)) - float(cruise.hamiltonian(y))) < 1e-12
        _, eta_general = general.controls(y)
        _, eta_cruise = cruise.controls(y)
        assert abs(float(eta_general[RIDING]) - float(eta_cruise[RIDING])) < 1e-12


def test_general_law_moves_lambda_f_unless_it_vanishes():
    """The test above can fail: with lambda_F != 0 the general law's W~_F and lambda_F' are not zero."""
    problem = Problem(objective="time", load=5.0)
    general = cond.arc_functions(problem, ("bang+", "velocity-", "bang-"))
    y = _random_y(np.random.default_rng(4), free_zero=False)
    _, w_tilde = general.switching(y)
    assert np.max(np.abs(np.array(w_tilde)[[0, 2]])) > 1e-3


def test_the_connections_rk4_is_the_classical_one():
    """The connection's RK4 (one SX function since 0.2.7) gives what CasADi's fixed-step rk
    integrator gives over a mesh interval, at a random state, controls and length."""
    import casadi as ca

    ode = cruise_ode(LAW)
    rng = np.random.default_rng(3)
    x0 = np.r_[rng.uniform(-1, 1, 3), 0.5 * rng.uniform(-1, 1, 3), 0.0, 0.0]
    p = np.r_[rng.uniform(-5, 5, 4), 0.05, 3.25, 0.0, 0.0]
    reference = ca.integrator("rk", "rk", ode.dae, 0.0, 1.0, {"number_of_finite_elements": RK_STEPS[0]})
    ours = np.array(ode.steps(RK_STEPS[0])(x0=x0, p=p)["xf"]).ravel()
    assert np.max(np.abs(ours - np.array(reference(x0=x0, p=p)["xf"]).ravel())) < 1e-13
    assert np.max(np.abs(ours - x0)) > 1e-3  # the step moves the state


def test_cruise_law_names_its_joints():
    assert cruise_joints(LAW) == ([1], [0, 2])
    assert cruise_joints(("velocity+", "cruise", "velocity-")) == ([0, 2], [1])
    assert free_slots([0, 2]) == [0, 2, 3, 5]
    with pytest.raises(ValueError, match="every joint on its velocity bound or cruising"):
        cruise_joints(("cruise", "bang+", "cruise"))


def test_cruise_arcs_need_a_riding_joint():
    """A cruise arc spans exactly one other joint's velocity-bound arc; its junctions are not events."""
    arcs = [Arc("control-bound", 1, 0, 0.1, 1), Arc("cruise", 1, 0.1, 0.9, 0), Arc("control-bound", 1, 0.9, 1, -1),
            Arc("control-bound", 2, 0, 0.1, -1), Arc("velocity-bound", 2, 0.1, 0.9, -1),
            Arc("control-bound", 2, 0.9, 1, 1),
            Arc("control-bound", 3, 0, 0.1, 1), Arc("cruise", 3, 0.1, 0.9, 0), Arc("control-bound", 3, 0.9, 1, -1)]
    s = Structure(tuple(arcs), 1.0)
    assert [e.kind for e in s.events] == ["entry", "exit"] and s.has_cruise_arcs
    assert s.interval_laws()[1] == LAW
    shifted = arcs[:4] + [Arc("velocity-bound", 2, 0.1, 0.8, -1), Arc("control-bound", 2, 0.8, 1, 1)] + arcs[6:]
    with pytest.raises(StructureError, match="needs the other joints on velocity-bound arcs"):
        Structure(tuple(shifted), 1.0)


@pytest.fixture(scope="module")
def certified():
    problem = Problem(objective="time", **MANEUVER)
    outcome = solve(problem, regularize=False)
    assert outcome.certified, outcome.reason
    return outcome


def test_random_maneuver_with_a_cruise_is_certified(certified):
    """H = -1, lambda_F = 0 on the cruise, the second criterion's motion joins the BVP and keeps the bounds."""
    sh = certified.result.shooting
    assert sh.structure.has_cruise_arcs and sh.verification["passed"]
    (block,) = sh.as_dict()["second_criterion"]
    assert block["riding_joints"] == [2] and block["joints"] == [1, 3]
    t1, t2 = block["interval"]
    on = (sh.t > t1 + 1e-9) & (sh.t < t2 - 1e-9)
    assert np.max(np.abs(sh.costate[on][:, free_slots([0, 2])])) < 1e-10
    assert np.max(np.abs(sh.trajectory.H + 1)) < 1e-8
    assert sh.verification["cruise_connection_error"] < 1e-9
    assert np.max(np.abs(sh.u[on])) <= certified.problem.umax * (1 - BOUND_MARGIN) + 1e-6
    assert abs(sh.tf - certified.finest.tf) < 1e-3 * sh.tf


def test_minimum_time_is_fixed_by_the_riding_joint(certified):
    """d tf / d qd_2,max by central differences agrees with -(t2 - t1) / qd_2,max, the cruise's
    multiplier (nu = (t2 - t1) / (2 qd_max^2) = -d tf / d qd_max^2)."""
    sh = certified.result.shooting
    t1, t2 = sh.as_dict()["second_criterion"][0]["interval"]
    v = 1.5
    step = 1e-4
    tfs = []
    for dv in (-step, step):
        p = Problem(objective="time", vmax=(3.0, v + dv, 5.2), **MANEUVER)
        out = solve(p, regularize=False)
        assert out.certified, out.reason
        tfs.append(out.tf)
    fd = (tfs[1] - tfs[0]) / (2 * step)
    assert fd == pytest.approx(-(t2 - t1) / v, rel=1e-5)
    entry_nu = sh.nus[[e.kind for e in sh.layout.structure.events].index("entry")]
    assert entry_nu == pytest.approx((t2 - t1) / (2 * v**2), rel=1e-8)


def test_connection_samples_integrate_the_mesh(certified):
    """The dense samples of the connection start at x(t1) and end on the BVP's x_F(t2+)."""
    sh = certified.result.shooting
    conn = sh.connections[0]
    t, x, u, q, gap = connection_samples(certified.problem, conn, 4)
    assert gap < 1e-9 and t[0] == 0.0 and len(t) == 4 * (len(conn.t) - 1) + 1
    assert q[-1, 0] == pytest.approx(conn.energy, rel=1e-6)


def test_a_finer_rk4_in_the_connection_meets_cvodes_closer(certified):
    """The connection's NLP integrates with RK4; its mismatch against CVODES falls with the steps
    of :data:`RK_STEPS` (here from 1.3e-10 with 12 steps to 1.9e-11 with 48, where CVODES' own
    error of about 2e-11 remains), below :data:`CONNECTION_TARGET`: what ``with_cruise_connections``
    relies on when it retries."""
    sh = certified.result.shooting
    conn = sh.connections[0]
    law = conn.law
    x1 = conn.x[0]
    slots = free_slots(cruise_joints(law)[1])
    gaps = [connection_samples(certified.problem,
                               connect(certified.problem, law, x1, conn.x[-1][slots], conn.t[-1], rk_steps=n), 1)[4]
            for n in (RK_STEPS[0], RK_STEPS[-1])]
    assert gaps[1] < gaps[0] / 5 and gaps[1] < CONNECTION_TARGET
    assert sh.verification["cruise_connection_error"] <= max(CONNECTION_TARGET, gaps[1])


def test_cruise_figure_shades_the_cruise(certified):
    import matplotlib

    matplotlib.use("Agg")
    from r3lib.plots.cruise import cruise_figure

    sh, col = certified.result.shooting, certified.finest
    fig = cruise_figure(col.t, col.x, col.u, sh.t, sh.x, sh.u, sh.structure, certified.problem.qd_max,
                        certified.problem.umax)
    spans = [p for ax in fig.axes for p in ax.patches if p.get_gid() == "cruise"]
    assert len(spans) == 6  # one cruise, in all six panels
    assert sum(line.get_gid() == "certified" for ax in fig.axes for line in ax.lines) == 6


def _synthetic(n: int = 41, joint1_bound=slice(25, 39)):
    """A collocation-like solution: joint 2 rides its lower bound on grid points 5..34, where the
    other joints' switching functions vanish; joint 1 is on its upper velocity bound on the grid
    points ``joint1_bound`` (by default from point 25, inside the cruise, to point 38)."""
    from types import SimpleNamespace

    t = np.linspace(0, 1, n)
    x = np.zeros((n, 7))
    x[5:35, 4] = -1.5
    x[joint1_bound, 3] = 3.0
    u = np.full((n, 3), 7.5)
    u[5:35] = 1.0
    w = np.ones((n, 3))
    w[5:35, [0, 2]] = 0.0
    sol = SimpleNamespace(t=t, x=x, u=u, tf=1.0, switching_functions=lambda: w,
                          problem=SimpleNamespace(objective="time", qd_max=np.array([3.0, 1.5, 5.2]), q_max=None,
                                                  umax=7.5))
    return sol


def test_a_free_joint_on_its_bound_past_the_cruise_end_continues_on_it():
    """The part of joint 1's velocity-bound run inside the cruise is free motion; its part after the
    cruise is a velocity-bound arc that starts where the cruise ends."""
    from r3lib.indirect.reader import Tolerances, read_structure

    sol = _synthetic()
    s = read_structure(sol, Tolerances(cruise=0.02))
    kinds = [a.kind for a in s.joint_arcs(1)]
    assert kinds[:3] == ["control-bound", "cruise", "velocity-bound"]
    cruise, after = s.joint_arcs(1)[1:3]
    assert cruise.end == after.start == s.joint_arcs(2)[1].end


def _joint1_kinds(sol) -> list[tuple[str, int]]:
    from r3lib.indirect.reader import Tolerances, read_structure

    return [(a.kind, a.side) for a in read_structure(sol, Tolerances(cruise=0.02)).joint_arcs(1)]


def test_a_free_joint_touching_its_bound_inside_the_cruise_moves_freely():
    """A touch point of joint 1's velocity bound inside the cruise is part of its free motion."""
    assert _joint1_kinds(_synthetic(joint1_bound=slice(20, 21))) == [("control-bound", 1), ("cruise", 0),
                                                                    ("control-bound", 1)]


@pytest.mark.parametrize("point", [4, 35])
def test_a_free_joint_touching_its_bound_next_to_the_cruise_moves_freely(point):
    """A single grid point of joint 1 on its velocity bound right before the cruise (point 4, the
    cruise is 5..34) or right after it (35) is part of its free motion, as inside the cruise: the
    second criterion's connection keeps the bound there (it used to be refused)."""
    assert _joint1_kinds(_synthetic(joint1_bound=slice(point, point + 1))) == [("control-bound", 1), ("cruise", 0),
                                                                              ("control-bound", 1)]


@pytest.mark.parametrize("point", [4, 35])
def test_the_edge_arc_hypothesis_reads_a_touch_next_to_the_cruise_as_a_velocity_arc(point):
    """The second reading of that grid point (``Tolerances.free_bounds``): joint 1 reaches its bound in
    the grid interval before the cruise and rides it to the cruise's start (point 4), or goes on it
    where the cruise ends and leaves it a grid interval later (point 35)."""
    from r3lib.indirect.reader import Tolerances, read_structure

    sol = _synthetic(joint1_bound=slice(point, point + 1))
    s = read_structure(sol, Tolerances(cruise=0.02, free_bounds=True))
    kinds = [(a.kind, a.side) for a in s.joint_arcs(1)]
    cruise = s.joint_arcs(2)[1]
    if point == 4:
        assert kinds == [("control-bound", 1), ("velocity-bound", 1), ("cruise", 0), ("control-bound", 1)]
        assert s.joint_arcs(1)[1].end == cruise.start
    else:
        assert kinds == [("control-bound", 1), ("cruise", 0), ("velocity-bound", 1), ("control-bound", 1)]
        assert s.joint_arcs(1)[2].start == cruise.end


def test_a_free_joint_leaving_its_bound_a_grid_point_before_the_cruise_leaves_it_as_the_cruise_starts():
    """Joint 1 on its bound at points 2..3 and unsaturated at point 4, the last before the cruise: its
    velocity-bound arc ends where the cruise starts (the free joint comes from its bound)."""
    sol = _synthetic(joint1_bound=slice(2, 4))
    sol.u[4, 0] = 0.3
    from r3lib.indirect.reader import Tolerances, read_structure

    s = read_structure(sol, Tolerances(cruise=0.02))
    arcs = s.joint_arcs(1)
    assert [(a.kind, a.side) for a in arcs] == [("control-bound", 1), ("velocity-bound", 1), ("cruise", 0),
                                              ("control-bound", 1)]
    assert arcs[1].end == arcs[2].start == s.joint_arcs(2)[1].start


@pytest.mark.parametrize("w_before", [0.0, 1.0])
def test_a_saturated_point_before_the_cruise_goes_to_the_arc_before_only_where_its_w_vanishes(w_before):
    """u1 = -u_max at the last grid point before the cruise: where joint 1's switching function
    estimate is already as small as on the cruise, the point is the free motion's start inside the
    junction's grid interval and the +u_max arc runs to the cruise; where it is not, the reader keeps
    a -u_max arc there (or refuses the one-point arc)."""
    sol = _synthetic(joint1_bound=slice(0, 0))
    sol.u[4, 0] = -7.5
    sol.switching_functions()[4, 0] = w_before
    try:
        kinds = _joint1_kinds(sol)
    except StructureError:
        kinds = None
    if w_before == 0.0:
        assert kinds == [("control-bound", 1), ("cruise", 0), ("control-bound", 1)]
    else:
        assert kinds is None or ("control-bound", -1) in kinds


def test_noisy_switching_functions_on_a_long_cruise_are_read_by_the_looser_hypothesis():
    """Joint 1's switching function estimate rings at 8 % of its largest magnitude on the cruise
    (as on a long cruise of the random benchmark): the 2 % cruise reader does not read a cruise
    there, the looser one of :data:`r3lib.indirect.hypotheses.CRUISE_NOISY_SWITCHING` does."""
    from r3lib.indirect.hypotheses import CRUISE_NOISY_SWITCHING, CRUISE_SWITCHING, READER_TOLERANCES
    from r3lib.indirect.cruise import cruise_runs
    from r3lib.indirect.reader import Tolerances

    sol = _synthetic(joint1_bound=slice(0, 0))
    sol.switching_functions()[5:35, 0] = 0.08 * (-1.0) ** np.arange(30)
    assert cruise_runs(sol, Tolerances(cruise=CRUISE_SWITCHING)) == []
    assert cruise_runs(sol, Tolerances(cruise=CRUISE_NOISY_SWITCHING)) == [(5, 34, (2,))]
    assert [t.cruise for t in READER_TOLERANCES].index(CRUISE_NOISY_SWITCHING) > \
        max(k for k, t in enumerate(READER_TOLERANCES) if t.cruise == CRUISE_SWITCHING)


def test_a_switch_in_the_last_grid_interval_after_a_cruise_is_a_structure_error():
    """The one grid point between a cruise's end and the final point goes to the cruise (its
    switching function estimate is as small as there); the switch left in the last grid interval
    is refused by name (it was an IndexError that cost the maneuver its result)."""
    from r3lib.indirect.reader import Tolerances, read_structure

    sol = _synthetic(joint1_bound=slice(0, 0))
    sol.x[5:39, 4], sol.u[5:39] = -1.5, 1.0
    sol.switching_functions()[5:39, [0, 2]] = 0.0
    sol.u[39, 0], sol.u[40, 0] = -7.5, 7.5
    sol.switching_functions()[39, 0] = 0.0
    with pytest.raises(StructureError, match="last grid interval"):
        read_structure(sol, Tolerances(cruise=0.02))


def _riding(kind3: str = "velocity-bound") -> list[Arc]:
    """Joint 1 on its velocity bound over [0.1, 0.8]; joint 3 on ``kind3`` over [0.2, 0.7], its upper
    velocity bound (after u3 = u_max) or u3 = -u_max (between u3 = u_max arcs)."""
    side, after = (1, -1) if kind3 == "velocity-bound" else (-1, 1)
    return [Arc("control-bound", 1, 0.0, 0.1, 1), Arc("velocity-bound", 1, 0.1, 0.8, 1),
            Arc("control-bound", 1, 0.8, 1.0, -1), Arc("control-bound", 3, 0.0, 0.2, 1),
            Arc(kind3, 3, 0.2, 0.7, side), Arc("control-bound", 3, 0.7, 1.0, after)]


def _with_singular_arc_of_joint_2(kind3: str = "velocity-bound") -> Structure:
    return Structure(tuple(_riding(kind3) + [
        Arc("control-bound", 2, 0.0, 0.15, 1), Arc("control-bound", 2, 0.15, 0.3, -1), Arc("singular", 2, 0.3, 0.6, 0),
        Arc("control-bound", 2, 0.6, 0.75, 1), Arc("control-bound", 2, 0.75, 1.0, -1)]), 1.0)


def test_a_singular_arc_beside_two_riding_joints_is_read_as_a_cruise():
    """From the later entry (joint 3's, 0.2) to the earlier exit (joint 3's, 0.7); joint 2's bang arcs
    that reach into it end or start there."""
    from r3lib.indirect.cruise import singular_as_cruise

    cruise = singular_as_cruise(_with_singular_arc_of_joint_2())
    assert [(a.kind, a.start, a.end, a.side) for a in cruise.joint_arcs(2)] == [
        ("control-bound", 0.0, 0.15, 1), ("control-bound", 0.15, 0.2, -1), ("cruise", 0.2, 0.7, 0),
        ("control-bound", 0.7, 0.75, 1), ("control-bound", 0.75, 1.0, -1)]
    assert cruise.joint_arcs(1) == _with_singular_arc_of_joint_2().joint_arcs(1) and not cruise.has_singular_arcs


@pytest.mark.parametrize("start, end", [(0.1, 0.75), (0.25, 0.9)])
def test_a_singular_arc_that_outlasts_the_cruise_gives_its_remnant_to_the_neighbouring_arc(start, end):
    """Joint 2's singular arc reaches past the cruise [0.2, 0.7] on one side: the remnant, where
    lambda_2 = 0 at the cruise's end makes every singular junction condition hold identically, is
    merged into the bang arc beyond it (maneuvers 30 and 49 of the benchmark)."""
    from r3lib.indirect.cruise import singular_as_cruise

    structure = Structure(tuple(_riding() + [
        Arc("control-bound", 2, 0.0, start, 1), Arc("singular", 2, start, end, 0),
        Arc("control-bound", 2, end, 1.0, -1)]), 1.0)
    cruise = singular_as_cruise(structure)
    assert [(a.kind, a.start, a.end, a.side) for a in cruise.joint_arcs(2)] == [
        ("control-bound", 0.0, 0.2, 1), ("cruise", 0.2, 0.7, 0), ("control-bound", 0.7, 1.0, -1)]


def test_two_singular_arcs_beside_one_riding_joint_are_read_as_one_cruise_of_both():
    """Joint 1 rides on [0.1, 0.8] while joints 2 and 3 lie inside their bounds (maneuver 52 of the
    benchmark): both are free there by (C1), and both get a cruise over joint 1's velocity arc."""
    from r3lib.indirect.cruise import singular_as_cruise

    riding = [a for a in _riding() if a.joint == 1]
    structure = Structure(tuple(riding + [
        Arc("control-bound", 2, 0.0, 0.15, 1), Arc("singular", 2, 0.15, 0.75, 0), Arc("control-bound", 2, 0.75, 1.0, -1),
        Arc("control-bound", 3, 0.0, 0.12, -1), Arc("singular", 3, 0.12, 0.78, 0), Arc("control-bound", 3, 0.78, 1.0, 1)]),
        1.0)
    cruise = singular_as_cruise(structure)
    for j, sides in ((2, (1, -1)), (3, (-1, 1))):
        assert [(a.kind, a.start, a.end, a.side) for a in cruise.joint_arcs(j)] == [
            ("control-bound", 0.0, 0.1, sides[0]), ("cruise", 0.1, 0.8, 0), ("control-bound", 0.8, 1.0, sides[1])]


def test_a_singular_arc_beside_a_bang_arc_stays_singular():
    from r3lib.indirect.cruise import singular_as_cruise

    assert singular_as_cruise(_with_singular_arc_of_joint_2("control-bound")) is None


def test_all_three_joints_on_their_bounds_cut_a_cruise_unless_free_bounds():
    """Joints 1 and 3 touch their velocity bounds at grid point 20 of joint 2's cruise, so all three
    are on their bounds there.  The cruise readers cut the cruise there (where all three ride, none
    is free), and so find none; the long-cruise hypothesis (``free_bounds``) reads the touches as the free
    joints' motion and the cruise as one (maneuver 45 of the random benchmark)."""
    from r3lib.indirect.cruise import cruise_runs
    from r3lib.indirect.reader import Tolerances

    sol = _synthetic(joint1_bound=slice(20, 21))
    sol.x[20, 5] = 5.2
    assert cruise_runs(sol, Tolerances(cruise=0.02)) == []
    assert cruise_runs(sol, Tolerances(cruise=0.02, free_bounds=True)) == [(5, 34, (2,))]


def test_a_run_past_the_riding_joints_exit_is_cut_to_its_bound():
    """After the cruise (points 5..34) joint 3 rides its own velocity bound to point 37 and every
    switching function stays small there: the run of small W~ reaches past joint 2's exit, and the
    long-cruise hypothesis (``free_bounds``) cuts the cruise to joint 2's bound run in it."""
    from r3lib.indirect.cruise import cruise_runs
    from r3lib.indirect.reader import Tolerances

    sol = _synthetic(joint1_bound=slice(0, 0))
    sol.x[30:38, 5] = 5.2
    sol.switching_functions()[35:38] = 0.0
    assert cruise_runs(sol, Tolerances(cruise=0.02)) == []
    assert cruise_runs(sol, Tolerances(cruise=0.02, free_bounds=True)) == [(5, 34, (2,))]


def test_the_connection_keeps_the_bounds_between_its_mesh_points():
    """Joint 1 must move 2.3 rad in 1 s from rest to rest, so the least-energy connection rides its
    velocity bound: sampled densely by CVODES, qd1 stays within the bound's margin between the mesh
    points too (kept only at the mesh points, it rose 2e-4 beyond it here, and 1 % beyond the bound
    itself on maneuver 38 of the random benchmark)."""
    problem = Problem(objective="time", **MANEUVER)
    x1 = np.array([0.0, 0.5, 0.0, 0.0, -1.5, 0.0])
    conn = connect(problem, LAW, x1, np.array([2.3, 0.3, 0.0, 0.0]), 1.0)
    x = connection_samples(problem, conn, 8)[1]
    keep = (1 - BOUND_MARGIN) * problem.qd_max[0]
    assert np.max(np.abs(conn.x[:, 3])) == pytest.approx(keep, rel=1e-8)  # the bound is active
    assert np.max(np.abs(x[:, 3])) <= keep * (1 + 1e-5)


def test_the_long_cruise_hypotheses_come_on_the_last_mesh_only():
    """On every mesh they certified benchmark maneuver 46 on a coarse mesh with a structure 1.2e-5 s
    above the minimum that a finer mesh's hypotheses certify (r3lib 0.2.18): they are tried after
    the refinement, before the singular hypotheses."""
    from r3lib.indirect.hypotheses import FREE_BOUNDS_TOLERANCES, READER_TOLERANCES

    assert FREE_BOUNDS_TOLERANCES and all(t.free_bounds and t.cruise for t in FREE_BOUNDS_TOLERANCES)
    assert not any(t.free_bounds for t in READER_TOLERANCES)
