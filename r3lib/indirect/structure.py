"""The switching structure of an optimal motion (paper sec. 3.4, Table 2, Fig. 4).

A :class:`Structure` is, per joint, a sequence of arcs covering [0, tf]:
``control-bound`` (u_j = +-u_max), ``velocity-bound`` (qd_j on its bound,
eq. 11), ``angle-bound`` (q_j on its bound, eq. 10), ``free`` (u_j strictly
inside its bounds, energy and power objectives), ``singular`` (u_j inside its
bounds, minimum time), ``cruise`` (minimum time: u_j left free by the minimum time while
another joint rides its velocity bound, and chosen by the second criterion of
:mod:`r3lib.indirect.cruise`), or ``held`` and ``holding`` (minimum time: qd_i on its bound with
u_i saturated, the bound kept by the control of another joint k on its ``holding`` arc,
:mod:`r3lib.indirect.held`).  The junctions between
consecutive arcs of a joint are the switching points: *entry* and *exit* of a
state constraint and bang-bang *switch* of a control (or a free control reaching its bound).

A velocity bound (first order) or an angle bound (second order) touched at one instant
(minimum time) is a :class:`Touch`, an event with the same control law on both sides:
kind 'touch' (velocity) or 'angle-touch'.  A velocity touch point at the instant where the joint's
control switches between its bounds is one event, a 'touch-switch' (:data:`TOUCH_SWITCH`).
:mod:`r3lib.indirect.reader` reads a structure off a collocation solution.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace


from ..errors import StructureError

ARC_KINDS = ("control-bound", "velocity-bound", "angle-bound", "free", "clipped", "singular", "cruise", "held",
             "holding")
"""Kinds of arcs (a joint is on exactly one at any time).  A ``clipped`` arc follows the
clip law of :mod:`r3lib.indirect.conditions` (the stationary control clipped to the
bound): its free and saturated parts are not told apart (:mod:`r3lib.indirect.clip_law`).  On a ``singular``
arc of a minimum-time motion the switching function of u_j vanishes on an interval and u_j lies
inside its bounds (:func:`r3lib.indirect.conditions.singular_derivatives`).  A ``cruise`` arc of
u_j spans exactly a velocity-bound arc of another joint (the cruising joint), over which all
three switching functions vanish (:mod:`r3lib.indirect.cruise`); its junctions are those of the
cruising joint's velocity bound, not events of their own.  On a ``held`` arc of joint i, qd_i is on
its bound (``side``) and u_i = ``control_side`` u_max, and a ``holding`` arc of another joint spans
it: that joint's control keeps qdd_i = 0 (:mod:`r3lib.indirect.held`); the holding arc's junctions
are the held arc's."""

_LAW_OF_KIND = {"control-bound": "bang", "velocity-bound": "velocity", "angle-bound": "angle", "free": "stationary",
                "clipped": "clip", "singular": "singular", "cruise": "cruise", "held": "held",
                "holding": "holding"}

_UNSIDED = ("free", "clipped", "singular", "cruise", "holding")

STATE_ARCS = ("velocity-bound", "angle-bound", "held")
"""Arcs on which the joint's own state constraint is active."""

_SIGN = {1: "+", -1: "-"}


@dataclass(frozen=True)
class Arc:
    """One arc of joint ``joint`` (1..3) on [start, end]; ``side`` is +1 (upper
    bound / +u_max) or -1 (lower / -u_max), 0 for a free arc; ``control_side`` the side of
    the saturated control on a ``held`` arc (0 on every other), and ``switched`` whether it
    starts (ends) with a switch of the controls at a hold (release) rather than with a control
    reaching its bound (:mod:`r3lib.indirect.held`)."""

    kind: str
    joint: int
    start: float
    end: float
    side: int
    control_side: int = 0
    switched: tuple[bool, bool] = (False, False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", float(self.start))
        object.__setattr__(self, "end", float(self.end))
        object.__setattr__(self, "side", int(self.side))
        object.__setattr__(self, "control_side", int(self.control_side))
        object.__setattr__(self, "switched", tuple(bool(v) for v in self.switched))
        if self.kind not in ARC_KINDS:
            raise ValueError(f"arc kind must be one of {ARC_KINDS}, got {self.kind!r}")
        if self.joint not in (1, 2, 3):
            raise ValueError(f"joint must be 1, 2 or 3, got {self.joint!r}")
        if not self.start < self.end:
            raise ValueError(f"an arc needs start < end, got [{self.start}, {self.end}]")
        if (self.side == 0) != (self.kind in _UNSIDED) or self.side not in (-1, 0, 1):
            raise ValueError(f"side must be +-1 for a {self.kind} arc and 0 for a free, clipped, singular, cruise or "
                             f"holding one, got {self.side!r}")
        if (self.kind == "held") != (self.control_side in (-1, 1)) or self.control_side not in (-1, 0, 1):
            raise ValueError(f"control_side must be +-1 for a held arc and 0 for a {self.kind} one, "
                             f"got {self.control_side!r}")

    @property
    def law(self) -> str:
        """The control law of :mod:`r3lib.indirect.conditions` on this arc."""
        base = _LAW_OF_KIND[self.kind]
        return base if self.side == 0 else base + _SIGN[self.side] + _SIGN.get(self.control_side, "")

    def as_dict(self) -> dict:
        out = {"kind": self.kind, "joint": self.joint, "start": self.start, "end": self.end, "side": self.side}
        return out | ({"control_side": self.control_side, "switched": list(self.switched)} if self.kind == "held" else {})


TOUCH_KINDS = {"velocity": "touch", "angle": "angle-touch"}
"""The event kind of a touch point of a velocity bound (S_{3+i}, first order) and of an angle
bound (S_i, second order)."""


TOUCH_SWITCH = "touch-switch"
"""The event of a velocity bound touched where the joint's control switches between its bounds
(u_i = +-u_max before, -+u_max after): qd_i rises to the bound and falls back at once, with a jump
of lambda_qd,i as at a touch point (:func:`r3lib.indirect.bvp.touch_switch_conditions`).  A
:class:`Touch` at the junction of two bang arcs of its joint makes one."""


@dataclass(frozen=True)
class Touch:
    """qd_joint (``kind`` 'velocity', a first order state constraint) or q_joint ('angle', second
    order) touches its bound side * qd_max or side * q_max at the single instant ``time``
    (minimum time); the control law does not change there."""

    joint: int
    time: float
    side: int
    kind: str = "velocity"

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", float(self.time))
        if self.kind not in TOUCH_KINDS:
            raise ValueError(f"a touch point is of kind {tuple(TOUCH_KINDS)}, got {self.kind!r}")

    @property
    def event_kind(self) -> str:
        """'touch' (velocity bound) or 'angle-touch'."""
        return TOUCH_KINDS[self.kind]

    @property
    def variable(self) -> str:
        """'qd2', 'q2', ...: the state that touches its bound."""
        return ("qd" if self.kind == "velocity" else "q") + str(self.joint)

    def as_dict(self) -> dict:
        return {"kind": f"{self.kind}-touch", "joint": self.joint, "time": self.time, "side": self.side}


@dataclass(frozen=True)
class Event:
    """A switching point: ``kind`` 'entry', 'exit', 'switch', 'touch' (of a velocity bound), 'angle-touch',
    'touch-switch' (a velocity touch point at a switch, :data:`TOUCH_SWITCH`),
    'singular-entry', 'singular-exit', 'hold' (qd_i on its bound, u_i reaches u_max and another joint
    takes the bound over) or 'release' (the reverse) of joint ``joint`` (1..3)
    at estimated time ``time``, between arcs ``before`` and ``after`` of that joint (the same
    arc for a touch point)."""

    kind: str
    joint: int
    time: float
    before: Arc
    after: Arc
    side: int = 0  # of the bound, for a touch point


@dataclass(frozen=True)
class Structure:
    """Arcs of the three joints, each sequence covering [0, tf] without gaps, and the touch
    points of velocity and angle bounds."""

    arcs: tuple[Arc, ...]
    tf: float
    objective: str = "time"
    grid_times: tuple[float, ...] = field(default=())
    touches: tuple[Touch, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "arcs", tuple(sorted(self.arcs, key=lambda a: (a.joint, a.start))))
        object.__setattr__(self, "touches", tuple(sorted(self.touches, key=lambda s: s.time)))
        for j in (1, 2, 3):
            _check_joint_sequence(self.joint_arcs(j), self.tf)
        for s in self.touches:
            if not 0 < s.time < self.tf or self.arc_at(s.joint, s.time).kind != "control-bound":
                raise StructureError(f"a touch point of {s.variable} at t = {s.time:g} must lie inside a bang arc")
            before = self.arc_at(s.joint, s.time - 1e-12 * max(1.0, self.tf))
            if before.end == s.time and (before.kind != "control-bound" or s.kind != "velocity"):
                raise StructureError(f"a touch point of {s.variable} at the junction t = {s.time:g} must be a "
                                     "velocity touch point between two bang arcs")
        for arc in self.arcs:
            if arc.kind == "cruise":
                self._check_cruise(arc)
        self._check_holding()

    def _check_cruise(self, arc: Arc) -> None:
        """A ``cruise`` arc needs every other joint on a velocity-bound arc that covers it or on a
        cruise arc over the same interval, at least one riding, one of the riding arcs starting where
        it starts and one ending where it ends (the cruise's entry and exit)."""
        tol = 1e-12 * max(1.0, self.tf)
        others = [self.arc_at(j, 0.5 * (arc.start + arc.end)) for j in (1, 2, 3) if j != arc.joint]
        riding = [a for a in others if a.kind == "velocity-bound" and a.start <= arc.start + tol
                  and a.end >= arc.end - tol]
        cruising = [a for a in others if a.kind == "cruise" and abs(a.start - arc.start) <= tol
                    and abs(a.end - arc.end) <= tol]
        if not riding or len(riding) + len(cruising) != 2 or not any(abs(a.start - arc.start) <= tol for a in riding) \
                or not any(abs(a.end - arc.end) <= tol for a in riding):
            raise StructureError(f"the cruise arc of joint {arc.joint} on [{arc.start:.4g}, {arc.end:.4g}] needs the "
                                 "other joints on velocity-bound arcs over it (one entering where it starts, one "
                                 "leaving where it ends) or on cruise arcs over the same interval")

    def _check_holding(self) -> None:
        """Every ``held`` arc is spanned by exactly one ``holding`` arc of another joint (the same
        start and end), and every holding arc spans a held arc."""
        tol = 1e-12 * max(1.0, self.tf)
        held = [a for a in self.arcs if a.kind == "held"]
        holding = [a for a in self.arcs if a.kind == "holding"]
        pairs = [(a, b) for a in held for b in holding if b.joint != a.joint
                 and abs(a.start - b.start) <= tol and abs(a.end - b.end) <= tol]
        for arc in held + holding:
            if sum(arc in pair for pair in pairs) != 1:
                raise StructureError(f"the {arc.kind} arc of joint {arc.joint} on [{arc.start:.4g}, {arc.end:.4g}] "
                                     "needs exactly one " + ("holding" if arc.kind == "held" else "held") +
                                     " arc of another joint over the same interval")

    def holding_arc(self, arc: Arc) -> Arc:
        """The holding arc of another joint that spans the held ``arc``."""
        return next(b for b in self.arcs if b.kind == "holding" and b.joint != arc.joint
                    and abs(b.start - arc.start) <= 1e-12 * max(1.0, self.tf))

    def holder(self, arc: Arc) -> int:
        """The joint (1..3) whose holding arc spans the held ``arc``."""
        return self.holding_arc(arc).joint

    def arc_at(self, joint: int, t: float) -> Arc:
        """The arc of ``joint`` that contains t (at a junction the later one)."""
        arcs = self.joint_arcs(joint)
        return next((a for a in arcs if a.start <= t < a.end), arcs[-1])

    @classmethod
    def clipped(cls, tf: float, objective: str) -> "Structure":
        """The structure-free structure of J2 or J3: every joint on one clipped arc over [0, tf]."""
        return cls(tuple(Arc("clipped", j, 0.0, tf, 0) for j in (1, 2, 3)), float(tf), objective)

    def joint_arcs(self, joint: int) -> list[Arc]:
        """The arcs of one joint (1..3) in time order."""
        return [a for a in self.arcs if a.joint == joint]

    @property
    def events(self) -> list[Event]:
        """All switching points, sorted by time."""
        out = []
        for j in (1, 2, 3):
            arcs = self.joint_arcs(j)
            out += [Event(_event_kind(a, b), j, b.start, a, b) for a, b in zip(arcs[:-1], arcs[1:])
                    if self._is_event(a, b)]
        switches = {(e.joint, e.time): n for n, e in enumerate(out) if e.kind == "switch"}
        for s in self.touches:
            if (s.joint, s.time) in switches:  # at the junction of two bang arcs (checked on construction)
                n = switches[(s.joint, s.time)]
                out[n] = replace(out[n], kind=TOUCH_SWITCH, side=s.side)
            else:
                arc = self.arc_at(s.joint, s.time)
                out.append(Event(s.event_kind, s.joint, s.time, arc, arc, s.side))
        return sorted(out, key=lambda e: e.time)

    def _is_event(self, before: Arc, after: Arc) -> bool:
        """Whether the junction of two arcs of a joint is an event of its own: a cruise's or a holding
        arc's junctions are the riding or the held joint's events, except a *handover*, where the
        holder goes on its own velocity bound as the held joint leaves its bound (then the holder's
        entry is the event, and the held arc's end is not)."""
        if "cruise" in (before.kind, after.kind) or after.kind == "holding":
            return False
        if before.kind == "holding":
            return after.kind == "velocity-bound"
        if before.kind == "held":
            holder = self.arc_at(self.holder(before), before.end)
            return holder.kind != "velocity-bound"
        return True

    @property
    def switching_times(self) -> list[float]:
        """The switching points, sorted (Table 2)."""
        return [e.time for e in self.events]

    @property
    def has_singular_arcs(self) -> bool:
        """True when some joint has a singular arc (minimum time)."""
        return any(a.kind == "singular" for a in self.arcs)

    @property
    def has_cruise_arcs(self) -> bool:
        """True when some joint has a cruise arc (minimum time, :mod:`r3lib.indirect.cruise`)."""
        return any(a.kind == "cruise" for a in self.arcs)

    @property
    def ns(self) -> int:
        """NS of Table 1, the number of switching points."""
        return len(self.events)

    def law_at(self, t: float) -> tuple[str, str, str]:
        """Control law of each joint at time t (the arc containing t; at a junction the later one)."""
        return tuple(self.arc_at(j, t).law for j in (1, 2, 3))

    def interval_laws(self) -> list[tuple[str, str, str]]:
        """The control laws on the intervals between consecutive switching points."""
        bounds = [0.0] + self.switching_times + [self.tf]
        return [self.law_at(0.5 * (a + b)) for a, b in zip(bounds[:-1], bounds[1:])]

    def _time_map(self, times, tf: float) -> dict[float, float]:
        """Each of the structure's times (0, its switching times, tf) to its new value."""
        times = list(times)
        if len(times) != self.ns:
            raise ValueError(f"need {self.ns} switching times, got {len(times)}")
        old = [0.0] + self.switching_times + [self.tf]
        mapping = dict(zip(old, [0.0] + times + [tf]))
        if len(mapping) != len(old):
            raise ValueError("with_times needs a structure with distinct switching times")
        return mapping

    def _moved_touches(self, mapping: dict[float, float]) -> tuple[Touch, ...]:
        return tuple(Touch(s.joint, mapping[s.time], s.side, s.kind) for s in self.touches)

    def with_times(self, times, tf: float) -> "Structure":
        """The same structure with new (sorted) switching times and final time."""
        mapping = self._time_map(times, tf)
        return Structure(
            tuple(replace(a, start=mapping[a.start], end=mapping[a.end]) for a in self.arcs),
            tf,
            self.objective,
            touches=self._moved_touches(mapping),
        )

    def without_empty_arcs(self, times, tf: float) -> "Structure | None":
        """The structure at new switching times ``times`` and ``tf`` (as :meth:`with_times`) with the
        arcs they shrink to zero length dropped: the next arc of that joint starts where the dropped
        one started, and two arcs of one kind and side that meet are merged.  None where no arc
        shrinks to zero, or what remains is not a structure (Newton may shrink a short arc the
        reader put at a junction: a free joint that goes straight on its velocity bound)."""
        tol = 1e-12 * max(1.0, tf)
        new = self._time_map(times, tf)
        arcs = []
        for j in (1, 2, 3):
            kept: list[Arc] = []
            for arc in self.joint_arcs(j):
                start, end = (kept[-1].end if kept else 0.0), new[arc.end]
                if end - new[arc.start] <= tol:
                    continue
                if kept and (kept[-1].kind, kept[-1].side) == (arc.kind, arc.side):
                    kept[-1] = replace(kept[-1], end=end)
                else:
                    kept.append(replace(arc, start=start, end=end))
            arcs += kept
        if len(arcs) == len(self.arcs):
            return None
        try:
            return Structure(tuple(arcs), tf, self.objective, touches=self._moved_touches(new))
        except (StructureError, ValueError):
            return None

    def as_list(self) -> list[dict]:
        """JSON-able arcs (kind, joint, start, end, side) and touch points (kind, joint, time, side)."""
        return [a.as_dict() for a in self.arcs] + [s.as_dict() for s in self.touches]


def _event_kind(before: Arc, after: Arc) -> str:
    if {before.kind, after.kind} == {"velocity-bound", "held"}:  # the bound stays active; u_i reaches or leaves u_max
        return "hold" if after.kind == "held" else "release"
    if after.kind in STATE_ARCS:
        return "entry"
    if before.kind in STATE_ARCS:
        return "exit"
    if after.kind == "singular":
        return "singular-entry"
    if before.kind == "singular":
        return "singular-exit"
    return "switch"


def _check_joint_sequence(arcs: list[Arc], tf: float) -> None:
    if not arcs:
        raise StructureError("every joint needs at least one arc")
    j = arcs[0].joint
    if abs(arcs[0].start) > 1e-14 or abs(arcs[-1].end - tf) > 1e-12 * max(1.0, tf):
        raise StructureError(f"the arcs of joint {j} must cover [0, tf = {tf:g}]")
    for a, b in zip(arcs[:-1], arcs[1:]):
        if abs(a.end - b.start) > 1e-12 * max(1.0, tf):
            raise StructureError(f"joint {j}: gap or overlap between arcs ending {a.end:g} and starting {b.start:g}")
        if a.kind == b.kind and a.side == b.side:
            raise StructureError(f"joint {j}: two consecutive {a.kind} arcs with the same side at t = {b.start:g}")
        if a.kind in STATE_ARCS and b.kind in STATE_ARCS and "held" not in (a.kind, b.kind):
            raise StructureError(f"joint {j}: state constraint arcs at t = {b.start:g} without an arc in between")
