"""Held velocity bounds (r3lib.indirect.held): a joint on its velocity bound with its own control
saturated, the bound kept by another joint's control.

The control law is checked against the model (qdd_i = 0) and the minimum principle (dH/du_k = 0 of
the holder); the junction conditions against the continuity of H that they are derived from (the
jump of H computed from the arc functions, not from the formulas of the module); the structure's
events; and a random maneuver of ``benchmarks/maneuvers.py`` whose minimum time has such an arc is
certified (chapter 5 checks it against the independent Radau IIA collocation, under nbval).
"""
from __future__ import annotations

import numpy as np
import pytest

from types import SimpleNamespace

from r3lib.collocation import refine
from r3lib.errors import StructureError
from r3lib.hybrid import hybrid
from r3lib.indirect.hypotheses import HELD_TOLERANCES
from r3lib.indirect import conditions as cond
from r3lib.indirect.structure import Arc, Structure
from r3lib.model.robot import Robot
from r3lib.problem import Problem

PROBLEM = Problem(objective="time", load=11.83)


def _random_y(rng, qd: dict) -> np.ndarray:
    """y (14) with random q, qd, adjoints and the velocities ``qd`` (joint 0-based -> value) set."""
    y = np.zeros(cond.NY)
    y[:3] = rng.uniform(-1, 1, 3)
    y[3:6] = rng.uniform(-1, 1, 3)
    for j, v in qd.items():
        y[3 + j] = v
    y[6:12] = rng.uniform(-1, 1, 6)
    return y


def _qdd(y, u) -> np.ndarray:
    return Robot(PROBLEM.load).qdd(y[:3], y[3:6], np.asarray(u, dtype=float).ravel())


@pytest.mark.parametrize("law", [("bang+", "holding", "held+-"), ("velocity+", "holding", "held++"),
                                 ("held-+", "bang-", "holding")])
def test_held_law_keeps_the_bound_with_the_holders_control(law):
    """u_i = +-u_max, qdd_i = 0 (and qdd of a riding joint), W~ = 0 for every control inside its bounds."""
    held = next(i for i, e in enumerate(law) if e.startswith("held"))
    bound = {"+": 1, "-": -1}[law[held][4]] * PROBLEM.qd_max[held]
    af = cond.arc_functions(PROBLEM, law)
    rng = np.random.default_rng(7)
    for _ in range(5):
        y = _random_y(rng, {held: bound} | {i: PROBLEM.qd_max[i] for i, e in enumerate(law) if e == "velocity+"})
        u, _ = af.controls(y)
        u = np.array(u).ravel()
        assert u[held] == cond.law_side(law[held]) * PROBLEM.umax
        constrained = [i for i, e in enumerate(law) if cond.constraint_kind(e)]
        assert np.max(np.abs(_qdd(y, u)[constrained])) < 1e-10
        inside = [i for i, e in enumerate(law) if e in ("holding", "velocity+")]
        w_tilde = np.array(af.switching(y)[1]).ravel()
        assert np.max(np.abs(w_tilde[inside])) < 1e-12


def _hamiltonian_jump(law_before, law_after, y_minus, nu: float = 0.0, entering: int | None = None) -> float:
    """H(t+) - H(t-) across a junction, the adjoints jumping by -nu grad S of joint ``entering``."""
    y_plus = y_minus.copy()
    if entering is not None:
        y_plus[cond.NX : 2 * cond.NX] += np.array(cond.entry_jump("velocity", entering, y_minus[: cond.NX], nu)).ravel()
    h = [float(cond.arc_functions(PROBLEM, law).hamiltonian(y)) for law, y in ((law_before, y_minus),
                                                                                  (law_after, y_plus))]
    return h[1] - h[0]


def _eta(law, y, joint: int) -> float:
    return float(cond.arc_functions(PROBLEM, law).controls(y)[1][joint])


def test_handover_to_a_riding_holder_needs_eta_zero():
    """Joint 3 held (u3 = -u_max) by joint 2; joint 2 reaches its own bound, joint 3 must leave its:
    H jumps by -eta_3(t-) S_3^(1)(t+) for every nu of joint 2's entry, so H is continuous only where
    eta_3(t-) = 0, the condition the BVP imposes (``held_junction``)."""
    before, after = ("bang+", "holding", "held+-"), ("bang+", "velocity-", "bang-")
    rng = np.random.default_rng(11)
    for _ in range(3):
        y = _random_y(rng, {1: -PROBLEM.qd_max[1], 2: PROBLEM.qd_max[2]})
        nu = rng.uniform(0, 1)
        u_plus = np.array(cond.arc_functions(PROBLEM, after).controls(y)[0]).ravel()
        s1_plus = 2 * y[5] * _qdd(y, u_plus)[2]
        jump = _hamiltonian_jump(before, after, y, nu, entering=1)
        assert abs(jump - (-_eta(before, y, 2) * s1_plus)) < 1e-10 * max(1.0, abs(jump))
        assert abs(jump) > 1e-6  # so the check above can fail: H is not continuous for free


def test_held_entry_from_a_bang_arc_needs_the_holders_switching_function_zero():
    """Joint 3 enters its bound with u3 = +u_max kept, joint 2 goes from bang to holding: H jumps by
    W~_2(t-) (u2(t+) - u2(t-)), whatever nu is."""
    before, after = ("velocity+", "bang-", "bang+"), ("velocity+", "holding", "held++")
    rng = np.random.default_rng(5)
    y = _random_y(rng, {0: PROBLEM.qd_max[0], 2: PROBLEM.qd_max[2]})
    u_minus = np.array(cond.arc_functions(PROBLEM, before).controls(y)[0]).ravel()
    u_plus = np.array(cond.arc_functions(PROBLEM, after).controls(y)[0]).ravel()
    w_minus = float(cond.arc_functions(PROBLEM, before).switching(y)[1][1])
    for nu in (0.0, 0.3):
        jump = _hamiltonian_jump(before, after, y, nu, entering=2)
        assert abs(jump - w_minus * (u_plus[1] - u_minus[1])) < 1e-10 * max(1.0, abs(jump))


def _maneuver_structure(tf: float = 0.56) -> Structure:
    """Maneuver 1's arcs in outline: joint 3 held by joint 2, which leaves its own bound to hold it."""
    a = Arc
    return Structure((a("control-bound", 1, 0, 0.1, -1), a("velocity-bound", 1, 0.1, 0.49, 1),
                      a("control-bound", 1, 0.49, tf, 1),
                      a("control-bound", 2, 0, 0.2, -1), a("velocity-bound", 2, 0.2, 0.31, -1),
                      a("holding", 2, 0.31, 0.37, 0), a("control-bound", 2, 0.37, tf, -1),
                      a("control-bound", 3, 0, 0.31, 1), a("held", 3, 0.31, 0.37, 1, 1, (False, True)),
                      a("velocity-bound", 3, 0.37, 0.39, 1), a("control-bound", 3, 0.39, tf, -1)), tf)


def test_events_of_a_held_arc():
    """The held joint's entry (a handover: the holder's exit is not an event of its own) and release;
    the holding arc's junctions are the held arc's; the laws on it are held++ and holding."""
    structure = _maneuver_structure()
    events = [(e.kind, e.joint, e.time) for e in structure.events]
    assert ("entry", 3, 0.31) in events and ("release", 3, 0.37) in events
    assert not [e for e in events if e[1] == 2 and e[2] in (0.31, 0.37)]
    assert structure.law_at(0.34) == ("velocity+", "holding", "held++")
    assert structure.holder(structure.arc_at(3, 0.34)) == 2


def test_a_held_arc_needs_its_holding_arc():
    arcs = [a for a in _maneuver_structure().arcs if a.joint != 2] + \
        [Arc("control-bound", 2, 0, 0.2, -1), Arc("velocity-bound", 2, 0.2, 0.31, -1), Arc("control-bound", 2, 0.31, 0.56, 1)]
    with pytest.raises(StructureError, match="holding"):
        Structure(tuple(arcs), 0.56)
    with pytest.raises(ValueError, match="control_side"):
        Arc("held", 3, 0.31, 0.37, 1)


MANEUVER = {"q0": [-0.378, 0.14, -1.892], "qf": [1.054, 0.107, -0.682], "load": 11.83}
"""Maneuver 1 of ``benchmarks/maneuvers.py`` (seed 1): qd3 on its bound with u3 = +u_max over 58 ms,
held by joint 2 (uncertified before r3lib 0.2.12: read as a singular arc of joint 2)."""


@pytest.fixture(scope="module")
def held_maneuver():
    """The hybrid method on the paper's grids with the held hypothesis alone (``solve`` tries it
    after the others, and chapter 5 runs that under nbval, with the Radau IIA check)."""
    problem = Problem(**MANEUVER)
    collocation = refine(problem)
    result = hybrid(problem, collocation=collocation, tolerances=HELD_TOLERANCES[0])
    return SimpleNamespace(problem=problem, result=result, finest=collocation[-1])


def test_held_maneuver_is_certified_with_a_held_arc(held_maneuver):
    shooting = held_maneuver.result.shooting
    assert shooting.verification["passed"]
    kinds = {(a.joint, a.kind) for a in shooting.structure.arcs}
    assert {(3, "held"), (2, "holding")} <= kinds
    assert abs(held_maneuver.result.tf - 0.56003536467) < 1e-10  # chapter 5's value; Radau IIA agrees there


def _synthetic(n: int = 41):
    """A collocation-like solution: joint 3 on its upper velocity bound on grid points 10..30 with u3
    = +u_max on 15..30, joint 2's control inside its bounds (ringing) there, joint 1 bang."""
    from types import SimpleNamespace

    t = np.linspace(0, 1, n)
    x = np.zeros((n, 7))
    x[10:31, 5] = 5.2
    u = np.full((n, 3), 7.5)
    u[10:15:2, 2] = 2.0  # the boundary control rings before it saturates
    u[15:31, 1] = np.where(np.arange(15, 31) % 2, 6.0, 7.5)  # the holding control rings too
    return SimpleNamespace(t=t, x=x, u=u, tf=1.0, switching_functions=lambda: np.ones((n, 3)),
                           problem=SimpleNamespace(objective="time", qd_max=np.array([3.0, 1.5, 5.2]), q_max=None,
                                                   umax=7.5))


def test_reader_reads_a_held_arc_only_with_the_held_hypothesis():
    from dataclasses import replace

    from r3lib.indirect import Tolerances
    from r3lib.indirect.held import held_runs

    sol = _synthetic()
    assert held_runs(sol, Tolerances()) == []
    (run,) = held_runs(sol, replace(Tolerances(), held=True))
    assert (run.first, run.last, run.joint, run.holder, run.side, run.control_side) == (15, 30, 3, 2, 1, 1)
    sol.u[15:31:2, 0] = 0.0  # a second joint inside its bounds there: no single holder
    assert held_runs(sol, replace(Tolerances(), held=True)) == []


def test_held_figure_shades_the_held_arc(held_maneuver):
    import matplotlib

    matplotlib.use("Agg")
    from r3lib.plots.held import held_figure, holding_gap

    sh, col = held_maneuver.result.shooting, held_maneuver.finest
    fig = held_figure(col.t, col.x, col.u, sh.trajectory.t, sh.trajectory.y, sh.trajectory.u, sh.structure,
                      held_maneuver.problem.qd_max, held_maneuver.problem.umax)
    assert sum(p.get_gid() == "held" for ax in fig.axes for p in ax.patches) == 4
    assert sum(line.get_gid() == "pair-mean" for ax in fig.axes for line in ax.lines) == 2
    assert holding_gap(col.t, col.u, sh.trajectory.t, sh.trajectory.u, sh.structure) < 0.1


def test_sympy_derivation_of_the_held_junctions():
    """Chapter 2's formulas: at a handover H jumps by -eta_i(t-) S_i^(1)(t+), at a held entry by
    W_k(t-) (u_k+ - u_k-), both exactly (sympy), and eta_i makes the holder's W~_k vanish."""
    import sympy as sp

    from r3lib.indirect import symbolic

    f = symbolic.held_bound_formulas()
    assert f["handover_gap"] == 0 and f["entry_gap"] == 0
    assert f["dH_handover"] != 0  # not continuous for free
    assert "nu" not in {str(v) for v in f["dH_handover"].free_symbols}
    assert isinstance(f["eta_held"], sp.Expr)


def _overshooting_trial(u3_at_entry: float) -> SimpleNamespace:
    """A rejected trial: qd3 enters its upper bound at 0.40 from u3 = +u_max, its boundary control
    u3_at_entry (u_max = 1 here) until u2's bang arc [0.39, 0.41] ends, within bounds after."""
    tf = 1.0
    arcs = (Arc("control-bound", 1, 0, tf, 1),
            Arc("control-bound", 2, 0, 0.39, -1), Arc("control-bound", 2, 0.39, 0.41, 1),
            Arc("control-bound", 2, 0.41, tf, -1),
            Arc("control-bound", 3, 0, 0.40, 1), Arc("velocity-bound", 3, 0.40, 0.50, 1),
            Arc("control-bound", 3, 0.50, tf, -1))
    t = np.linspace(0, tf, 1001)
    u = np.ones((len(t), 3))
    u[(t > 0.40) & (t < 0.41), 2] = u3_at_entry
    u[(t >= 0.41) & (t < 0.50), 2] = -0.7
    return SimpleNamespace(problem=PROBLEM.with_(umax=1.0), structure=Structure(arcs, tf),
                           trajectory=SimpleNamespace(t=t, u=u))


def test_a_boundary_control_beyond_its_bound_from_the_entry_on_is_read_as_a_held_arc():
    """Held from the entry to the junction of u2 where the excess ends, u2 holding over it (its
    bang arc across the entry replaced, the one before it extended), the release switched."""
    from r3lib.indirect.held import with_held_excess

    s = with_held_excess(_overshooting_trial(1.15))
    held = next(a for a in s.arcs if a.kind == "held")
    assert (held.joint, held.start, held.end, held.side, held.control_side, held.switched) == \
        (3, 0.40, 0.41, 1, 1, (False, True))
    assert [(a.kind, a.start, a.end) for a in s.joint_arcs(2)] == \
        [("control-bound", 0, 0.40), ("holding", 0.40, 0.41), ("control-bound", 0.41, 1.0)]
    assert [a.kind for a in s.joint_arcs(3)] == ["control-bound", "held", "velocity-bound", "control-bound"]


def test_no_held_arc_where_the_boundary_control_keeps_its_bound_or_the_entry_comes_from_the_other_side():
    from r3lib.indirect.held import with_held_excess

    assert with_held_excess(_overshooting_trial(0.9)) is None
    assert with_held_excess(_overshooting_trial(-1.15)) is None  # u3 enters from +u_max: not held at -u_max


def _inner_overshoot_trial() -> SimpleNamespace:
    """qd3 on its lower bound over [0.30, 0.50]; u2 switches from -u_max to +u_max at 0.40, and u3's
    boundary control lies beyond +u_max from there to 0.42, within its bounds after."""
    tf = 1.0
    arcs = (Arc("control-bound", 1, 0, tf, 1),
            Arc("control-bound", 2, 0, 0.40, -1), Arc("control-bound", 2, 0.40, 0.60, 1),
            Arc("control-bound", 2, 0.60, tf, -1),
            Arc("control-bound", 3, 0, 0.30, -1), Arc("velocity-bound", 3, 0.30, 0.50, -1),
            Arc("control-bound", 3, 0.50, tf, 1))
    t = np.linspace(0, tf, 1001)
    u = np.ones((len(t), 3))
    u[(t > 0.30) & (t < 0.50), 2] = 0.5
    u[(t >= 0.40) & (t < 0.42), 2] = 1.03
    return SimpleNamespace(problem=PROBLEM.with_(umax=1.0), structure=Structure(arcs, tf),
                           trajectory=SimpleNamespace(t=t, u=u))


def test_a_boundary_control_pushed_beyond_its_bound_by_a_switch_inside_the_arc_is_held_from_that_switch():
    """Held from u2's switch (the hold switched) to where the excess ends (u2 reaching its bound:
    the release not switched), the velocity-bound arc on both sides, u2 holding in between."""
    from r3lib.indirect.held import with_held_excess

    s = with_held_excess(_inner_overshoot_trial())
    assert [(a.kind, a.start, a.end) for a in s.joint_arcs(3)] == \
        [("control-bound", 0, 0.30), ("velocity-bound", 0.30, 0.40), ("held", 0.40, 0.42),
         ("velocity-bound", 0.42, 0.50), ("control-bound", 0.50, 1.0)]
    held = next(a for a in s.arcs if a.kind == "held")
    assert (held.side, held.control_side, held.switched) == (-1, 1, (True, False))
    assert [(a.kind, a.start, a.end) for a in s.joint_arcs(2)] == \
        [("control-bound", 0, 0.40), ("holding", 0.40, 0.42), ("control-bound", 0.42, 0.60),
         ("control-bound", 0.60, 1.0)]
