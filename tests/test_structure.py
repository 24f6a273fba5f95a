"""Tests of the switching structure reader (paper sec. 3.4, Table 2, Fig. 4)."""
import types

import numpy as np
import pytest

from r3lib import paper
from r3lib.collocation import refine
from r3lib.errors import StructureError
from r3lib.plots.shooting import figure4
from r3lib.problem import Problem
from r3lib.indirect import Arc, Structure, Tolerances, read_structure


@pytest.fixture(scope="module")
def paper_collocation():
    return refine(Problem.paper())[-1]


@pytest.fixture(scope="module")
def paper_structure(paper_collocation):
    return read_structure(paper_collocation)


def test_paper_structure_has_eight_switching_points(paper_structure):
    s = paper_structure
    assert s.ns == 8
    kinds = [(e.kind, e.joint) for e in s.events]
    assert sorted(k for k, _ in kinds) == ["entry"] * 3 + ["exit"] * 3 + ["switch"] * 2
    velocity = {a.joint: a.side for a in s.arcs if a.kind == "velocity-bound"}
    assert velocity == {1: 1, 2: -1, 3: 1}  # qd1 = +3, qd2 = -1.5, qd3 = +5.2


def test_grid_estimates_near_table2(paper_structure, paper_collocation):
    """Table 2's estimated row are grid times of the 81-point solution: ours lie within one grid interval."""
    h = paper_collocation.t[1] - paper_collocation.t[0]
    ours = np.array(paper_structure.grid_times)
    gap = np.abs(ours - np.array(paper.TABLE2_ESTIMATED))
    assert np.all(gap <= h)
    assert np.sum(gap < 5e-4) >= 7  # all but one agree to the printed digits


def test_refined_estimates_are_closer_to_the_final_points(paper_structure):
    final = np.array(paper.TABLE2_FINAL)
    grid_gap = np.abs(np.array(paper_structure.grid_times) - final)
    refined_gap = np.abs(np.array(paper_structure.switching_times) - final)
    assert np.max(refined_gap) < np.max(grid_gap)
    assert np.max(refined_gap) < 3e-3


def test_controls_on_constrained_arcs_are_not_used(paper_structure):
    """The collocation controls oscillate on the velocity arcs (Remark 4); the reader still finds one arc each."""
    for j in (1, 2, 3):
        assert sum(a.kind == "velocity-bound" for a in paper_structure.joint_arcs(j)) == 1


def test_interval_laws(paper_structure):
    laws = paper_structure.interval_laws()
    assert len(laws) == 9
    assert laws[0] == ("bang-", "bang-", "bang+")
    assert laws[3] == ("velocity+", "velocity-", "velocity+")


def test_figure4_draws_every_arc(paper_structure):
    fig = figure4(paper_structure)
    ax = fig.axes[0]
    bars = [c for c in ax.collections if (c.get_gid() or "").startswith("arc:")]
    assert len(bars) == len(paper_structure.arcs)


def test_figure4_overlay_numbers_the_switching_points(paper_structure):
    from r3lib.plots.shooting import figure4_overlay

    moved = paper_structure.with_times([t + 1e-3 for t in paper_structure.switching_times], paper_structure.tf)
    fig = figure4_overlay(paper_structure, moved)
    ax = fig.axes[0]
    bars = [c for c in ax.collections if (c.get_gid() or "").startswith("arc:")]
    assert len(bars) == 2 * len(paper_structure.arcs)
    numbers = {t.get_gid(): t for t in ax.texts if (t.get_gid() or "").startswith("point:")}
    assert sorted(numbers) == [f"point:{n}" for n in range(1, 9)]
    assert [numbers[f"point:{n}"].get_position()[0] for n in range(1, 9)] == pytest.approx(moved.switching_times)
    with pytest.raises(ValueError, match="the structures differ"):
        figure4_overlay(paper_structure, types.SimpleNamespace(ns=7))


# --------------------------------------------------------------------------
# Synthetic solutions for the refusals
# --------------------------------------------------------------------------

def synthetic(qd2=None, u2=None, n=41, tf=0.5):
    """A fake collocation solution: joint 2 as given, joints 1 and 3 with one clean switch."""
    t = np.linspace(0, tf, n)
    x = np.zeros((n, 7))
    u = np.zeros((n, 3))
    u[:, 0] = np.where(t < 0.2, -7.5, 7.5)
    u[:, 2] = np.where(t < 0.3, 7.5, -7.5)
    x[:, 3] = 2.0 * np.sin(np.pi * t / tf)
    x[:, 5] = 4.0 * np.sin(np.pi * t / tf)
    x[:, 4] = -1.0 * np.sin(np.pi * t / tf) if qd2 is None else qd2(t)
    u[:, 1] = np.where(t < tf / 2, -7.5, 7.5) if u2 is None else u2(t)
    problem = Problem.paper()
    return types.SimpleNamespace(problem=problem, t=t, x=x, u=u, tf=tf)


def test_synthetic_bang_bang_structure():
    s = read_structure(synthetic())
    assert s.ns == 3 and all(e.kind == "switch" for e in s.events)


def test_touch_point_is_read_as_an_event():
    """qd2 on its bound at one grid point of a minimum-time solution: a touch point, not an arc."""
    def qd2(t):
        v = -1.4 * np.sin(np.pi * t / 0.5)
        v[20] = -1.5
        return v
    sol = synthetic(qd2=qd2, u2=lambda t: np.where(t < 0.35, -7.5, 7.5))
    st = read_structure(sol)
    assert [(s.joint, s.side) for s in st.touches] == [(2, -1)]
    assert abs(st.touches[0].time - sol.t[20]) <= sol.t[21] - sol.t[20]
    assert "touch" in [e.kind for e in st.events] and not any(a.kind == "velocity-bound" for a in st.arcs)


def test_touch_point_where_the_control_switches_is_read_as_a_touch_switch():
    """qd2 on its bound at one grid point where u2 goes from -u_max to +u_max: one event, a
    touch-switch, at the touch point's time (the switch moved onto it)."""
    def qd2(t):
        v = -1.4 * np.sin(np.pi * t / 0.5)
        v[20] = -1.5
        return v
    st = read_structure(synthetic(qd2=qd2))
    (event,) = [e for e in st.events if e.joint == 2]
    assert (event.kind, event.side, event.before.side, event.after.side) == ("touch-switch", -1, -1, 1)
    assert event.time == st.touches[0].time and st.ns == 3


def test_cluster_of_switches_is_refused():
    def u2(t):
        return np.where((t > 0.2) & (t < 0.22), 7.5, np.where(t < 0.25, -7.5, 7.5))
    with pytest.raises(StructureError, match="cluster of switches"):
        read_structure(synthetic(u2=u2))


def test_singular_control_is_refused():
    def u2(t):
        return np.where(t < 0.2, -7.5, np.where(t < 0.3, 1.0, 7.5))
    with pytest.raises(StructureError, match="between its bounds"):
        read_structure(synthetic(u2=u2))


def _two_point_switch(t):
    """u2 from -7.5 to 7.5 through two grid points between its bounds (t = 0.2375 and 0.25)."""
    ramp = np.interp(t, [0.225, 0.2625], [-7.5, 7.5])
    return np.where(t < 0.225, -7.5, np.where(t > 0.2625, 7.5, ramp))


def test_a_switch_through_two_grid_points_is_refused():
    sol = synthetic(u2=_two_point_switch)
    assert np.sum(np.abs(sol.u[:, 1]) < 7.5 * (1 - Tolerances().control)) == 2
    with pytest.raises(StructureError, match="between its bounds at consecutive grid points"):
        read_structure(sol)


def test_events_at_the_same_time_are_refused():
    def u2(t):
        return np.where(t < 0.2, -7.5, 7.5)  # joints 1 and 2 switch together
    with pytest.raises(StructureError, match="not resolved"):
        read_structure(synthetic(u2=u2))


def test_constraint_at_end_point_is_refused():
    def qd2(t):
        v = -1.4 * np.sin(np.pi * t / 0.5)
        v[-2:] = -1.5
        return v
    with pytest.raises(StructureError, match="end point"):
        read_structure(synthetic(qd2=qd2))


def test_oscillating_arc_is_bridged():
    """Short shallow departures from the bound inside an arc (Remark 4) do not split it."""
    def qd2(t):
        v = np.interp(t, [0, 0.1, 0.4, 0.5], [0, -1.5, -1.5, 0])
        v[np.argmin(np.abs(t - 0.25))] = -1.47
        return v
    def u2(t):
        return np.where(t < 0.1, -7.5, np.where(t < 0.4, 0.3, 7.5))
    s = read_structure(synthetic(qd2=qd2, u2=u2))
    arcs = [a for a in s.joint_arcs(2) if a.kind == "velocity-bound"]
    assert len(arcs) == 1


def test_structure_validation():
    good = [Arc("control-bound", j, 0.0, 1.0, 1) for j in (1, 2, 3)]
    Structure(tuple(good), 1.0)
    with pytest.raises(StructureError, match="cover"):
        Structure(tuple(good[:2] + [Arc("control-bound", 3, 0.0, 0.9, 1)]), 1.0)
    with pytest.raises(StructureError, match="gap or overlap"):
        Structure(tuple(good[:2] + [Arc("control-bound", 3, 0.0, 0.4, 1), Arc("control-bound", 3, 0.5, 1.0, -1)]), 1.0)
    with pytest.raises(StructureError, match="same side"):
        Structure(tuple(good[:2] + [Arc("control-bound", 3, 0.0, 0.5, 1), Arc("control-bound", 3, 0.5, 1.0, 1)]), 1.0)
    with pytest.raises(ValueError, match="arc kind"):
        Arc("coast", 1, 0.0, 1.0, 1)
    with pytest.raises(ValueError, match="joint"):
        Arc("free", 4, 0.0, 1.0, 0)
    with pytest.raises(ValueError, match="start < end"):
        Arc("free", 1, 1.0, 1.0, 0)
    with pytest.raises(ValueError, match="side"):
        Arc("velocity-bound", 1, 0.0, 1.0, 0)


def test_evidence_figure_marks_arcs_and_events(paper_collocation, paper_structure):
    from r3lib.plots.shooting import structure_evidence_figure

    fig = structure_evidence_figure(paper_collocation, paper_structure)
    assert len(fig.axes) == 3
    events = sum(1 for ax in fig.axes for line in ax.lines if line.get_gid() == "event")
    assert events == paper_structure.ns
    arcs = sum(1 for ax in fig.axes for p in ax.patches if p.get_gid() == "arc")
    assert arcs == 3


def test_energy_control_saturated_only_at_the_final_point():
    """A free control that reaches u_max only at the final grid point: a short saturated arc
    starting inside the last grid interval (never one of zero length)."""
    sol = synthetic(u2=lambda t: 7.5 * t / t[-1])
    sol.problem = Problem.paper("energy", tf=sol.tf)
    sol.u[:, 0] = np.where(sol.t < 0.2, -7.5, 3.0)
    sol.u[:, 2] = 2.0
    s = read_structure(sol)
    assert [a.kind for a in s.joint_arcs(2)] == ["free", "control-bound"]
    assert sol.t[-2] < s.joint_arcs(2)[1].start < sol.t[-1]
    assert [a.kind for a in s.joint_arcs(1)] == ["control-bound", "free"]


def test_bridging_tolerances_join_a_long_shallow_gap():
    """Five grid points 1e-4 off the bound inside an arc: two arcs by default, one with the
    second-try tolerances of the trade-off (r3lib.indirect.structure.BRIDGING_TOLERANCES)."""
    from r3lib.indirect.reader import BRIDGING_TOLERANCES

    def qd2(t):
        v = np.interp(t, [0, 0.1, 0.4, 0.5], [0, -1.5, -1.5, 0])
        k = np.argmin(np.abs(t - 0.25))
        v[k - 2 : k + 3] = -1.5 * (1 - 1e-4)
        return v

    def u2(t):
        return np.where(t < 0.1, -7.5, np.where(t < 0.4, 0.3, 7.5))

    sol = synthetic(qd2=qd2, u2=u2)
    sol.problem = Problem.paper("energy", tf=sol.tf)  # free controls in the gap
    sol.u[:, 0], sol.u[:, 2] = 1.0, 2.0
    default = [a for a in read_structure(sol).joint_arcs(2) if a.kind == "velocity-bound"]
    bridged = [a for a in read_structure(sol, BRIDGING_TOLERANCES).joint_arcs(2) if a.kind == "velocity-bound"]
    assert len(default) == 2 and len(bridged) == 1


def test_touch_points_split_intervals_without_changing_the_law():
    """A touch point of qd2 inside a bang arc of u2 is an event with the same law on both sides."""
    from r3lib.indirect.structure import Touch

    arcs = (Arc("control-bound", 1, 0.0, 1.0, 1), Arc("control-bound", 2, 0.0, 0.6, 1),
            Arc("control-bound", 2, 0.6, 1.0, -1), Arc("control-bound", 3, 0.0, 1.0, -1))
    st = Structure(arcs, 1.0, touches=(Touch(2, 0.3, 1),))
    assert [(e.kind, e.joint, e.time) for e in st.events] == [("touch", 2, 0.3), ("switch", 2, 0.6)]
    assert st.interval_laws() == [("bang+", "bang+", "bang-")] * 2 + [("bang+", "bang-", "bang-")]
    moved = st.with_times([0.35, 0.65], 1.1)
    assert moved.touches == (Touch(2, 0.35, 1),) and moved.tf == 1.1
    assert {"kind": "velocity-touch", "joint": 2, "time": 0.3, "side": 1} in st.as_list()
    with pytest.raises(StructureError, match="inside a bang arc"):
        Structure(arcs, 1.0, touches=(Touch(2, 1.0, 1),))


def test_a_touch_point_at_a_switch_is_one_event_and_at_an_entry_is_refused():
    from r3lib.indirect.structure import Touch

    arcs = (Arc("control-bound", 1, 0.0, 1.0, 1), Arc("control-bound", 2, 0.0, 0.6, 1),
            Arc("control-bound", 2, 0.6, 1.0, -1), Arc("control-bound", 3, 0.0, 1.0, -1))
    st = Structure(arcs, 1.0, touches=(Touch(2, 0.6, 1),))
    assert [(e.kind, e.joint, e.time, e.side) for e in st.events] == [("touch-switch", 2, 0.6, 1)]
    moved = st.with_times([0.65], 1.1)
    assert moved.touches == (Touch(2, 0.65, 1),) and moved.events[0].kind == "touch-switch"
    entry = (arcs[0], arcs[1], Arc("velocity-bound", 2, 0.6, 0.8, 1), Arc("control-bound", 2, 0.8, 1.0, -1), arcs[3])
    with pytest.raises(StructureError, match="between two bang arcs"):
        Structure(entry, 1.0, touches=(Touch(2, 0.8, 1),))


def test_touch_point_is_read_for_minimum_time_only():
    """A bound met at one grid point: a touch point for minimum time, a refusal (with its time) otherwise."""
    from r3lib.indirect.reader import Tolerances, constrained_runs

    t = np.linspace(0.0, 1.0, 11)
    qd = 1.5 * np.sin(np.pi * t) ** 8  # reaches 1.5 only at t = 0.5
    assert constrained_runs(qd, 1.5, Tolerances(), "qd2", t, touches=True) == [(5, 5, 1)]
    with pytest.raises(StructureError, match="touch point") as err:
        constrained_runs(qd, 1.5, Tolerances(), "qd2", t)
    assert err.value.times == (0.5,)


def test_refined_grid_bisects_the_intervals_next_to_an_event():
    from r3lib.collocation.transcription import refined_grid

    tau = np.linspace(0.0, 1.0, 11)
    new = refined_grid(tau, [0.35], width=1)
    assert np.allclose(np.setdiff1d(new, tau), [0.25, 0.35, 0.45]) and np.all(np.diff(new) > 0)
    assert np.array_equal(refined_grid(tau, [], width=1), tau)


def test_an_angle_arc_before_a_velocity_arc_is_read_in_time_order():
    """The runs on the angle and on the velocity bound of one joint are checked for separation in
    time order (the velocity run came first, and the reader refused 'constrained arcs at grid
    points 31 and 5 are not separated')."""
    sol = synthetic(qd2=lambda t: np.where((t > 0.3) & (t < 0.4), -1.5, -0.5 * np.sin(np.pi * t / 0.5)))
    sol.x[5:9, 1] = -sol.problem.q_max[1]  # q2 on its bound at 4 grid points: an angle-bound arc
    kinds = [a.kind for a in read_structure(sol).joint_arcs(2)]
    assert kinds.index("angle-bound") < kinds.index("velocity-bound")


def test_arcs_newton_shrinks_to_zero_length_are_dropped():
    """Joint 2's bang arc at the end of its velocity-bound arc shrinks to nothing (its two
    junctions coincide after Newton): without it, the joint leaves its bound straight onto the
    other bang arc.  Joint 1's short arc between two arcs of one side shrinks too: those two merge.
    Where nothing shrinks there is nothing to drop (maneuver 45 of the random benchmark: a free
    joint that goes straight from a cruise onto its own velocity bound)."""
    arcs = (Arc("control-bound", 1, 0.0, 0.3, 1), Arc("control-bound", 1, 0.3, 0.32, -1),
            Arc("control-bound", 1, 0.32, 1.0, 1),
            Arc("control-bound", 2, 0.0, 0.2, 1), Arc("velocity-bound", 2, 0.2, 0.6, 1),
            Arc("control-bound", 2, 0.6, 0.62, 1), Arc("control-bound", 2, 0.62, 1.0, -1),
            Arc("control-bound", 3, 0.0, 1.0, -1))
    st = Structure(arcs, 1.0)
    assert st.switching_times == [0.2, 0.3, 0.32, 0.6, 0.62]
    assert st.without_empty_arcs([0.21, 0.31, 0.33, 0.61, 0.63], 1.01) is None
    dropped = st.without_empty_arcs([0.21, 0.31, 0.31 + 1e-17, 0.61, 0.61], 1.01)
    assert [(a.joint, a.kind, a.side, a.start, a.end) for a in dropped.arcs] == [
        (1, "control-bound", 1, 0.0, 1.01),
        (2, "control-bound", 1, 0.0, 0.21), (2, "velocity-bound", 1, 0.21, 0.61), (2, "control-bound", -1, 0.61, 1.01),
        (3, "control-bound", -1, 0.0, 1.01)]
