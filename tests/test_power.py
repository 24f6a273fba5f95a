"""Tests of r3lib.power: the structure-free (clip-law) indirect method for J2 and J3."""
from __future__ import annotations

import numpy as np
import pytest

from r3lib import power
from r3lib.collocation import refine, solve_collocation
from r3lib.energy import ShootingOptions, read_saturation_structure, shoot
from r3lib.errors import StructureError
from r3lib.problem import Problem

TF = 0.53


ENERGY = Problem.paper("energy", tf=TF)


@pytest.fixture(scope="module")
def energy_problem() -> Problem:
    return ENERGY


@pytest.fixture(scope="module")
def energy_guess():
    """The 41-point collocation solution of J2 (warm-started on 13 and 21 points)."""
    return refine(ENERGY, (13, 21, 41))[-1]


@pytest.fixture(scope="module")
def clip_energy(energy_problem, energy_guess):
    """J2 by the clip law on 10 equidistant nodes, no structure given."""
    return power.shoot_clip_law(energy_problem, energy_guess, ShootingOptions(nodes=10, tol=1e-9))


def test_clip_law_matches_the_structured_shooting_for_energy(energy_problem, energy_guess, clip_energy):
    """Without a structure, the clip law finds the same J2 and junctions as r3lib.energy.shoot."""
    structured = shoot(energy_problem, read_saturation_structure(energy_guess), energy_guess)
    assert abs(clip_energy.objective - structured.objective) < 1e-8
    entries = [(j.joint, j.side, j.kind) for j in clip_energy.junctions]
    assert entries == [(0, -1, "exit"), (0, 1, "entry")]
    times = [j.t for j in clip_energy.junctions]
    assert np.allclose(times, structured.switching_times, atol=1e-8)


def test_clip_law_solution_satisfies_the_minimum_principle(clip_energy):
    v = clip_energy.verification
    assert v["terminal_residual"] < 1e-9 and v["initial_residual"] == 0.0
    assert v["hamiltonian_max_deviation"] < 1e-7
    assert v["stationarity_max"] < 1e-9
    assert v["saturated_sign_violation"] <= 1e-12
    assert v["velocity_bound_ratio"] < 1.0 and v["angle_bound_ratio"] < 1.0


def test_controls_are_continuous_at_the_located_junctions(clip_energy):
    """|u_1| reaches 7.5 V exactly at the located junction, from both sides (strictly convex H)."""
    funs = power.clip_law_functions(clip_energy.problem)
    for j in clip_energy.junctions:
        for dt in (-1e-9, 1e-9):
            y = power._state_at(clip_energy, j.t + dt)
            u = float(funs.controls(y, clip_energy.weight)[j.joint])
            assert abs(abs(u) - 7.5) < 1e-6


def test_scipy_recheck_agrees(clip_energy):
    """DOP853 from the node values closes the segments and reproduces J2."""
    chk = power.recheck_with_scipy(clip_energy)
    assert chk["continuity_defect"] < 1e-8
    assert chk["terminal_error"] < 1e-8
    assert abs(chk["energy"] - clip_energy.objective) < 1e-8


def test_verification_rejects_a_non_extremal():
    checks = {"stationarity_max": 1e-3, "saturated_sign_violation": 0.0, "stationary_bound_violation": 0.0,
              "terminal_residual": 0.0, "initial_residual": 0.0, "velocity_bound_ratio": 0.5}
    with pytest.raises(StructureError, match="stationarity"):
        power.verify_clip_solution(checks)
    checks.update(stationarity_max=0.0, velocity_bound_ratio=1.0)
    with pytest.raises(StructureError, match="state constraint"):
        power.verify_clip_solution(checks)


def test_bad_input_raises_value_error(energy_problem, energy_guess):
    with pytest.raises(ValueError, match="energy or power"):
        power.shoot_clip_law(Problem.paper("time"), energy_guess)
    with pytest.raises(ValueError, match="increase"):
        power.shoot_clip_law(energy_problem, energy_guess, nodes=[0.0, 0.3, 0.2, TF])
    with pytest.raises(ValueError, match="weight"):
        power.shoot_clip_law(energy_problem, energy_guess, weight=1.5)
    with pytest.raises(ValueError, match="fine_from"):
        power.node_times(TF, 5, fine_from=TF, fine_nodes=3)


def test_homotopy_weight_moves_the_optimum(energy_problem, clip_energy):
    """A small step towards J3 lowers J3 and raises J2 (the weighted objective trades one for the other)."""
    p = energy_problem.with_(objective="power")
    step = power.shoot_clip_law(p, clip_energy, clip_energy.options, nodes=clip_energy.nodes, weight=0.1)
    assert step.integrals["power"] < clip_energy.integrals["power"]
    assert step.integrals["energy"] > clip_energy.integrals["energy"]
    assert step.verification["stationarity_max"] < 1e-9


def test_observed_order_and_richardson_on_a_known_sequence():
    """J_k = J* + C h_k^p on doubled grids gives back p and J* exactly."""
    h = 0.1 / 2.0 ** np.arange(4)
    values = 35.0 + 3.0 * h**2.5
    assert np.allclose(power.observed_orders(values), 2.5, atol=1e-9)
    assert power.richardson(values, 2.5) == pytest.approx(35.0, abs=1e-12)
    with pytest.raises(ValueError):
        power.observed_orders([1.0, 2.0])


@pytest.fixture(scope="module")
def power_collocation():
    """J3 by collocation on 81 to 1281 points (doubling from 161 on)."""
    grids = (7, 13, 21, 47, 81, 161, 321, 641, 1281)
    return {s.stats.grid: s for s in refine(Problem.paper("power", tf=TF), grids)}


def test_power_collocation_converges_below_the_paper_value(power_collocation):
    """J3 falls with the grid at an order between 2 and 4 and ends below the paper's 35.911668."""
    values = [power_collocation[n].objective for n in (161, 321, 641, 1281)]
    assert np.all(np.diff(values) < 0)
    assert all(2.0 < p < 4.0 for p in power.observed_orders(values))
    assert power.richardson(values, power.observed_orders(values)[-1]) < 35.911668 - 2e-3


def test_velocity_zero_crossings_of_the_minimum_power_motion(power_collocation):
    """qd2 crosses zero inside a saturated arc of u2; qd3 crosses zero near tf with small W3."""
    rows = power.velocity_zero_crossings(power_collocation[1281])
    joint2 = [r for r in rows if r["joint"] == 2]
    joint3 = [r for r in rows if r["joint"] == 3]
    assert len(joint2) == 1 and joint2[0]["max |u|"] == pytest.approx(7.5) and joint2[0]["t"] < 0.1
    assert len(joint3) >= 2 and all(0.47 < r["t"] < TF and r["max |W|"] < 1e-2 for r in joint3)



def test_second_zero_of_qd3_is_a_singular_point_of_the_canonical_equations(power_collocation):
    """At the second zero of qd3 (u3 ~ 5 V, stationary) the linearized canonical equations have
    a residue with exponents +-k, k ~ 4.4, and ten near-zero ones, on 1281 points and on a grid
    refined near tf alike; at the first zero u3 is saturated and the analysis refuses."""
    sol = power_collocation[1281]
    first, second = [r for r in power.velocity_zero_crossings(sol) if r["joint"] == 3][:2]
    refined = solve_collocation(sol.problem, power.node_times(TF, 400, 0.46, 2000) / TF, guess=sol)
    for s in (sol, refined):
        rows = [r for r in power.singular_point_exponents(s, second["t"], 2) if r["offset"] in (1e-3, 2e-3)]
        for r in rows:
            low, high = r["exponents"]
            assert 4.0 < high < 4.8 and low == pytest.approx(-high, rel=1e-3) and r["rest"] < 1e-2
    with pytest.raises(ValueError, match="saturated arc"):
        power.singular_point_exponents(sol, first["t"], 2)
