"""Boundary arcs of angle bounds, second order state constraints (issue 11, part 2).

The junction conditions are checked first on the problem of Bryson, Denham and Dreyfus (1963)
with a bound l <= 1/6, whose solution has a boundary arc (Bryson and Ho, sec. 3.11): x'' = u,
minimize J = int_0^1 u^2 / 2, x(0) = 0, x'(0) = 1, x(1) = 0, x'(1) = -1, x <= l.  On [0, 3 l]
x = l (1 - (1 - t / (3 l))^3), on [3 l, 1 - 3 l] x = l and u = 0, then mirrored; J = 4 / (9 l).
In the BDD form with S = x^2 - l^2 (as the library writes the angle bounds, S^(1) = 2 x x',
S^(2) = 2 x'^2 + 2 x u) the adjoints are lambda_x = 2 / (9 l^2), lambda_v = (2 / (3 l)) (1 - t / (3 l))
before the arc, lambda_x = -2 / (9 l^2), lambda_v = (2 / (9 l^2)) (t - t2) on it and after it
(lambda continuous at the exit t2), eta = -lambda_v / (2 l) >= 0 on the arc, falling to 0 at t2,
and the entry jump lambda(t1+) = lambda(t1-) - nu1 grad S - nu2 grad S^(1) has
nu1 = 2 / (9 l^3) = -dJ/d(l^2) and nu2 = eta(t1+) = (1 - 6 l) / (9 l^3).
"""
from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from test_angle_bounds import _cost, _embed, _flow

from r3lib.indirect import conditions as cond
from r3lib.indirect import NewtonOptions, guess, symbolic
from r3lib.indirect.bvp import touch_conditions
from r3lib.indirect.structure import Arc, Event

BOUND = 0.125
"""l of the closed-form test, below 1/6 where the solution has a boundary arc."""


def closed_form(l: float) -> dict:
    """Entry, exit, cost, the adjoints at the entry (before, after) and the multipliers."""
    c = 2 / (9 * l**2)
    return {"t1": 3 * l, "t2": 1 - 3 * l, "cost": 4 / (9 * l), "lam_minus": (c, 0.0),
            "lam_plus": (-c, -c * (1 - 6 * l)), "nu1": 2 / (9 * l**3), "nu2": (1 - 6 * l) / (9 * l**3)}


def _on_arc(y, tau):
    """The boundary arc: x = l, x' = 0, u = 0 (S^(2) = 0); lambda_x' = -2 eta u = 0, lambda_v' = -lambda_x."""
    return ca.vertcat(y[0], y[1], y[2], y[3] - y[2] * tau)


def _eta(y):
    """eta from dH/du = u + lambda_v + 2 x eta = 0 on the arc (u = 0)."""
    return -y[3] / (2 * y[0])


def shoot_boundary_arc(l: float, sign: float = 1.0) -> dict:
    """The BDD multipoint BVP of the boundary arc, assembled from the library's jump
    (:func:`conditions.angle_entry_jump`, its sign times ``sign``) and tangency conditions
    (:func:`bvp.touch_conditions`, S = S^(1) = 0).  Unknowns (lambda(0), t1, t2, nu1, nu2);
    conditions: S = S^(1) = 0 and u(t1-) = u(t1+) = 0 (H regular: the control is continuous)
    at the entry, eta(t2-) = 0 at the exit, x(1) = 0, x'(1) = -1: six of each.  Newton starts
    20 % off the closed form in lambda(0), t1 and t2, with nu1 = nu2 = 0."""
    z = ca.SX.sym("z", 6)
    lam0, t1, t2, nu1, nu2 = z[:2], z[2], z[3], z[4], z[5]
    y_minus = _flow(ca.vertcat(0, 1, lam0), t1)
    x_minus = _embed(y_minus[0], y_minus[1])
    jump = sign * cond.angle_entry_jump(0, x_minus, nu1, nu2)
    y_plus = y_minus + ca.vertcat(0, 0, jump[0], jump[3])
    y_exit = _on_arc(y_plus, t2 - t1)
    y_end = _flow(y_exit, 1 - t2)
    event = Event("entry", 1, 0.5, Arc("free", 1, 0.0, 0.5, 0), Arc("angle-bound", 1, 0.5, 1.0, 1), side=1)
    problem = SimpleNamespace(q_max=np.array([l, 1.0, 1.0]))
    entry = touch_conditions(problem, SimpleNamespace(kind="angle-touch", joint=1, side=event.after.side),
                             x_minus, ca.DM.zeros(6))
    res = ca.vertcat(*entry, -y_minus[3], _eta(y_exit), y_end[0], y_end[1] + 1)
    solver = ca.rootfinder("arc", "newton", ca.Function("F", [z], [res]))
    exact = closed_form(l)
    guess = 0.8 * np.array([*exact["lam_minus"][:1], 2 / (3 * l), exact["t1"], exact["t2"], 0.0, 0.0])
    zs = np.array(solver(ca.DM(guess))).ravel()
    out = ca.Function("out", [z], [y_minus[2:], y_plus[2:], _eta(y_plus), _eta(y_exit), res,
                                   _cost(ca.vertcat(0, 1, lam0), t1) + _cost(y_exit, 1 - t2)])
    lam_m, lam_p, eta_entry, eta_exit, r, cost = (np.array(v).ravel() for v in out(zs))
    return {"t1": zs[2], "t2": zs[3], "nu1": zs[4], "nu2": zs[5], "lam_minus": lam_m, "lam_plus": lam_p,
            "eta_entry": float(eta_entry[0]), "eta_exit": float(eta_exit[0]), "cost": float(cost[0]),
            "residual": float(np.max(np.abs(r)))}


def test_boundary_arc_of_the_closed_form_solution():
    """Entry and exit times, the adjoints on both sides of the entry, the cost and the multipliers
    of the Bryson-Denham boundary arc, from the library's jump and tangency conditions."""
    exact, shot = closed_form(BOUND), shoot_boundary_arc(BOUND)
    assert shot["residual"] < 1e-12
    assert shot["t1"] == pytest.approx(exact["t1"], abs=1e-12)
    assert shot["t2"] == pytest.approx(exact["t2"], abs=1e-12)
    np.testing.assert_allclose(shot["lam_minus"], exact["lam_minus"], atol=1e-9)
    np.testing.assert_allclose(shot["lam_plus"], exact["lam_plus"], atol=1e-9)
    assert shot["cost"] == pytest.approx(exact["cost"], rel=1e-12)
    assert shot["nu1"] == pytest.approx(exact["nu1"], rel=1e-10)
    assert shot["nu2"] == pytest.approx(exact["nu2"], rel=1e-10)


def test_boundary_arc_multipliers_and_their_signs():
    """nu1 >= 0, nu2 >= 0 and nu2 = eta(t1+) (dH/du = 0 after the jump), eta(t2-) = 0; eta is linear
    and falls from nu2 to 0 on the arc.  A flipped jump also solves the BVP, with nu1, nu2 < 0:
    the signs are what tells the right jump."""
    shot = shoot_boundary_arc(BOUND)
    assert shot["nu1"] > 0 and shot["nu2"] > 0
    assert shot["eta_entry"] == pytest.approx(shot["nu2"], rel=1e-12)
    assert abs(shot["eta_exit"]) < 1e-12
    flipped = shoot_boundary_arc(BOUND, sign=-1.0)
    assert flipped["residual"] < 1e-12 and flipped["nu1"] < 0 and flipped["nu2"] < 0


def test_boundary_arc_nu1_is_the_sensitivity_of_the_cost_to_the_bound():
    """nu1 = -dJ/dc for x^2 <= c = l^2, by finite differences of the BVP's optimal cost."""
    h = 1e-5
    up, down = shoot_boundary_arc(BOUND + h), shoot_boundary_arc(BOUND - h)
    dj_dc = (up["cost"] - down["cost"]) / ((BOUND + h) ** 2 - (BOUND - h) ** 2)
    assert shoot_boundary_arc(BOUND)["nu1"] == pytest.approx(-dj_dc, rel=1e-8)


def test_angle_entry_jump_is_minus_the_multipliers_times_the_gradients():
    """-nu1 grad_x S_i - nu2 grad_x S_i^(1) by CasADi's gradients of S_i = q_i^2 - q_i,max^2 and
    S_i^(1) = 2 q_i qd_i, at a state off the tangency (qd_i != 0), numbers and expressions."""
    x = np.array([0.1, -2.01, 0.3, 0.5, 0.05, -0.2])
    xs, n1, n2 = ca.SX.sym("x", 6), ca.SX.sym("n1"), ca.SX.sym("n2")
    grads = [ca.jacobian(e, xs).T for e in (xs[1] ** 2 - 2.01**2, 2 * xs[1] * xs[4])]
    gap = ca.Function("g", [xs, n1, n2], [cond.angle_entry_jump(1, xs, n1, n2) + n1 * grads[0] + n2 * grads[1]])
    np.testing.assert_allclose(np.array(gap(x, 0.7, 0.3)).ravel(), np.zeros(6), atol=1e-15)
    np.testing.assert_allclose(cond.angle_entry_jump(1, x, 0.7, 0.3),
                               [0, 2 * (0.7 * 2.01 - 0.3 * 0.05), 0, 0, 2 * 0.3 * 2.01, 0], rtol=1e-14)


def test_sympy_boundary_arc_entry():
    """The sympy derivation: S^(2) holds u (order 2), the jump equals the library's, the change of H
    across the entry is W(t1-) (u+ - u-) (zero iff W~_i(t1-) = 0) and eta(t1+) = nu2."""
    import sympy as sp

    f = symbolic.boundary_arc_formulas()
    q, qd, qmax, a, b = f["symbols"]
    assert sp.diff(f["S1"], f["u_minus"]) == 0 and sp.diff(f["S2"], f["u_plus"]) != 0
    assert sp.simplify(f["dH"] - f["W_minus"] * (f["u_boundary"] - f["u_minus"])) == 0
    assert f["eta_plus"] == f["nu2"]
    values = {q: -2.01, qd: 0.05, f["nu1"]: 0.7, f["nu2"]: 0.3}
    jump = [float(v) for v in f["jump"].subs(values)]
    np.testing.assert_allclose(jump, np.asarray(cond.angle_entry_jump(0, [-2.01, 0, 0, 0.05, 0, 0], 0.7, 0.3))[[0, 3]],
                               rtol=1e-14)


# --------------------------------------------------------------------------
# The robot's BVP with an angle-bound arc
# --------------------------------------------------------------------------

from test_angle_bounds import BANG_ARCS, bound_sensitivity  # noqa: E402

from r3lib.errors import StructureError  # noqa: E402
from r3lib.indirect.bvp import build_residual, make_layout, tangency  # noqa: E402
from r3lib.indirect.structure import Structure  # noqa: E402
from r3lib.problem import Problem  # noqa: E402

ARC_OF_Q2 = (Arc("control-bound", 2, 0.0, 0.25, -1), Arc("angle-bound", 2, 0.25, 0.4, -1),
             Arc("control-bound", 2, 0.4, 0.5, 1))
"""Joint 2 enters its lower angle bound from a bang arc and leaves it into one."""


def test_angle_arc_adds_three_plus_one_unknowns_and_conditions():
    """The entry brings t1, nu1, nu2 and the conditions q_i = -q_i,max, qd_i = 0, W~_i(t1-) = 0; the exit
    t2 and eta_i(t2-) = 0: the BVP stays square.  Energy structures and a free arc next to it are refused."""
    problem = Problem.paper()
    plain = make_layout(problem, Structure(BANG_ARCS, 0.5), nodes=6)
    arcs = BANG_ARCS[:2] + ARC_OF_Q2 + BANG_ARCS[4:]
    layout = make_layout(problem, Structure(arcs, 0.5), nodes=7)
    entry = [i for i, e in enumerate(layout.structure.events) if e.kind == "entry"]
    assert layout.entries == (entry[0], entry[0])
    assert layout.nus.stop - layout.nus.start == 2 and layout.n_intervals == plain.n_intervals + 1
    assert layout.size == 6 + 12 * (layout.n_segments - 1) + layout.n_intervals + 2
    assert build_residual(problem, layout).size1_out(0) == layout.size
    with pytest.raises(StructureError, match="between bang arcs only"):
        make_layout(Problem.paper("energy", tf=0.5), Structure(arcs, 0.5, "energy"))
    with pytest.raises(StructureError, match="between bang arcs only"):
        make_layout(Problem.paper(angle_limits=False), Structure(arcs, 0.5))


def test_direct_multiplier_of_the_closed_form_arc():
    """The direct-adjoining form of the same solution: lambda~ = lambda + eta grad S^(1) - eta' grad S is
    zero on the arc (:func:`guess.bdd_from_direct` inverts it), the atoms of mu >= 0 at the junctions are
    zeta1 = nu1 + eta'(t1+) and zeta2 = -eta'(t2-), both 1 / (9 l^3), and mu = eta'' = 0 in between;
    :func:`guess.angle_arc_multipliers` recovers nu1 = zeta1 + zeta2 and nu2 = zeta2 (t2 - t1) from them."""
    l, exact, shot = BOUND, closed_form(BOUND), shoot_boundary_arc(BOUND)
    rate = -shot["eta_entry"] / (shot["t2"] - shot["t1"])  # eta linear on the arc, 0 at t2
    zeta1, zeta2 = shot["nu1"] + rate, -rate
    assert zeta1 == pytest.approx(1 / (9 * l**3), rel=1e-10) and zeta2 == pytest.approx(1 / (9 * l**3), rel=1e-10)
    t = np.linspace(shot["t1"], shot["t2"], 7)
    x = np.tile([l, 0, 0, 0, 0, 0], (7, 1))
    eta = np.zeros((7, 3))
    eta[:, 0] = shot["eta_entry"] + rate * (t - t[0])
    rates = np.zeros((7, 3))
    rates[:, 0] = rate
    lam = guess.bdd_from_direct(np.zeros((7, 6)), x, eta, ["angle", None, None], rates)
    np.testing.assert_allclose(lam[:, 0], exact["lam_plus"][0], rtol=1e-10)
    np.testing.assert_allclose(lam[:, 3], 2 / (9 * l**2) * (t - exact["t2"]), atol=1e-9)
    weights = np.r_[zeta1, np.zeros(5), zeta2]
    eta_est, rate_est, (nu1, nu2) = guess.angle_arc_multipliers(t, x[:, 0], 2 * l * weights, 0, 6)
    assert nu1 == pytest.approx(shot["nu1"], rel=1e-10) and nu2 == pytest.approx(shot["nu2"], rel=1e-10)
    np.testing.assert_allclose(eta_est, eta[:, 0], rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(rate_est[:-1], rate, rtol=1e-10)


# --------------------------------------------------------------------------
# A robot maneuver with an angle-bound arc: the paper's with 3 kg and q2 ending at -2.0
# --------------------------------------------------------------------------

from dataclasses import replace  # noqa: E402

from r3lib.collocation import solve_collocation  # noqa: E402
from r3lib.hybrid import solve  # noqa: E402
from r3lib.indirect.hypotheses import ANGLE_ARC_TOLERANCES  # noqa: E402
from r3lib.indirect.reader import Tolerances, read_structure  # noqa: E402
from r3lib.indirect.verification import VERIFICATION_TOLERANCES  # noqa: E402
from r3lib.problem import PAPER_QF  # noqa: E402

ARC_MANEUVER = Problem.paper(load=3.0).with_(qf=(PAPER_QF[0], -2.0, PAPER_QF[2]))
"""q2 ends 0.01 rad inside its bound -2.01 and waits on it before (found by trying loads 1 to 5 kg
and q2(tf) = -1.95, -2.0, -2.005; the others touch the bound or fail elsewhere)."""


@pytest.fixture(scope="module")
def arc_maneuver():
    """The hybrid method on :data:`ARC_MANEUVER` (no regularized fallback)."""
    return solve(ARC_MANEUVER, regularize=False)


def _angle_arc(shooting):
    """(entry event, exit event, nu1, nu2) of the single angle-bound arc of a shooting solution."""
    events = shooting.structure.events
    (entry,) = [e for e in events if e.kind == "entry" and e.after.kind == "angle-bound"]
    (exit_,) = [e for e in events if e.kind == "exit" and e.before == entry.after]
    nu1, nu2 = (j["nu"] for j in shooting.jumps() if j["time"] == entry.time)
    return entry, exit_, nu1, nu2


def test_arc_maneuver_is_certified_with_an_angle_arc_of_q2(arc_maneuver):
    """Certified: q2 runs on its lower bound between two bang arcs of u2, with q2 = -q2,max and qd2 = 0
    along the dense output there, u2 inside its bounds (the boundary control), eta2 > 0 and convex
    (mu = eta'' >= 0), nu1, nu2 > 0, nu2 = eta2(t1+) and the atoms of the direct multiplier >= 0."""
    assert arc_maneuver.certified
    sh = arc_maneuver.result.shooting
    entry, exit_, nu1, nu2 = _angle_arc(sh)
    assert (entry.joint, entry.after.side) == (2, -1)
    assert entry.before.kind == exit_.after.kind == "control-bound"
    v = sh.verification
    assert v["passed"] and v["angle_arc_nu_min"] == min(nu1, nu2) > 0 and v["angle_arc_atom_min"] > 0
    # nu2 = eta2(t1+) holds as far as Newton solved the BVP: to its step tolerance, relative (the
    # gap was 7.7e-17 against nu2 = 5.6e-5, i.e. 1.4e-12 relative, on one machine; below 1e-12 on another)
    assert v["nu_minus_eta_entry"] < NewtonOptions().step_tol * nu2
    on = (sh.t > entry.time) & (sh.t < exit_.time)
    np.testing.assert_allclose(sh.x[on, 1], -ARC_MANEUVER.q_max[1], atol=1e-12)
    np.testing.assert_allclose(sh.x[on, 4], 0.0, atol=1e-12)
    assert np.all(np.abs(sh.trajectory.u[on, 1]) < ARC_MANEUVER.umax)
    eta = sh.trajectory.eta[on, 1]
    assert np.all(eta > 0) and np.all(np.diff(eta) < 0) and np.all(np.diff(eta, 2) >= 0)
    assert v["angle_excess"] <= VERIFICATION_TOLERANCES["bound_violation"]


def test_arc_maneuver_nu1_is_the_sensitivity_of_tf_to_the_bound(arc_maneuver):
    """nu1 = -d tf / d (q2,max^2): shooting the same structure with q2,max moved by +-h (as for the
    Bryson-Denham arc, where nu1 = -dJ/d(l^2))."""
    sh = arc_maneuver.result.shooting
    _, _, nu1, _ = _angle_arc(sh)
    assert nu1 == pytest.approx(bound_sensitivity(ARC_MANEUVER, sh, 2), rel=1e-6)


def test_arc_maneuver_tf_against_uniform_collocation(arc_maneuver):
    """The certified tf agrees with uniform collocation to its own accuracy (161 against 241 points)."""
    coarse = solve_collocation(ARC_MANEUVER, 161, guess=arc_maneuver.collocation[-1])
    fine = solve_collocation(ARC_MANEUVER, 241, guess=coarse)
    assert abs(arc_maneuver.tf - fine.tf) < abs(coarse.tf - fine.tf)


def test_arc_maneuver_read_as_a_touch_is_refused(arc_maneuver):
    """The other hypothesis: the same collocation read with its run on the bound as a touch point
    (angle_touch longer than the run) is refused by the reader, since u2 lies inside its bounds along
    the run (the boundary control), which a touch keeping the bang law through it cannot explain."""
    sol = arc_maneuver.collocation[-1]
    entry, exit_, _, _ = _angle_arc(arc_maneuver.result.shooting)
    run = int(np.sum(np.abs(np.abs(sol.x[:, 1]) / ARC_MANEUVER.q_max[1] - 1) < Tolerances().state))
    assert run > Tolerances().angle_touch  # so the default reader took it for an arc
    with pytest.raises(StructureError, match="u2 lies between its bounds") as err:
        read_structure(sol, replace(Tolerances(), angle_touch=2 * run + 1))
    assert all(entry.time - 0.01 < t < exit_.time + 0.01 for t in err.value.times)


def test_tangency_of_both_orders():
    """Entry of a velocity bound: qd_i on it (one condition); of an angle bound: q_i on it and qd_i = 0
    (S = S^(1) = 0, two), in the BVP and in the adjoint-free cross-check alike."""
    problem = Problem.paper()
    x = np.array([0.1, -2.0, 0.3, 0.5, -1.4, 0.2])
    angle = Event("entry", 2, 0.3, ARC_OF_Q2[0], ARC_OF_Q2[1])
    velocity = Event("entry", 2, 0.3, ARC_OF_Q2[0], Arc("velocity-bound", 2, 0.25, 0.4, -1))
    np.testing.assert_allclose(tangency(problem, angle, x), [-2.0 + problem.q_max[1], -1.4])
    np.testing.assert_allclose(tangency(problem, velocity, x), [-1.4 + problem.qd_max[1]])


SHORT_ARC = Problem.paper(load=3.0).with_(qf=(PAPER_QF[0], -1.98, PAPER_QF[2]))
"""q2 ends 0.03 rad inside its bound: a short arc, on only two grid points of the first mesh."""


def test_short_run_is_read_as_a_touch_first_then_as_an_arc():
    """The mesh cannot tell: q2 is on its bound at two grid points (up to Tolerances.angle_touch, so the
    default reader tries a touch point, which it refuses, u2 lying inside its bounds there); the
    hypothesis of :data:`ANGLE_ARC_TOLERANCES` reads an arc, and that one is certified."""
    out = solve(SHORT_ARC, regularize=False)
    assert out.certified
    sol = out.result.collocation[-1]
    run = int(np.sum(np.abs(np.abs(sol.x[:, 1]) / SHORT_ARC.q_max[1] - 1) < Tolerances().state))
    assert 1 < run <= Tolerances().angle_touch
    label = f"{sol.stats.grid} points: "
    assert any(a.startswith(label) and "u2 lies between its bounds" in a for a in out.attempts)
    read = read_structure(sol, ANGLE_ARC_TOLERANCES)
    assert any(a.kind == "angle-bound" and a.joint == 2 for a in read.arcs)
    entry, exit_, nu1, nu2 = _angle_arc(out.result.shooting)
    assert nu1 > 0 and nu2 > 0 and out.result.shooting.verification["angle_arc_atom_min"] > 0


def test_collocation_multipliers_estimate_nu1(arc_maneuver):
    """The collocation's bound multipliers of q2 on the arc are the direct measure mu: their sum
    estimates nu1 (:func:`guess.angle_arc_multipliers`) to a few percent (measured: 1.5 %), with the
    right sign; nu2 = eta(t1+) is a first moment of mu and rougher (measured: 31 %)."""
    sh = arc_maneuver.result.shooting
    z0 = guess.initial_guess(ARC_MANEUVER, sh.layout, arc_maneuver.result.collocation[-1])
    entry, _, nu1, nu2 = _angle_arc(sh)
    first = sh.layout.entries.index(sh.structure.events.index(entry))
    est1, est2 = z0[sh.layout.nus][first : first + 2]
    assert est1 == pytest.approx(nu1, rel=0.05)
    assert est2 == pytest.approx(nu2, rel=0.5)


def test_adjoint_free_controls_hold_an_angle_bound():
    """table3.law_controls (the benchmark's independent simulation) keeps q_j on its angle bound:
    qdd_j = -qd_j^2 / q_j, the boundary control of S_j^(2) = 0, next to bang controls."""
    from r3lib.studies.table3 import law_controls

    problem = Problem.paper(load=3.0)
    for qd2 in (0.0, 0.3):
        x = np.array([0.4, -2.01, 0.2, 1.0, qd2, -0.5])
        u = law_controls(problem, ("bang+", "angle-", "bang-"), x)
        qdd = problem.robot.qdd(x[:3], x[3:], u)
        assert u[0] == problem.umax and u[2] == -problem.umax
        assert qdd[1] == pytest.approx(-qd2**2 / x[1], abs=1e-12)
