"""The minimum-energy motion J2 on the BVP core (r3lib.indirect): structure, shooting, verification."""
from __future__ import annotations

import numpy as np
import pytest

from r3lib.collocation import refine
from r3lib.errors import ConvergenceError, StructureError
from r3lib.indirect import Arc, NewtonOptions, Structure, read_structure, shoot
from r3lib.problem import Problem

TF = 0.53


@pytest.fixture(scope="module")
def energy_problem() -> Problem:
    return Problem.paper("energy", tf=TF)


@pytest.fixture(scope="module")
def energy_collocation(energy_problem):
    """Collocation solutions on 21, 41, 81 and 161 points (warm-started chain)."""
    return {s.stats.grid: s for s in refine(energy_problem, (13, 21, 41, 81, 161))}


@pytest.fixture(scope="module")
def energy_shooting(energy_problem, energy_collocation):
    sol = energy_collocation[41]
    return shoot(energy_problem, read_structure(sol), sol)


def test_structure_of_the_minimum_energy_motion(energy_collocation):
    """u1 starts on its lower bound and ends on its upper bound; u2, u3 stay inside (sec. 4)."""
    st = read_structure(energy_collocation[81])
    assert [(a.kind, a.side) for a in st.joint_arcs(1)] == [("control-bound", -1), ("free", 0), ("control-bound", 1)]
    assert [a.kind for a in st.joint_arcs(2) + st.joint_arcs(3)] == ["free", "free"]
    assert [e.kind for e in st.events] == ["switch", "switch"]
    assert st.interval_laws() == [("bang-", "stationary", "stationary"), ("stationary",) * 3,
                                  ("bang+", "stationary", "stationary")]


def test_shooting_converges_and_verifies(energy_shooting):
    v = energy_shooting.verification
    assert energy_shooting.certified
    assert energy_shooting.history[-1].residual < 1e-10
    assert v["terminal_error"] < 1e-10
    assert v["hamiltonian_relative_deviation"] < 1e-8  # H is constant along an autonomous problem
    assert v["switching_sign_violation"] <= 1e-9 and v["stationarity"] < 1e-8
    assert np.all(np.abs(energy_shooting.x[:, 3:6]) < energy_shooting.problem.qd_max)  # velocity bounds inactive
    assert np.all(np.abs(energy_shooting.u) <= 7.5 + 1e-9)


def test_controls_are_continuous_at_the_junctions(energy_shooting):
    """H is strictly convex in u, so the saturated control joins the stationary one continuously."""
    t, u = energy_shooting.t, energy_shooting.u
    assert energy_shooting.verification["control_jump"] < 1e-8
    for ts in energy_shooting.switching_times:
        k = np.flatnonzero(np.isclose(t, ts, rtol=0, atol=1e-12))
        assert len(k) >= 2
        assert np.abs(u[k].max(axis=0) - u[k].min(axis=0)).max() < 1e-8
        assert abs(abs(u[k[0], 0]) - 7.5) < 1e-8


def test_collocation_converges_to_the_shooting_value(energy_shooting, energy_collocation):
    """The collocation's J2 error falls with the grid and is small on 161 points."""
    j = energy_shooting.objective
    errors = [abs(energy_collocation[n].objective - j) for n in (21, 81, 161)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-5
    assert errors[0] < 1e-2


def test_shooting_is_independent_of_the_node_count(energy_problem, energy_collocation, energy_shooting):
    sol = energy_collocation[41]
    other = shoot(energy_problem, read_structure(sol), sol, nodes=5)
    assert other.nodes == 5 and energy_shooting.nodes == 15
    assert abs(other.objective - energy_shooting.objective) < 1e-9
    assert np.allclose(other.switching_times, energy_shooting.switching_times, atol=1e-9)


def test_switching_times_near_the_collocation_estimates(energy_collocation, energy_shooting):
    sol = energy_collocation[161]
    h = sol.t[1] - sol.t[0]
    assert np.allclose(read_structure(sol).switching_times, energy_shooting.switching_times, atol=h)


def test_power_starts_saturated_on_all_joints():
    """The paper: for J3 |u_i| = u_max near t = 0 because qd(0) = 0 (sec. 3.1)."""
    sol = refine(Problem.paper("power", tf=TF), (13, 41))[-1]
    st = read_structure(sol)
    assert [st.joint_arcs(j)[0].kind for j in (1, 2, 3)] == ["control-bound"] * 3


def test_incomplete_structure_is_not_certified(energy_problem, energy_collocation):
    """Without the saturated arcs of u1 the BVP has no solution with |u1| <= 7.5."""
    sol = energy_collocation[41]
    free = Structure(tuple(Arc("free", j, 0.0, TF, 0) for j in (1, 2, 3)), TF, "energy")
    with pytest.raises((ConvergenceError, StructureError)):
        shoot(energy_problem, free, sol, options=NewtonOptions(max_iter=8))


def test_bad_input(energy_problem, energy_collocation):
    sol = energy_collocation[41]
    st = read_structure(sol)
    with pytest.raises(StructureError, match="objective"):
        shoot(Problem.paper("time"), st, sol)
    with pytest.raises(ValueError, match="tf"):
        shoot(energy_problem.with_(tf=0.6), st, sol)
    with pytest.raises(ValueError, match="nodes"):
        shoot(energy_problem, st, sol, nodes=2)
