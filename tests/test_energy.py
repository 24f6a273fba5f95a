"""Tests of r3lib.energy: the indirect method for the minimum-energy (J2) and minimum-power (J3) motions."""
from __future__ import annotations

import numpy as np
import pytest

from r3lib.collocation import refine, solve_collocation
from r3lib.energy import (
    SaturatedArc,
    SaturationStructure,
    ShootingOptions,
    read_saturation_structure,
    shoot,
)
from r3lib.errors import ConvergenceError, StructureError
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
    return shoot(energy_problem, read_saturation_structure(sol), sol)


def test_structure_of_the_minimum_energy_motion(energy_collocation):
    """u1 starts on its lower bound and ends on its upper bound; u2, u3 stay inside (sec. 4)."""
    st = read_saturation_structure(energy_collocation[81])
    assert [(a.joint, a.side) for a in st.arcs] == [(0, -1), (0, 1)]
    assert st.arcs[0].start == 0.0 and st.arcs[1].end == TF
    assert [e[3] for e in st.events()] == ["exit", "entry"]
    assert st.laws() == [("bang-", "stationary", "stationary"), ("stationary",) * 3, ("bang+", "stationary", "stationary")]


def test_shooting_converges_and_verifies(energy_shooting):
    v = energy_shooting.verification
    assert energy_shooting.residual_history[-1] < 1e-10
    assert v["terminal_residual"] < 1e-10
    assert v["hamiltonian_max_deviation"] < 1e-8  # H is constant along an autonomous problem
    assert v["saturated_sign_violation"] <= 1e-9 and v["stationary_bound_violation"] <= 1e-9
    assert v["velocity_bound_ratio"] < 1.0  # the velocity bounds are inactive (sec. 4)
    assert np.all(np.abs(energy_shooting.u) <= 7.5 + 1e-9)


def test_controls_are_continuous_at_the_junctions(energy_shooting):
    """H is strictly convex in u, so the saturated control joins the stationary one continuously."""
    t, u = energy_shooting.t, energy_shooting.u
    for ts in energy_shooting.switching_times:
        k = np.flatnonzero(np.isclose(t, ts, atol=1e-12))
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
    other = shoot(energy_problem, read_saturation_structure(sol), sol, ShootingOptions(nodes=5))
    assert abs(other.objective - energy_shooting.objective) < 1e-9
    assert np.allclose(other.switching_times, energy_shooting.switching_times, atol=1e-9)


def test_switching_times_near_the_collocation_estimates(energy_collocation, energy_shooting):
    sol = energy_collocation[161]
    estimated = [e[0] for e in read_saturation_structure(sol).events()]
    h = sol.t[1] - sol.t[0]
    assert np.allclose(estimated, energy_shooting.switching_times, atol=h)


def test_power_starts_saturated_on_all_joints():
    """The paper: for J3 |u_i| = u_max near t = 0 because qd(0) = 0 (sec. 3.1)."""
    sol = refine(Problem.paper("power", tf=TF), (13, 41))[-1]
    st = read_saturation_structure(sol)
    starting = {a.joint for a in st.arcs if a.start == 0.0}
    assert starting == {0, 1, 2}


def test_active_velocity_bound_is_refused():
    """Close to the minimum time the minimum-energy motion reaches qd1's bound: not handled here."""
    prev = refine(Problem.paper("energy", tf=0.53), (13, 41))[-1]
    sol = solve_collocation(Problem.paper("energy", tf=0.505), 41, guess=prev)
    with pytest.raises(StructureError, match="velocity bound of joint 1"):
        read_saturation_structure(sol)


def test_incomplete_structure_raises_convergence_error(energy_problem, energy_collocation):
    """Without the saturated arcs of u1 the BVP has no solution with |u1| <= 7.5."""
    sol = energy_collocation[41]
    with pytest.raises((ConvergenceError, StructureError)):
        shoot(energy_problem, SaturationStructure(TF, ()), sol, ShootingOptions(max_iter=8))


def test_bad_input(energy_problem, energy_collocation):
    sol = energy_collocation[41]
    st = read_saturation_structure(sol)
    with pytest.raises(ValueError, match="energy and power"):
        shoot(Problem.paper("time"), st, sol)
    with pytest.raises(ValueError, match="tf"):
        shoot(energy_problem.with_(tf=0.6), st, sol)
    with pytest.raises(ValueError):
        ShootingOptions(nodes=0)
    with pytest.raises(ValueError):
        ShootingOptions(tol=-1.0)
    with pytest.raises(ValueError, match="rtol"):
        read_saturation_structure(sol, rtol=2.0)


def test_structure_events_and_laws_without_solving():
    st = SaturationStructure(1.0, (SaturatedArc(2, 1, 0.0, 0.2), SaturatedArc(0, -1, 0.5, 1.0)))
    assert st.events() == [(0.2, 2, 1, "exit"), (0.5, 0, -1, "entry")]
    assert st.laws() == [
        ("stationary", "stationary", "bang+"),
        ("stationary", "stationary", "stationary"),
        ("bang-", "stationary", "stationary"),
    ]
    assert st.laws([0.3, 0.7])[1] == ("stationary",) * 3
    assert st.describe()[0] == {"kind": "control-bound", "joint": 3, "side": 1, "start": 0.0, "end": 0.2}
