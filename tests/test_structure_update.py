"""Structure updates from a rejected shooting solution (r3lib.indirect.structure_update, issue 12)."""
import dataclasses

import numpy as np
import pytest

from r3lib.errors import StructureError
from r3lib.hybrid import hybrid, solve
from r3lib.indirect import Tolerances, read_structure, shoot
from r3lib.indirect.structure_update import KEPT_ARCS, arc_kinds, trajectory_sample, verified
from r3lib.problem import Problem

# benchmarks/maneuvers.py --seed 1, maneuver 54: every structure read off the collocation converges
# to a solution that violates the necessary conditions, or does not converge (r3lib 0.2.3)
UPDATED = Problem(objective="time", q0=(0.795, 0.937, -0.571), qf=(1.85, 0.879, 1.92), load=2.96, umax=7.5)


@pytest.fixture(scope="module")
def paper_result():
    return hybrid(Problem.paper())


def test_minimum_time_sample_is_bang_bang_off_the_kept_arcs(paper_result):
    """For minimum time the sample's control is -u_max sign W~ wherever the joint is off its state
    constraints (eq. 22), and the structure read from it is the certified one."""
    sh = paper_result.shooting
    sample = trajectory_sample(sh)
    off = np.array([[sh.structure.arc_at(j + 1, t).kind not in KEPT_ARCS for j in range(3)] for t in sample.t])
    assert off.any() and (~off).any()
    w = sample.switching_functions()
    assert np.array_equal(sample.u[off], -sh.problem.umax * np.sign(w[off]))
    again = read_structure(sample, Tolerances())
    assert arc_kinds(again) == arc_kinds(sh.structure)
    assert np.allclose(again.switching_times, sh.switching_times, atol=2e-3)


def test_a_certified_trial_is_returned_as_it_is(paper_result):
    sh = paper_result.shooting
    assert verified(sh.problem, sh, sh.nodes) is sh


def test_a_wrong_structure_is_updated_to_the_certified_one(paper_result):
    """The paper's structure with joint 3's velocity-bound arc read as a bang arc converges, to a
    motion that is faster than the minimum time because it violates qd3's bound; read again from
    that solution, the structure is the certified one, with the paper's tf (Table 1)."""
    sh = paper_result.shooting
    arc = next(a for a in sh.structure.joint_arcs(3) if a.kind == "velocity-bound")
    before = next(a for a in sh.structure.joint_arcs(3) if a.end == arc.start)
    arcs = [dataclasses.replace(before, end=arc.end) if a is before else a for a in sh.structure.arcs if a is not arc]
    wrong = dataclasses.replace(sh.structure, arcs=tuple(arcs))
    trial = shoot(sh.problem, wrong, paper_result.collocation[-1], nodes=sh.nodes, check=False)
    assert not trial.certified and trial.tf < sh.tf - 1e-4
    assert trial.verification["bound_violation"] > 1e-3
    fixed = verified(sh.problem, trial, sh.nodes)
    assert fixed.certified and arc_kinds(fixed.structure) == arc_kinds(sh.structure)
    assert fixed.tf == pytest.approx(sh.tf, abs=1e-9)


def test_a_trial_whose_structure_reads_the_same_is_refused_with_its_checks(paper_result):
    """Where the structure read again has the same arcs, the update stops: StructureError naming
    the failed checks."""
    sh = paper_result.shooting
    bad = dataclasses.replace(sh, verification={**sh.verification, "passed": False, "terminal_error": 1.0})
    with pytest.raises(StructureError, match="violates the necessary conditions.*terminal_error"):
        verified(sh.problem, bad, sh.nodes)


def test_a_maneuver_certified_only_after_a_structure_update():
    """Benchmark maneuver 54 (seed 1): uncertified at r3lib 0.2.3; certified once the structure is
    read again from the rejected shooting solution.  Its tf agrees with the finest collocation."""
    outcome = solve(UPDATED)
    assert outcome.certified, outcome.reason
    assert outcome.tf == pytest.approx(outcome.finest.tf, rel=1e-4)
    ver = outcome.result.shooting.verification
    assert ver["passed"] and ver["hamiltonian_relative_deviation"] < 1e-8
