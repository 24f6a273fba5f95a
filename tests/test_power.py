"""The structure-free clip law on the BVP core (r3lib.indirect.clip_law) and the J3 study (r3lib.studies.power)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from r3lib import paper
from r3lib.collocation import refine, solve_collocation
from r3lib.indirect import NewtonOptions, junctions, node_times, read_structure, shoot, shoot_clipped
from r3lib.indirect.clip_law import CLIP_LAW, state_at
from r3lib.indirect.conditions import arc_functions
from r3lib.indirect.verification import failed_checks, verify
from r3lib.problem import Problem
from r3lib.studies import power

TF = 0.53


ENERGY = Problem.paper("energy", tf=TF)


@pytest.fixture(scope="module")
def energy_guess():
    """The 41-point collocation solution of J2 (warm-started on 13 and 21 points)."""
    return refine(ENERGY, (13, 21, 41))[-1]


@pytest.fixture(scope="module")
def clip_energy(energy_guess):
    """J2 by the clip law on 10 equidistant segments, no structure given."""
    return shoot_clipped(ENERGY, energy_guess, node_times(TF, 10), NewtonOptions(residual_tol=1e-9))


def test_clip_law_matches_the_structured_shooting_for_energy(energy_guess, clip_energy):
    """Without a structure, the clip law finds the same J2 and junctions as the structured BVP."""
    structured = shoot(ENERGY, read_structure(energy_guess), energy_guess)
    assert abs(clip_energy.objective - structured.objective) < 1e-8
    found = junctions(clip_energy)
    assert [(j.joint, j.side, j.kind) for j in found] == [(0, -1, "exit"), (0, 1, "entry")]
    assert np.allclose([j.t for j in found], structured.switching_times, atol=1e-8)


def test_clip_law_solution_satisfies_the_minimum_principle(clip_energy):
    v = clip_energy.verification
    assert clip_energy.certified and clip_energy.nodes == 11
    assert v["terminal_error"] < 1e-9
    assert v["hamiltonian_relative_deviation"] < 1e-8
    assert v["stationarity"] < 1e-9
    assert v["switching_sign_violation"] < 0.0  # the bound is the minimizer on the saturated parts
    assert v["bound_violation"] < 1e-12


def test_controls_are_continuous_at_the_located_junctions(clip_energy):
    """|u_1| reaches 7.5 V exactly at the located junction, from both sides (strictly convex H)."""
    controls = arc_functions(clip_energy.problem, CLIP_LAW).controls
    for j in junctions(clip_energy):
        for dt in (-1e-9, 1e-9):
            u = float(controls(state_at(clip_energy, j.t + dt))[0][j.joint])
            assert abs(abs(u) - 7.5) < 1e-6


def test_verification_rejects_a_non_extremal(clip_energy):
    """The same trajectory with dH/du_1 perturbed on the free part fails the stationarity check."""
    w_tilde = clip_energy.trajectory.W_tilde.copy()
    w_tilde[:, 0] += 1e-3
    traj = replace(clip_energy.trajectory, W_tilde=w_tilde)
    ver = verify(clip_energy.problem, clip_energy.layout, clip_energy.z, traj)
    assert not ver["passed"]
    assert any("stationarity" in m for m in failed_checks(clip_energy.problem, ver, traj))


def test_bad_input_raises_value_error(energy_guess):
    with pytest.raises(ValueError, match="energy or power"):
        shoot_clipped(Problem.paper("time"), energy_guess)
    with pytest.raises(ValueError, match="increase"):
        shoot_clipped(ENERGY, energy_guess, nodes=[0.0, 0.3, 0.2, TF])
    with pytest.raises(ValueError, match="tf"):
        shoot_clipped(ENERGY.with_(tf=0.6), energy_guess)
    with pytest.raises(ValueError, match="fine_from"):
        node_times(TF, 5, fine_from=TF, fine_nodes=3)
    with pytest.raises(ValueError, match="weight"):
        power.homotopy_problem(ENERGY.with_(objective="power"), 1.5)
    with pytest.raises(ValueError, match="homotopy"):
        power.homotopy(ENERGY, energy_guess)


def test_homotopy_weight_moves_the_optimum(clip_energy):
    """A small step towards J3 lowers J3 and raises J2 (the weighted objective trades one for the other)."""
    p = power.homotopy_problem(ENERGY.with_(objective="power"), 0.1)
    step = shoot_clipped(p, clip_energy.z, node_times(TF, 10), NewtonOptions(residual_tol=1e-9))
    assert step.integrals["power"] < clip_energy.integrals["power"]
    assert step.integrals["energy"] > clip_energy.integrals["energy"]
    assert step.certified and step.verification["stationarity"] < 1e-9


def test_homotopy_at_weight_zero_is_the_energy_problem(clip_energy):
    """(1 - a) J2 + a J3 with a = 0 has the same optimum as J2 itself."""
    p = power.homotopy_problem(ENERGY.with_(objective="power"), 0.0)
    same = shoot_clipped(p, clip_energy.z, node_times(TF, 10), NewtonOptions(residual_tol=1e-9))
    assert abs(same.integrals["energy"] - clip_energy.objective) < 1e-9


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
    limit = power.richardson(values, power.observed_orders(values)[-1])
    assert 0.0 < values[-1] - limit < abs(values[-2] - values[-1])  # the correction is below the last step
    assert 2.5e-3 < paper.TABLE3["minimum power"][2] - limit < 3.1e-3  # the paper's value is 2.8e-3 high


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
    refined = solve_collocation(sol.problem, node_times(TF, 400, 0.46, 2000) / TF, guess=sol)
    for s in (sol, refined):
        rows = [r for r in power.singular_point_exponents(s, second["t"], 2) if r["offset"] in (1e-3, 2e-3)]
        for r in rows:
            low, high = r["exponents"]
            assert 4.0 < high < 4.8 and low == pytest.approx(-high, rel=1e-3) and r["rest"] < 1e-2
    with pytest.raises(ValueError, match="saturated arc"):
        power.singular_point_exponents(sol, first["t"], 2)
