"""Structure updates from a rejected shooting solution (r3lib.indirect.structure_update, issue 12)."""
import dataclasses

import numpy as np
import pytest

from r3lib.errors import ConvergenceError, StructureError
from r3lib.hybrid import hybrid, solve
from r3lib.indirect import Tolerances, read_structure, shoot
from r3lib.indirect.solution import last_iterate
from r3lib.indirect.structure_update import (KEPT_ARCS, LAST_ITERATE_RESIDUAL, arc_kinds, shoot_and_update,
                                             trajectory_sample, verified)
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
    wrong = _without_velocity_arc(sh.structure, 3)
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


def _without_velocity_arc(structure, joint):
    """``structure`` with joint's first velocity-bound arc left out (the bang arc before it extended)."""
    arc = next(a for a in structure.joint_arcs(joint) if a.kind == "velocity-bound")
    before = next(a for a in structure.joint_arcs(joint) if a.end == arc.start)
    return dataclasses.replace(structure, arcs=tuple(dataclasses.replace(before, end=arc.end) if a is before else a
                                                     for a in structure.arcs if a is not arc))


def test_the_last_iterate_of_a_failed_newton_is_never_certified(paper_result):
    """Without joint 1's velocity-bound arc the paper's BVP does not converge; its last iterate is a
    trajectory marked as not converged.  Its residual is far above LAST_ITERATE_RESIDUAL, so
    shoot_and_update does not read it and raises Newton's error as it is."""
    sh = paper_result.shooting
    wrong = _without_velocity_arc(sh.structure, 1)
    with pytest.raises(ConvergenceError) as failed:
        shoot(sh.problem, wrong, paper_result.collocation[-1], nodes=sh.nodes, check=False)
    last = last_iterate(sh.problem, wrong, failed.value, sh.nodes)
    assert last is not None and not last.certified and last.verification["newton_converged"] is False
    assert failed.value.diagnostics["history"][-1].residual > LAST_ITERATE_RESIDUAL
    with pytest.raises(ConvergenceError, match=r"^damped Newton failed") as again:
        shoot_and_update(sh.problem, wrong, paper_result.collocation[-1], sh.nodes)
    assert "read again" not in str(again.value)


def test_no_last_iterate_without_one(paper_result):
    sh = paper_result.shooting
    assert last_iterate(sh.problem, sh.structure, ConvergenceError("no iterate"), sh.nodes) is None


# benchmarks/maneuvers.py --seed 1, maneuver 3: certified only from the last iterate of a Newton that
# did not converge (r3lib 0.2.4 left it uncertified)
FROM_LAST_ITERATE = Problem(objective="time", q0=(-0.913, -0.042, 1.925), qf=(1.92, 0.633, 0.165), load=4.15,
                            umax=6.0)


def test_a_maneuver_certified_from_the_last_iterate_of_a_failed_newton():
    outcome = solve(FROM_LAST_ITERATE, regularize=False)
    assert outcome.certified, outcome.reason
    assert outcome.tf == pytest.approx(outcome.finest.tf, rel=1e-3)


def test_a_rejected_solution_with_two_coinciding_junctions_is_a_structure_error_not_an_internal_one():
    """Chapter 7's sweep, a maneuver certified at r3lib 0.2.2 and lost at 0.2.4: a cruise hypothesis
    converged to a rejected solution whose interval lengths put two junctions at the same time, and
    building its structure raised ValueError ('internal error'), which changed the mesh refinement.
    Now that is a StructureError, and where the maneuver is certified it has its 0.2.2 tf.

    Whether it is certified depends on rounding: the same code certified it on the machine of
    r3lib 0.2.6 (where the collapsed interval occurs) and leaves it uncertified on an AMD EPYC,
    where no attempt meets a collapsed interval; so the tf is asserted only where it is certified."""
    outcome = solve(Problem(objective="time", q0=(-2.8654, -0.8341, -0.2627), qf=(0.0965, -0.7252, 0.8893),
                            load=11.23), regularize=False)
    assert not any("internal error" in a for a in outcome.attempts), outcome.reason
    if outcome.certified:
        assert outcome.tf == pytest.approx(1.112788078495148, abs=1e-9)


def _fake_trial(excess_at: float, switch: float = 0.5):
    """A rejected trial whose qd2 exceeds its bound (1.5 rad/s) by up to 0.4 % around ``excess_at``,
    on joint 2's bang arcs that switch at ``switch``."""
    from types import SimpleNamespace

    from r3lib.indirect.structure import Arc, Structure

    tf = 1.0
    arcs = [Arc("control-bound", 1, 0, tf, 1), Arc("control-bound", 3, 0, tf, -1),
            Arc("control-bound", 2, 0, switch, 1), Arc("control-bound", 2, switch, tf, -1)]
    t = np.linspace(0, tf, 2001)
    y = np.zeros((len(t), 14))
    y[:, 4] = 1.5 * np.maximum(1 + 0.004 - 40 * np.abs(t - excess_at), 0.0)
    u = np.full((len(t), 3), 7.0)
    problem = Problem(objective="time")
    return SimpleNamespace(problem=problem, trajectory=SimpleNamespace(t=t, y=y, u=u), structure=Structure(tuple(arcs), tf))


def test_with_touch_adds_a_touch_point_or_a_short_arc_across_a_switch():
    from r3lib.indirect.structure_update import with_touch

    inside = with_touch(_fake_trial(0.3))
    assert [(s.joint, s.side, s.kind) for s in inside.touches] == [(2, 1, "velocity")]
    assert abs(inside.touches[0].time - 0.3) < 1e-3
    across = with_touch(_fake_trial(0.5))
    arc = next(a for a in across.joint_arcs(2) if a.kind == "velocity-bound")
    assert abs(arc.start - (0.5 - 1e-4)) < 2e-6 and abs(arc.end - (0.5 + 1e-4)) < 2e-6 and not across.touches
    far = _fake_trial(0.3)
    far.trajectory.y[:, 4] *= 1.05  # 5 % beyond the bound: no touch point
    assert with_touch(far) is None


def _singular_trial(slope_after: float, singular_switching: float = 1e-3):
    """A rejected trial with joint 1 singular on [0.2, 0.7] and joint 2 switching at 0.4, where
    dW~_1/dt goes from 0 to ``slope_after`` at that switch (W~_1 drifts off zero after it)."""
    from types import SimpleNamespace

    from r3lib.indirect.structure import Arc, Structure

    tf = 1.0
    arcs = [Arc("control-bound", 1, 0, 0.2, 1), Arc("singular", 1, 0.2, 0.7, 0), Arc("control-bound", 1, 0.7, tf, -1),
            Arc("control-bound", 2, 0, 0.4, 1), Arc("control-bound", 2, 0.4, tf, -1), Arc("control-bound", 3, 0, tf, 1)]
    structure = Structure(tuple(arcs), tf)
    t = np.linspace(0, tf, 2001)
    events = np.array([e.time for e in structure.events])
    w = np.zeros((len(t), 3))
    w[:, 0] = np.where((t > 0.4) & (t < 0.7), slope_after * (t - 0.4), 0.0) + np.where(t < 0.2, 0.2 - t, 0.0)
    trajectory = SimpleNamespace(t=t, W_tilde=w, interval=np.searchsorted(events, t, side="right"))
    return SimpleNamespace(problem=Problem(objective="time"), trajectory=trajectory, structure=structure,
                           verification={"singular_switching": singular_switching})


@pytest.mark.parametrize("slope, side", [(0.05, 1), (-0.05, -1)])
def test_with_split_singular_puts_a_bang_arc_across_a_junction_where_dW_dt_jumps(slope, side):
    from r3lib.indirect.structure_update import SPLIT_HALF_WIDTH, with_split_singular

    split = with_split_singular(_singular_trial(slope))
    kinds = [(a.kind, a.side) for a in split.joint_arcs(1)]
    assert kinds == [("control-bound", 1), ("singular", 0), ("control-bound", side), ("singular", 0),
                     ("control-bound", -1)]
    bang = split.joint_arcs(1)[2]
    assert bang.start == pytest.approx(0.4 - SPLIT_HALF_WIDTH) and bang.end == pytest.approx(0.4 + SPLIT_HALF_WIDTH)
    assert split.joint_arcs(2) == _singular_trial(slope).structure.joint_arcs(2)


def test_with_split_singular_leaves_a_structure_whose_singular_arcs_verify_or_whose_slope_is_continuous():
    from r3lib.indirect.structure_update import with_split_singular

    assert with_split_singular(_singular_trial(0.05, singular_switching=1e-10)) is None  # W~_1 = 0 verified
    assert with_split_singular(_singular_trial(1e-9)) is None  # no jump of dW~_1/dt beyond the noise


@pytest.mark.parametrize("length, merged", [(1e-4, True), (1e-2, False)])
def test_without_slivers_merges_a_sliver_next_to_a_kept_arc_into_its_bang_neighbour(length, merged):
    from r3lib.indirect.structure import Arc, Structure
    from r3lib.indirect.structure_update import without_slivers

    tf, exit_, entry = 1.0, 0.6, 0.4
    arcs = (Arc("control-bound", 1, 0, 0.2, 1), Arc("singular", 1, 0.2, exit_, 0),
            Arc("control-bound", 1, exit_, exit_ + length, -1), Arc("control-bound", 1, exit_ + length, tf, 1),
            Arc("control-bound", 2, 0, entry - length, -1), Arc("control-bound", 2, entry - length, entry, 1),
            Arc("velocity-bound", 2, entry, 0.7, 1), Arc("control-bound", 2, 0.7, tf, -1),
            Arc("control-bound", 3, 0, tf, 1))
    out = without_slivers(Structure(arcs, tf))
    if not merged:
        assert out.arcs == Structure(arcs, tf).arcs
        return
    assert [(a.kind, a.side, a.start, a.end) for a in out.joint_arcs(1)] == \
        [("control-bound", 1, 0, 0.2), ("singular", 0, 0.2, exit_), ("control-bound", 1, exit_, tf)]
    assert [(a.kind, a.side, a.start, a.end) for a in out.joint_arcs(2)] == \
        [("control-bound", -1, 0, entry), ("velocity-bound", 1, entry, 0.7), ("control-bound", -1, 0.7, tf)]


def _cruise_trial(wrong_after: float):
    """A rejected trial: joints 1 and 3 ride their velocity bounds on [0.2, 0.7], joint 2 cruises
    there between u2 = +u_max and u2 = -u_max arcs; W~_2 has the right sign on both (W~ side < 0)
    except on [0.7, 0.7 + wrong_after], where it leaves zero on the wrong side."""
    from types import SimpleNamespace

    from r3lib.indirect.structure import Arc, Structure

    tf = 1.0
    arcs = [Arc("control-bound", 1, 0, 0.2, 1), Arc("velocity-bound", 1, 0.2, 0.7, 1), Arc("control-bound", 1, 0.7, tf, -1),
            Arc("control-bound", 3, 0, 0.2, 1), Arc("velocity-bound", 3, 0.2, 0.7, 1), Arc("control-bound", 3, 0.7, tf, -1),
            Arc("control-bound", 2, 0, 0.2, 1), Arc("cruise", 2, 0.2, 0.7, 0), Arc("control-bound", 2, 0.7, tf, -1)]
    t = np.linspace(0, tf, 2001)
    w = np.zeros((len(t), 3))
    w[:, 1] = np.where(t < 0.2, -(0.2 - t), 0.0) + np.where(t > 0.7, (t - 0.7) * (t - 0.7 - wrong_after), 0.0)
    return SimpleNamespace(trajectory=SimpleNamespace(t=t, W_tilde=w), structure=Structure(tuple(arcs), tf))


def test_with_cruise_edges_puts_a_short_arc_of_the_other_side_where_W_leaves_zero_on_the_wrong_side():
    from r3lib.indirect.structure_update import with_cruise_edges

    edged = with_cruise_edges(_cruise_trial(0.01))
    assert [(a.kind, a.side) for a in edged.joint_arcs(2)] == [("control-bound", 1), ("cruise", 0), ("control-bound", 1),
                                                               ("control-bound", -1)]
    short = edged.joint_arcs(2)[2]
    assert short.start == 0.7 and short.end == pytest.approx(0.71, abs=1e-3)
    assert with_cruise_edges(_cruise_trial(0.0)) is None  # the right sign from the cruise's end on
