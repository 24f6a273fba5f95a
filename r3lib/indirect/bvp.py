"""The multipoint boundary value problem of the necessary conditions (paper sec. 3.2, eqs. 13, 21-25).

From a :class:`~r3lib.indirect.structure.Structure` the necessary conditions of
:mod:`r3lib.indirect.conditions` become a multipoint BVP in y = (x, lambda) (12 ODEs):

* unknowns z: lambda(0); the values y at the interior shooting nodes; the
  lengths T_k of the intervals between consecutive switching points (so tf and
  the switching times); a jump parameter nu for every entry into a velocity
  bound and every touch point, two (nu1, nu2) for every entry into an angle bound;
  the free joints' states at the end of every cruise;
* conditions F(z) = 0: matching of the trajectory at every node (with the jump
  lambda+ = lambda- - nu dS/dx at entries and touch points), the junction conditions of every
  switching point, x(tf) = xf, and H(tf) = -1 (free tf, eq. 25) or
  sum T_k = tf (prescribed tf).

Touch points (minimum time, the control law the same on both sides, :func:`touch_conditions`):
of a velocity bound (first order) qd_i = +-qd_i,max and qdd_i = 0 (S = S^(1) = 0), the jump
-2 nu qd_i on lambda_{3+i}; of an angle bound (second order, S_i = q_i^2 - q_i,max^2) the
interior point conditions q_i = +-q_i,max and qd_i = 0 (S = S^(1) = 0) and the jump
lambda(t_k+) = lambda(t_k-) - nu grad_x S_i = lambda(t_k-) - 2 nu q_i e_i on the q-adjoint
lambda_i, nu >= 0.  In both H stays continuous: the jump changes H by -nu S^(1) = 0.  A velocity
touch point where u_i switches between its bounds (a touch-switch, :func:`touch_switch_conditions`)
has qdd_i of both signs at it: qd_i = +-qd_i,max and the continuity of H across the jump and the
switch are its two conditions, for its time and nu.

Angle-bound arcs (second order, minimum time, between bang arcs;
:func:`~r3lib.indirect.symbolic.boundary_arc_formulas`): at the entry t1 the tangency
q_i = +-q_i,max, qd_i = 0 (S = S^(1) = 0), W~_i(t1-) = 0 (H continuous: H(t1+) - H(t1-) =
W~_i(t1-) (u_i+ - u_i-)) and the jump lambda(t1+) = lambda(t1-) - nu1 grad_x S_i - nu2 grad_x S_i^(1)
(:func:`~r3lib.indirect.conditions.angle_entry_jump`): three conditions for t1, nu1, nu2; then
eta_i(t1+) = nu2.  At the exit t2 lambda is continuous and eta_i(t2-) = 0, the same condition as
W_i(t2) = 0 (H continuous, since W~_i = W_i + 2 q_i B_ii eta_i = 0 on the arc): one condition for t2.

Cruises (minimum time, :mod:`~r3lib.indirect.cruise`): one or two joints ride their velocity bounds
while the others are free.  At its entry the conditions lambda_F(t1-) = 0 join the velocity entry's
(two per free joint); at its exit the free joints' states x_F(t2+) are unknowns of z (two per free
joint; for a free joint that goes onto its velocity bound there, its entry jump nu instead of qd).
On the cruise the shooting integrates the riding joints and the adjoints only; the free joints'
motion is the second criterion's, computed after Newton.

Held velocity bounds (minimum time): the junction conditions of :mod:`~r3lib.indirect.held`
(hold, release, entry and exit of a held arc, handovers).

Junctions for minimum time (H linear in u): tangency and W~_i = 0 at an entry,
eta_i = 0 at an exit, W~_j = 0 at a bang-bang switch, W~_j = dW~_j/dt = 0 at the
entry of a singular arc and nothing at its exit (two conditions for two times); a velocity
bound entered from a singular arc needs tangency only, one left into a singular arc
eta_i = dW~_i/dt = 0.  For energy and power (H
strictly convex in u, a regular Hamiltonian) the control is continuous at every
junction, u_j(t+) = u_j(t-), plus tangency at an entry
(:func:`~r3lib.indirect.conditions.control_continuity`).  The control laws plug
in per arc and joint: bang and boundary controls for J1, stationary controls and
the clip law for J2 and J3; a structure of clipped arcs has no junctions at all.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import StructureError
from ..problem import Problem
from . import conditions as cond
from .integrators import NXL, CvodesOptions, compile_laws, segment_integrator
from .cruise import cruise_slots
from .held import check_held_event, held_junction
from .structure import TOUCH_KINDS, TOUCH_SWITCH, Event, Structure


@dataclass(frozen=True)
class Segment:
    """A shooting segment: part ``fraction`` of interval ``interval`` (law ``law``)."""

    interval: int
    fraction: float
    law: tuple


@dataclass(frozen=True)
class Layout:
    """Where the unknowns sit in z: lambda(0), the node values, the interval lengths, the nu's."""

    structure: Structure
    segments: tuple[Segment, ...]
    entries: tuple[int, ...]  # indices into structure.events of the jump nu's: velocity entries and touch points
    # once, angle entries twice (nu1 of grad S, then nu2 of grad S^(1))
    cruises: tuple[int, ...] = ()  # indices into structure.events of the exits of the cruises: each carries the
    # free joints' states x_F(t2+) as unknowns (r3lib.indirect.cruise), 2 per free joint

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def n_intervals(self) -> int:
        return self.structure.ns + 1

    def node(self, s: int) -> slice:
        """y at the start of segment s >= 1."""
        start = 6 + NXL * (s - 1)
        return slice(start, start + NXL)

    @property
    def lengths(self) -> slice:
        start = 6 + NXL * (self.n_segments - 1)
        return slice(start, start + self.n_intervals)

    @property
    def nus(self) -> slice:
        start = self.lengths.stop
        return slice(start, start + len(self.entries))

    def _cruise_sizes(self) -> list[int]:
        """Unknowns of each cruise: q and qd of its free joints."""
        laws = self.structure.interval_laws()
        return [len(cruise_slots(laws[i])) for i in self.cruises]

    @property
    def cruise_states(self) -> slice:
        """x_F(t2+) of every cruise (:mod:`r3lib.indirect.cruise`, 2 per free joint)."""
        start = self.nus.stop
        return slice(start, start + sum(self._cruise_sizes()))

    def cruise_end(self, event: int) -> slice:
        """The entries of z holding x_F(t2+) of the cruise that event ``event`` ends."""
        sizes = self._cruise_sizes()
        k = self.cruises.index(event)
        start = self.cruise_states.start + sum(sizes[:k])
        return slice(start, start + sizes[k])

    @property
    def size(self) -> int:
        return self.cruise_states.stop

    @property
    def nodes(self) -> int:
        """NKNOT: shooting nodes including t = 0 and t = tf."""
        return self.n_segments + 1

    def floors(self) -> np.ndarray:
        """Scales below which a component counts as zero in the Newton norm."""
        w = np.empty(self.size)
        w[:6] = 1e-4
        for s in range(1, self.n_segments):
            w[self.node(s)] = np.r_[np.full(6, 1e-3), np.full(6, 1e-4)]
        w[self.lengths] = 1e-4
        w[self.nus] = 1e-6
        w[self.cruise_states] = 1e-3
        return w

    def node_times(self, lengths: np.ndarray) -> np.ndarray:
        """Times of the shooting nodes at the start of every segment, and tf at the end."""
        starts = np.concatenate([[0.0], np.cumsum(lengths)])
        out, done = [], {}
        for seg in self.segments:
            k = seg.interval
            out.append(starts[k] + done.get(k, 0.0) * lengths[k])
            done[k] = done.get(k, 0.0) + seg.fraction
        return np.array(out + [starts[-1]])


def check_supported(problem: Problem, structure: Structure) -> None:
    """Refuse structures the BVP assembly does not implement, naming them."""
    if structure.objective != problem.objective:
        raise StructureError(f"structure for {structure.objective!r} but problem objective {problem.objective!r}")
    if problem.regularized_joints is not None:
        raise StructureError(f"only joints {problem.regularized_joints} are regularized: H is not strictly convex in "
                             "the other controls, and the BVP of a regularized problem needs all three")
    for e in structure.events:
        if "angle-bound" in (e.before.kind, e.after.kind) and (
                cond.regular_hamiltonian(problem.objective) or problem.q_max is None
                or (e.before if e.kind == "entry" else e.after).kind != "control-bound"):
            raise StructureError(
                f"joint {e.joint} has an angle-bound arc (second order state constraint) at t = {e.time:.4g}: "
                "its junction conditions are implemented for minimum time between bang arcs only"
            )
        if e.kind in ("entry", "exit") and not cond.regular_hamiltonian(problem.objective):
            other = e.before if e.kind == "entry" else e.after
            if other.kind not in ("control-bound", "singular", "holding"):
                raise StructureError(
                    f"the {e.kind} of joint {e.joint} at t = {e.time:.4g} joins a {other.kind} arc: "
                    "in a minimum-time structure only junctions of velocity bounds with bang and singular arcs are implemented"
                )
        if e.kind == "switch" and problem.objective == "time" and "free" in (e.before.kind, e.after.kind):
            raise StructureError(f"a free (stationary) arc in a minimum-time structure at t = {e.time:.4g}")
        if e.kind.startswith("singular") and (problem.objective != "time" or "free" in (e.before.kind, e.after.kind)):
            raise StructureError(f"the singular arc of joint {e.joint} at t = {e.time:.4g} needs a minimum-time "
                                 "structure with bang arcs next to it")
        if "held" in (e.before.kind, e.after.kind):
            check_held_event(problem, structure, e)
        if "clipped" in (e.before.kind, e.after.kind):
            raise StructureError(f"a clipped arc of joint {e.joint} has a junction at t = {e.time:.4g}: "
                                 "the clip law covers the whole motion")
    if structure.touches and problem.objective != "time":
        raise StructureError("touch points of a velocity or angle bound are implemented for minimum time only "
                             "(with a regular Hamiltonian a first order constraint has boundary arcs instead)")
    for s in structure.touches:
        if (problem.qd_max if s.kind == "velocity" else problem.q_max) is None:
            raise StructureError(f"a touch point of {s.variable} at t = {s.time:.4g}, but the problem has no "
                                 f"{s.kind} bounds")
    if problem.objective == "time" and any(a.kind == "clipped" for a in structure.arcs):
        raise StructureError("the clip law needs the energy or power objective (H quadratic in u)")
    times = [0.0] + structure.switching_times + [structure.tf]
    if np.any(np.diff(times) <= 0):
        raise StructureError(f"switching points are not strictly increasing in (0, tf): {times}")


def _fractions(node_times: np.ndarray, a: float, b: float) -> list[float]:
    """The parts of [a, b] between the node times inside it."""
    inner = node_times[(node_times > a) & (node_times < b)]
    return list(np.diff(np.concatenate([[a], inner, [b]])) / (b - a))


def make_layout(problem: Problem, structure: Structure, nodes: int = 15, node_times=None) -> Layout:
    """Split the intervals into segments: ``nodes`` shooting nodes in all (including 0 and tf,
    at least one per switching point), the extra ones in the longest intervals; or, if
    ``node_times`` (increasing, from 0 to tf) are given, a node at each of them and at every
    switching point."""
    check_supported(problem, structure)
    if problem.tf is not None and abs(structure.tf - problem.tf) > 1e-12 * max(1.0, problem.tf):
        raise ValueError(f"the structure ends at tf = {structure.tf}, the problem prescribes tf = {problem.tf}")
    laws = structure.interval_laws()
    bounds = np.array([0.0] + structure.switching_times + [structure.tf])
    if node_times is not None:
        node_times = np.asarray(node_times, dtype=float)
        if node_times.ndim != 1 or len(node_times) < 2 or np.any(np.diff(node_times) <= 0) \
                or node_times[0] != 0.0 or abs(node_times[-1] - structure.tf) > 1e-14 * max(1.0, structure.tf):
            raise ValueError(f"node times must increase strictly from 0 to tf = {structure.tf}")
        parts = [_fractions(node_times, a, b) for a, b in zip(bounds[:-1], bounds[1:])]
    else:
        if nodes < len(laws) + 1:
            raise ValueError(f"nodes = {nodes} is fewer than the {len(laws) + 1} junctions and end points")
        counts = np.ones(len(laws), dtype=int)
        for _ in range(nodes - 1 - len(laws)):
            counts[np.argmax(np.diff(bounds) / counts)] += 1
        parts = [[1.0 / m] * m for m in counts]
    segments = tuple(Segment(k, f, laws[k]) for k, fr in enumerate(parts) for f in fr)
    entries = tuple(i for i, e in enumerate(structure.events) if e.kind in JUMPS for _ in range(multipliers(e)))
    cruises = tuple(i for i in range(len(structure.events)) if cruise_change(laws, i) == "exit")
    return Layout(structure, segments, entries, cruises)


def cruise_change(laws: list, i: int) -> str | None:
    """'entry' if event i starts a cruise (the laws after it have cruising joints, those before it
    none), 'exit' if it ends one, else None."""
    before, after = "cruise" in laws[i], "cruise" in laws[i + 1]
    return "entry" if after and not before else "exit" if before and not after else None


def cruise_entries(law_after, slots: list[int]) -> list[int]:
    """Positions in ``slots`` (:func:`~r3lib.indirect.cruise.cruise_slots`) of the velocities of free joints that go on
    their velocity bound at the cruise's exit (``law_after`` the law after it): there x_F(t2+) holds
    the jump nu of that entry instead (the velocity is on the bound)."""
    return [k for k, i in enumerate(slots) if i >= 3 and cond.law_kind(law_after[i - 3]) == "velocity"]


def _cruise_exit_values(problem: Problem, law_after, slots: list[int], unknowns) -> ca.MX:
    """x_F(t2+) and lambda_F(t2+) at a cruise's exit from its unknowns: the states, lambda_F = 0; for
    a free joint that goes on its velocity bound there qd = +-qd_max and the BDD entry jump
    lambda_qd = -2 nu qd (from 0) with nu the unknown in its place."""
    onto = cruise_entries(law_after, slots)
    x_part, lam_part = [], []
    for k, i in enumerate(slots):
        if k in onto:
            qd = cond.law_side(law_after[i - 3]) * problem.qd_max[i - 3]
            x_part.append(qd)
            lam_part.append(-2 * unknowns[k] * qd)
        else:
            x_part.append(unknowns[k])
            lam_part.append(0)
    return ca.vertcat(*x_part, *lam_part)


def cruise_jumps(layout: Layout, z: np.ndarray) -> list[float]:
    """The jumps nu of the velocity entries at the exits of the cruises (each >= 0)."""
    laws = layout.structure.interval_laws()
    out = []
    for i in layout.cruises:
        values = z[layout.cruise_end(i)]
        out += [float(values[k]) for k in cruise_entries(laws[i + 1], cruise_slots(laws[i]))]
    return out


def _with_slots(y, slots: list[int], values) -> ca.MX:
    """y with the entries ``slots`` replaced by ``values`` (a vector of their length)."""
    parts = [values[slots.index(i)] if i in slots else y[i] for i in range(y.numel())]
    return ca.vertcat(*parts)


# --------------------------------------------------------------------------
# Residual of the BVP
# --------------------------------------------------------------------------


def extended(y12):
    """y (12) padded with the two integrals (zero) to the 14 entries of the arc functions."""
    return ca.vertcat(y12, ca.MX.zeros(cond.NY - NXL))


TOUCHES = tuple(TOUCH_KINDS.values())
"""Event kinds of touch points: of a velocity bound and of an angle bound (two conditions each)."""

JUMPS = ("entry", TOUCH_SWITCH) + TOUCHES
"""Events at which the adjoints jump, lambda+ = lambda- - nu dS/dx, with nu an unknown of the BVP."""


def angle_entry(event: Event) -> bool:
    """True at the entry of an angle-bound arc (two jump multipliers)."""
    return event.kind == "entry" and event.after.kind == "angle-bound"


def multipliers(event: Event) -> int:
    """Jump multipliers of an event: 2 at an angle-bound entry, 1 at other entries and touch points."""
    return 2 if angle_entry(event) else int(event.kind in JUMPS)


def velocity_on_bound(problem: Problem, joint: int, side: int, x):
    """qd_joint - side qd_joint,max (joint 0-based): zero where the velocity is on its bound."""
    return x[3 + joint] - side * problem.qd_max[joint]


def tangency(problem: Problem, event: Event, x) -> list:
    """The tangency conditions at the entry of a state constraint arc: qd_i = +-qd_i,max (velocity,
    first order), q_i = +-q_i,max and qd_i = 0 (angle, second order: S = S^(1) = 0)."""
    j = event.joint - 1
    if angle_entry(event):
        return [x[j] - event.after.side * problem.q_max[j], x[3 + j]]
    return [velocity_on_bound(problem, j, event.after.side, x)]


def touch_conditions(problem: Problem, event: Event, x, xdot) -> list:
    """The two interior point conditions S = S^(1) = 0 of a touch point from the state x and its
    rate xdot (on the arc before it): qd_i = +-qd_i,max and qdd_i = 0 for a velocity bound
    ('touch'), q_i = +-q_i,max and qd_i = 0 for an angle bound ('angle-touch', second order)."""
    j = event.joint - 1
    if event.kind == "touch":
        return [velocity_on_bound(problem, j, event.side, x), xdot[3 + j]]
    if event.kind == "angle-touch":
        return [x[j] - event.side * problem.q_max[j], x[3 + j]]
    raise ValueError(f"not a touch point: {event.kind!r}")


def touch_switch_conditions(problem: Problem, event: Event, law_before: tuple, law_after: tuple, y_minus,
                            y_plus) -> list:
    """The two conditions of a touch-switch (:data:`~r3lib.indirect.structure.TOUCH_SWITCH`) of
    joint i at t_s, with its time and the jump nu as unknowns: qd_i(t_s) = +-qd_i,max, and H
    continuous across the jump of lambda_qd,i and the switch of u_i (extended ``y``):

        H(t_s+) - H(t_s-) = W_i(t_s-) (u_i+ - u_i-) - nu dS/dqd_i qdd_i(t_s+) = 0,

    which replaces both the tangency qdd_i = 0 of a touch point (qdd_i changes sign at t_s) and
    W~_i = 0 of a switch (W~_i changes sign through the jump)."""
    j = event.joint - 1
    h_minus = cond.arc_functions(problem, law_before).hamiltonian(y_minus)
    h_plus = cond.arc_functions(problem, law_after).hamiltonian(y_plus)
    return [velocity_on_bound(problem, j, event.side, y_minus), h_plus - h_minus]


def _junction_residuals(problem: Problem, event: Event, law_before: tuple, law_after: tuple, y_minus, y_plus):
    """Conditions of one switching point from y(t-) and y(t+) (after the entry jump).

    Minimum time (H linear in u): tangency (:func:`tangency`, two conditions for an angle
    bound) and W~_i(t_e-) = 0 at an entry, eta_i(t_x-) = 0 at an exit, W~_j = 0 at a switch.  Energy and power (H
    strictly convex in u, :func:`conditions.regular_hamiltonian`): the control
    u_j is continuous at every junction of joint j, plus tangency at an entry
    (:func:`conditions.control_continuity`).  Each is the continuity of H.
    """
    j = event.joint - 1
    y_minus, y_plus = extended(y_minus), extended(y_plus)
    if event.kind == TOUCH_SWITCH:
        return touch_switch_conditions(problem, event, law_before, law_after, y_minus, y_plus)
    if event.kind in TOUCHES:  # S = S^(1) = 0 (H continuous across the jump)
        return touch_conditions(problem, event, y_minus, cond.arc_functions(problem, law_before).rhs(y_minus))
    tangent = tangency(problem, event, y_minus) if event.kind == "entry" else []  # S = S^(1) = 0 at an angle entry
    if cond.regular_hamiltonian(problem.objective):
        return tangent + [cond.control_continuity(problem, law_before, law_after, j, y_minus, y_plus)]
    if event.kind == "singular-entry":  # W~_j = dW~_j/dt = 0 (the exit of a singular arc has no condition)
        phi0, phi1, _ = cond.singular_functions(problem, law_after)(y_plus)
        k = cond.singular_joints(law_after).index(j)
        return [phi0[k], phi1[k]]
    if event.kind == "singular-exit":
        return []
    if event.kind == "entry" and event.before.kind == "singular":  # W~_j = 0 already holds on the singular arc
        return tangent
    af = cond.arc_functions(problem, law_before)
    held = held_junction(problem, event, law_before, law_after, af, y_minus, tangent)
    if held is not None:
        return held
    if event.kind == "exit":
        _, eta = af.controls(y_minus)
        if event.after.kind == "singular":  # W~_j = 0 by continuity; dW~_j/dt = 0 starts the singular arc
            _, phi1, _ = cond.singular_functions(problem, law_after)(y_plus)
            return [eta[j], phi1[cond.singular_joints(law_after).index(j)]]
        return [eta[j]]
    _, w_tilde = af.switching(y_minus)
    return tangent + [w_tilde[j]]


def _entry_jump(event: Event, y_minus, nus):
    """y(t+) at an entry or touch point: lambda(t+) = lambda(t-) - nu dS/dx (BDD): on lambda_{3+i}
    for a velocity bound, on lambda_i at the touch point of an angle bound; at the entry of an
    angle-bound arc -nu1 grad_x S_i - nu2 grad_x S_i^(1).  ``nus``: the event's multipliers."""
    kind = "angle" if event.kind == "angle-touch" else "velocity"
    if angle_entry(event):
        jump = cond.angle_entry_jump(event.joint - 1, y_minus[: cond.NX], nus[0], nus[1])
    else:
        jump = cond.entry_jump(kind, event.joint - 1, y_minus[: cond.NX], nus[0])
    return y_minus + ca.vertcat(ca.MX.zeros(cond.NX), jump)


def build_residual(problem: Problem, layout: Layout, cvodes: CvodesOptions = CvodesOptions()) -> ca.Function:
    """The residual F(z) of the BVP as a CasADi Function (matching, junction, terminal conditions)."""
    compile_laws(problem, [seg.law for seg in layout.segments], stiff=cvodes.stiff)  # gcc in parallel on a cold cache
    z = ca.MX.sym("z", layout.size)
    lengths = z[layout.lengths]
    nus = z[layout.nus]
    events = layout.structure.events
    laws = layout.structure.interval_laws()
    y = ca.vertcat(ca.DM(problem.x0[: cond.NX]), z[:6])
    res = []
    for s, seg in enumerate(layout.segments):
        integrator = segment_integrator(problem, seg.law, seg.fraction, cvodes)
        y_end = integrator(x0=y, p=lengths[seg.interval])["xf"]
        last_of_interval = s + 1 == layout.n_segments or layout.segments[s + 1].interval != seg.interval
        if last_of_interval and seg.interval < len(events):
            event = events[seg.interval]
            first = layout.entries.index(seg.interval) if event.kind in JUMPS else 0
            y_plus = (_entry_jump(event, y_end, nus[first : first + multipliers(event)])
                      if event.kind in JUMPS else y_end)
            res += _junction_residuals(problem, event, laws[seg.interval], laws[seg.interval + 1], y_end, y_plus)
            change = cruise_change(laws, seg.interval)
            if change == "entry":  # lambda_F(t1-) = 0 (the free joints' states at t1 are free)
                res += [y_end[cond.NX + i] for i in cruise_slots(laws[seg.interval + 1])]
            elif change == "exit":  # x_F(t2+) are unknowns, lambda_F(t2+) = 0 (but for entries, below)
                slots = cruise_slots(laws[seg.interval])
                y_plus = _with_slots(y_plus, slots + [cond.NX + i for i in slots],
                                     _cruise_exit_values(problem, laws[seg.interval + 1], slots,
                                                         z[layout.cruise_end(seg.interval)]))
            y_end = y_plus
        if s + 1 < layout.n_segments:
            y = z[layout.node(s + 1)]
            res.append(y_end - y)
    res.append(y_end[: cond.NX] - ca.DM(problem.xf[: cond.NX]))
    if problem.free_tf:
        res.append(cond.arc_functions(problem, laws[-1]).hamiltonian(extended(y_end)) + 1)
    else:
        res.append(ca.sum1(lengths) - problem.tf)
    return ca.Function("bvp", [z], [ca.vertcat(*res)], ["z"], ["F"])
