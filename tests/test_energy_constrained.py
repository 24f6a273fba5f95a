"""Minimum-energy motions close to the minimum time: velocity bounds active next to arcs of
smooth (stationary) controls, by the hybrid method (issue 5; junctions of a regular Hamiltonian)."""
import numpy as np
import pytest

from r3lib import paper
from r3lib.collocation import solve_collocation
from r3lib.errors import StructureError
from r3lib.problem import Problem
from r3lib.indirect import VERIFICATION_TOLERANCES, Arc, Structure, make_layout
from r3lib.studies.tradeoff import tradeoff_shooting

TMIN = paper.TABLE1_SHOOTING["tf"]
FACTORS = (1.005, 1.05)  # tf / t_min: qd1 and qd2 on their bounds; no bound active


@pytest.fixture(scope="module")
def points():
    return tradeoff_shooting([f * TMIN for f in FACTORS])


@pytest.fixture(scope="module")
def near(points):
    """The motion at 1.005 t_min."""
    return points[0]


def free_neighbours(point) -> list[tuple[str, str]]:
    """(before, after) kinds at every entry into and exit from a velocity bound."""
    return [(e.before.kind, e.after.kind) for e in point.result.shooting.structure.events
            if e.kind in ("entry", "exit")]


def test_velocity_bounds_next_to_free_arcs_converge_and_verify(near):
    assert near.active_velocity_bounds == (1, 2)
    pairs = free_neighbours(near)
    assert ("free", "velocity-bound") in pairs and ("velocity-bound", "free") in pairs
    v = near.verification
    assert v["passed"]
    assert v["terminal_error"] <= 1e-10 and v["bound_violation"] <= 1e-9
    assert v["eta_min"] >= -1e-10 and v["nu_min"] > 0


def test_hamiltonian_constant_and_free_controls_stationary(near):
    """H constant (not -1: tf is prescribed), dH/du = 0 on the free controls (eq. 26)."""
    v = near.verification
    traj = near.result.shooting.trajectory
    assert abs(np.mean(traj.H) + 1) > 1  # not the minimum-time normalization
    assert np.max(np.abs(traj.H - np.mean(traj.H))) <= 1e-8 * abs(np.mean(traj.H))
    assert v["hamiltonian_relative_deviation"] <= VERIFICATION_TOLERANCES["hamiltonian_relative_deviation"]
    assert v["stationarity"] <= 1e-8


def test_controls_continuous_at_every_junction(near):
    """Only u_j of the joint at a junction is imposed continuous; the others follow (regular H)."""
    assert near.verification["control_jump"] <= 1e-8
    traj = near.result.shooting.trajectory
    k = np.flatnonzero(np.diff(traj.interval) != 0)
    assert len(k) == near.result.shooting.structure.ns
    assert np.max(np.abs(traj.u[k + 1] - traj.u[k])) <= 1e-8 * 7.5


def test_direct_adjoining_costate_continuous_at_entries(near):
    """BDD: lambda_{3+i} jumps by -2 nu qd_i at an entry; the direct-adjoining costate
    lambda~ = lambda + eta grad S does not (nu = eta(t_e+): its jump parameter is zero)."""
    s = near.result.shooting
    traj = s.trajectory
    assert s.verification["nu_minus_eta_entry"] <= 1e-10
    entries = [(n, e) for n, e in enumerate(s.structure.events) if e.kind == "entry"]
    assert entries
    for n, e in entries:
        k = np.flatnonzero(traj.interval == n)[-1]  # last point before the entry, k + 1 after it
        j = e.joint - 1
        bdd_jump = traj.y[k + 1, 9 + j] - traj.y[k, 9 + j]
        tilde = traj.y[:, 9 + j] + 2 * traj.eta[:, j] * traj.y[:, 3 + j]
        assert abs(bdd_jump) > 0.1
        assert abs(tilde[k + 1] - tilde[k]) <= 1e-9 * abs(bdd_jump)


def test_peak_velocities_and_energy_along_the_tradeoff(points):
    near, slow = points
    assert near.tf < slow.tf
    assert near.energy > slow.energy  # faster costs more energy
    assert near.peak_velocity[0] == pytest.approx(3.0, abs=1e-9)
    assert near.peak_velocity[1] == pytest.approx(1.5, abs=1e-9)
    assert slow.active_velocity_bounds == () and max(slow.peak_velocity[0] / 3.0, slow.peak_velocity[1] / 1.5) < 1
    assert all(p.verification["passed"] for p in points)
    d = near.as_dict()
    assert d["active_velocity_bounds"] == [1, 2] and d["verification"]["passed"] is True


def test_shooting_is_the_limit_of_collocation(near):
    """Finer collocation moves J2 toward the shooting value."""
    fine = solve_collocation(near.result.problem, 161, guess=near.result.collocation[-1])
    gap_81 = abs(near.collocation_energy - near.energy)
    gap_161 = abs(fine.objective - near.energy)
    assert gap_161 < 0.5 * gap_81
    assert gap_81 < 1e-2 * near.energy


def test_another_maneuver_and_load():
    """Another maneuver with 8 kg: at tf = 0.5664 s (about 1.01 times its minimum time, 0.56075 s)
    qd1 and qd2 are on their bounds next to free arcs."""
    problem = Problem((0.2, -1.0, 0.4), (-0.9, -1.6, -0.6), objective="energy", tf=1.0, load=8.0)
    (point,) = tradeoff_shooting([0.5664], problem)
    assert point.active_velocity_bounds == (1, 2)
    assert ("free", "velocity-bound") in free_neighbours(point)
    v = point.verification
    assert v["passed"] and v["control_jump"] <= 1e-8 and v["nu_minus_eta_entry"] <= 1e-10
    assert abs(point.collocation_energy - point.energy) < 1e-3 * point.energy


def test_minimum_time_still_refuses_free_arcs_next_to_velocity_bounds(near):
    """Joint 2 of the energy structure (free, velocity bound, free) in a minimum-time structure."""
    structure = near.result.shooting.structure
    arcs = [a for a in structure.arcs if a.joint == 2]
    arcs += [Arc("control-bound", j, 0.0, structure.tf, 1) for j in (1, 3)]
    with pytest.raises(StructureError, match="joins a free arc: in a minimum-time structure"):
        make_layout(Problem.paper(), Structure(tuple(arcs), structure.tf))


def test_tradeoff_input_checks():
    with pytest.raises(ValueError, match="energy"):
        tradeoff_shooting([0.5], Problem.paper())
    with pytest.raises(ValueError, match="positive"):
        tradeoff_shooting([0.5, -1.0])
    with pytest.raises(ValueError, match="repeat"):
        tradeoff_shooting([0.5, 0.5])
    with pytest.raises(ValueError, match="at least one grid"):
        tradeoff_shooting([0.5], grids=())
    with pytest.raises(ValueError, match="structure tolerances"):
        tradeoff_shooting([0.5], tolerances=())
