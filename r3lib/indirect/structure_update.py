"""Structure updates from a rejected shooting solution (issue 12).

The BVP of a wrong switching structure may still converge.  Its solution then violates a
necessary condition that the verification checks (:mod:`r3lib.indirect.verification`): the sign
of a switching function on a bang arc (eq. 24), eta >= 0, or a bound between the nodes.  The
adjoints of that solution are far more accurate than the collocation's estimates, so the
structure is read again from its dense trajectory (:func:`trajectory_sample`), with the control
the minimum principle gives for those adjoints wherever a joint is off its state constraints,
singular arcs and cruises: u_i = -u_max sign W_i for minimum time (eq. 22), the clipped stationary
control for the regularized problem.  The BVP is solved again from that trajectory
(:func:`guess_from_solution`), up to :data:`STRUCTURE_UPDATES` times (:func:`verified`).  Where
Newton stops close to a solution without converging (:data:`LAST_ITERATE_RESIDUAL`), its last
iterate is read the same way (:func:`shoot_and_update`); that iterate itself is never a result.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ConvergenceError, EmptyArcError, StructureError
from ..problem import Problem
from .bvp import make_layout
from .guess import cruise_guess
from .held import with_held_excess
from .newton import NewtonOptions
from .reader import Tolerances, read_structure
from .solution import ShootingSolution, last_iterate, shoot
from .structure import Arc, Structure, Touch
from .verification import VERIFICATION_TOLERANCES, failed_checks, relative_excesses, relative_switching

KEPT_ARCS = ("velocity-bound", "angle-bound", "singular", "cruise", "held", "holding")
"""Arcs on which a joint's control is not given by the sign (or the clipped value) of its own
switching function: the boundary controls of the state constraints, the singular control,
the second criterion's free motion on a cruise, and a held bound's two controls.  The sample keeps the trajectory's control there."""

LAST_ITERATE_RESIDUAL = 1e-6
"""The largest residual (max norm) of a failed Newton's last iterate that :func:`shoot_and_update`
reads a structure from: farther from a solution its adjoints say little.  The one maneuver of
``benchmarks/maneuvers.py`` (seed 1) certified this way stopped after 40 iterations at 1.9e-13,
its correction no longer shrinking; of the 26 damped Newtons that failed in that benchmark's
uncertified outcomes (0.2.5 without this limit), 3 stopped below 1e-6 and half above 0.3."""

STRUCTURE_UPDATES = 4
"""Times the structure is read again from a rejected solution (:func:`verified`)."""


@dataclass(frozen=True)
class TrajectorySample:
    """A shooting trajectory in the shape the structure reader reads (t, x, u, tf, problem, and the
    switching functions W at u = 0 that its cruise test uses)."""

    problem: Problem
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    tf: float
    w: np.ndarray

    def switching_functions(self) -> np.ndarray:
        """W at the samples, (n, 3): what a collocation solution's estimates are to the reader."""
        return self.w


def trajectory_sample(sol: ShootingSolution, epsilon: float | None = None) -> TrajectorySample:
    """The dense trajectory of ``sol`` with, off the arcs of :data:`KEPT_ARCS`, the control that
    minimizes H for its adjoints: -W_i / max(2 epsilon, |W_i| / u_max), W_i = dH/du_i at u_i = 0 with
    the multipliers eta held (what the control would be without the structure's arcs), which is
    -u_max sign W_i for minimum time (epsilon 0); one value per time (the later one at a
    junction).  With ``epsilon`` the clipped control is that of another weight of the regularized
    problem, the adjoints held: a prediction for a nearby epsilon.

    Where that control goes from one bound to the other between two samples (a transition
    shorter than the sampling), a sample is added at the zero of W_i, linearly interpolated, so
    that the reader sees the switch (or the short free arc) between the two saturated ones."""
    problem, traj, structure = sol.problem, sol.trajectory, sol.structure
    t, keep = np.unique(traj.t[::-1], return_index=True)
    keep = len(traj.t) - 1 - keep  # the last occurrence of each time
    y, u_arc = traj.y[keep, :6], traj.u[keep]
    weight = problem.epsilon or 0.0
    # dH/du at u = 0 with the multipliers eta held: W~ = dH/du at u, minus the 2 epsilon u of H's quadratic term
    w = traj.W_tilde[keep] - 2 * weight * u_arc
    free = _off_kept_arcs(structure, t)
    eps = weight if epsilon is None else float(epsilon)
    stationary = _clipped(w, eps, problem.umax)
    flips = (np.abs(stationary[:-1]) >= problem.umax) & (stationary[:-1] * stationary[1:] < 0) & free[:-1] & free[1:]
    extra = [t[k] + (t[k + 1] - t[k]) * w[k, j] / (w[k, j] - w[k + 1, j]) for k, j in zip(*np.nonzero(flips))]
    if extra:
        t_new = np.unique(np.concatenate([t, extra]))
        y, w, u_arc = (np.column_stack([np.interp(t_new, t, a[:, i]) for i in range(a.shape[1])])
                       for a in (y, w, u_arc))
        free = _off_kept_arcs(structure, t_new)
        t, stationary = t_new, _clipped(w, eps, problem.umax)
    return TrajectorySample(problem, t, y, np.where(free, stationary, u_arc), float(sol.tf), w)


def _off_kept_arcs(structure: Structure, t: np.ndarray) -> np.ndarray:
    """(len(t), 3): whether joint j is off the arcs of :data:`KEPT_ARCS` at each time."""
    return np.array([[structure.arc_at(j + 1, tk).kind not in KEPT_ARCS for j in range(3)] for tk in t])


def _clipped(w: np.ndarray, epsilon: float, umax: float) -> np.ndarray:
    """-W / max(2 epsilon, |W| / u_max) (eqs. 22, 26 with c_i = epsilon); -u_max sign W for epsilon 0."""
    if epsilon == 0:
        return -umax * np.sign(w)
    return -w / np.maximum(2 * epsilon, np.abs(w) / umax)


def guess_from_solution(problem: Problem, structure: Structure, sol: ShootingSolution, nodes: int) -> np.ndarray:
    """z for ``structure`` from a shooting solution of the same or a nearby problem: node values from
    its dense trajectory (states and BDD adjoints), lengths from the structure, nu = eta(t_e), and on
    a cruise the free joints' states at its exit and the nodes inside it as from a collocation
    (:func:`~r3lib.indirect.guess.cruise_guess`)."""
    layout = make_layout(problem, structure, nodes)
    traj = sol.trajectory
    lengths = np.diff([0.0] + structure.switching_times + [structure.tf])
    times = layout.node_times(lengths)
    z = np.zeros(layout.size)
    z[:6] = traj.y[0, 6:12]
    for s in range(1, layout.n_segments):
        z[layout.node(s)] = [np.interp(times[s], traj.t, traj.y[:, i]) for i in range(12)]
    z[layout.lengths] = lengths
    events = structure.events
    for n, i in enumerate(layout.entries):
        z[layout.nus][n] = np.interp(events[i].time, traj.t, traj.eta[:, events[i].joint - 1])
    for i in layout.cruises:
        cruise_guess(problem, layout, sol, (traj.y[:, 6:12], traj.eta), z, i, times)
    return z


def verified(problem: Problem, trial: ShootingSolution, nodes: int, options: NewtonOptions = NewtonOptions(),
             tolerances: Tolerances | None = None) -> ShootingSolution:
    """``trial`` if it verifies; else the solution with the structure read again (with
    ``tolerances``) from the trial, up to :data:`STRUCTURE_UPDATES` times, until it reads the arcs
    it was read from or Newton fails.  ``trial`` may be the last iterate of a Newton that did not
    converge (:func:`~r3lib.indirect.solution.last_iterate`): it is only read from, never returned.
    Where reading again fails or gives the same arcs, :func:`with_cruise_edges` is tried last.
    Raises StructureError naming the first trial's failed checks and what each update gave."""
    tol = tolerances or Tolerances()
    head = ("the BVP converged, but the solution violates the necessary conditions (wrong switching structure?): "
            if _converged(trial) else "")
    failed = [_failures(problem, trial)] if head else []
    for update in range(1, STRUCTURE_UPDATES + 1):
        if trial.certified:
            return trial
        why = ""
        try:
            structure = with_touch(trial) or with_split_singular(trial) or with_held_excess(trial) or \
                without_slivers(read_structure(trajectory_sample(trial), tol))
        except StructureError as err:
            structure, why = None, f"the structure cannot be read again from it: {err}"
        if structure is None or arc_kinds(structure) == arc_kinds(trial.structure):
            structure = with_cruise_edges(trial)  # the last resort, where reading again gives nothing new
            if structure is None:
                failed += [why] if why else []
                break  # (the same arcs again: the BVP would return the same solution)
        try:
            trial = shoot_trial(problem, structure, lambda s, n, prev=trial: guess_from_solution(problem, s, prev, n),
                                lambda s: max(nodes, s.ns + 2), options)
        except ConvergenceError as err:
            failed.append(f"updated structure {update}: {err}")
            break
        failed.append(f"updated structure {update}: {_failures(problem, trial)}")
    if trial.certified:
        return trial
    raise StructureError(head + "; ".join(failed))


TOUCH_EXCESS = 0.02
"""The largest relative excess of a velocity over its bound, on a bang arc, that :func:`with_touch`
reads as a missing touch point (farther beyond it the motion is far from one)."""


def with_touch(trial: ShootingSolution) -> Structure | None:
    """The trial's structure with a velocity touch point added where its dense trajectory exceeds
    a velocity bound the most, if that excess is the only bound that fails, lies below
    :data:`TOUCH_EXCESS` and falls on a bang arc of that joint away from its touch points; where the
    excess spans a switch of that joint's control (qd peaks at the switch), a short velocity-bound arc
    over the excess instead; else None.  The collocation's qd peaks below the bound there (its grid
    points miss it), and the samples of the trial may show spurious slivers of bang arcs where a
    switching function starts from zero at a junction."""
    problem, traj, structure = trial.problem, trial.trajectory, trial.structure
    if problem.qd_max is None or problem.objective != "time":
        return None
    excesses = relative_excesses(problem, traj)
    ratio, others = excesses.pop("qd"), list(excesses.values())
    k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
    t, tol = float(traj.t[k]), VERIFICATION_TOLERANCES["bound_violation"]
    if not tol < ratio[k, j] < TOUCH_EXCESS or any(np.max(v) > tol for v in others) \
            or structure.arc_at(j + 1, t).kind != "control-bound" \
            or any(s.joint == j + 1 and abs(s.time - t) < 1e-6 * structure.tf for s in structure.touches):
        return None
    side, (lo, hi) = int(np.sign(traj.y[k, 3 + j])), _run_around(ratio[:, j] > 0, int(k))
    t_a, t_b = (_crossing(traj.t, ratio[:, j], m, m + 1) for m in (max(lo - 1, 0), min(hi, len(traj.t) - 2)))
    joint_arcs = structure.joint_arcs(j + 1)
    switch = next((n for n, (a, b) in enumerate(zip(joint_arcs[:-1], joint_arcs[1:]))
                   if a.kind == b.kind == "control-bound" and t_a < a.end < t_b), None)
    try:
        if switch is None:
            touch = Touch(int(j) + 1, t, side, "velocity")
            return Structure(structure.arcs, structure.tf, structure.objective, touches=structure.touches + (touch,))
        before, after = joint_arcs[switch], joint_arcs[switch + 1]
        arcs = [a for a in structure.arcs if a not in (before, after)] + \
            [replace(before, end=t_a), Arc("velocity-bound", int(j) + 1, t_a, t_b, side), replace(after, start=t_b)]
        return Structure(tuple(arcs), structure.tf, structure.objective, touches=structure.touches)
    except (StructureError, ValueError):
        return None


def with_cruise_edges(trial: ShootingSolution) -> Structure | None:
    """The trial's structure with a short bang arc of the other side where a free joint's bang arc
    next to a cruise starts (ends) with W~_j of the wrong sign for it (W~_j side > 0, eq. 24), from
    the cruise's end to the point where W~_j takes the right sign; None where no such arc is needed.

    By (C1) lambda_F = 0 at the cruise's ends, so W~_j leaves zero there, and it may leave it on the
    side of the other bound for a millisecond before it crosses zero: benchmark maneuver 52, where
    joint 3 needs 0.6 ms of -u_max before the cruise and 1.3 ms of +u_max after it.  Newton then
    finds the short arc's end.  :func:`verified` tries it last, where reading the structure again
    gives nothing new."""
    traj, structure = trial.trajectory, trial.structure
    tol, arcs = VERIFICATION_TOLERANCES["switching_sign_violation"], list(structure.arcs)
    for cruise in (a for a in structure.arcs if a.kind == "cruise"):
        joint = structure.joint_arcs(cruise.joint)
        k = joint.index(cruise)
        w = relative_switching(traj, cruise.joint - 1)
        for bang, before in ((joint[k - 1] if k else None, True), (joint[k + 1] if k + 1 < len(joint) else None, False)):
            if bang is None or bang.kind != "control-bound":
                continue
            on = np.flatnonzero((traj.t > bang.start) & (traj.t < bang.end) & (np.abs(w) > tol))
            order = on[::-1] if before else on  # from the cruise's end outwards
            wrong = np.cumprod(w[order] * bang.side > tol).astype(bool)
            if not wrong.any() or wrong.all():
                continue
            edge = float(traj.t[order[int(np.argmin(wrong))]])  # the first point of the right sign
            short = Arc("control-bound", cruise.joint, *((edge, bang.end) if before else (bang.start, edge)), -bang.side)
            arcs.remove(bang)
            arcs += [short, replace(bang, end=edge) if before else replace(bang, start=edge)]
    return _with_arcs(structure, arcs, None)


SLIVER = 1e-3
"""A bang arc shorter than this share of tf, between an arc on which the joint's switching function
vanishes and a bang arc of the other side, is a sliver of the sampling (:func:`without_slivers`)."""


def without_slivers(structure: Structure) -> Structure:
    """``structure`` with each sliver (:data:`SLIVER`) merged into its neighbouring bang arc.

    Where a joint leaves a kept arc (:data:`KEPT_ARCS`: W~_j = 0 on it), its switching function
    starts from zero, and the sample's control -u_max sign W~_j (:func:`trajectory_sample`) may take
    the wrong sign for a few points before the bang arc that follows; and so before an entry.  The
    reader then reads a bang arc of a fraction of a millisecond, on which Newton fails (maneuver 17
    of ``benchmarks/maneuvers.py``: 0.15 ms of u1 = -u_max after a singular exit)."""
    arcs = list(structure.arcs)
    for j in (1, 2, 3):
        joint = structure.joint_arcs(j)
        for k, arc in enumerate(joint):
            if arc.kind != "control-bound" or arc.end - arc.start >= SLIVER * structure.tf:
                continue
            before, after = (joint[k - 1] if k else None), (joint[k + 1] if k + 1 < len(joint) else None)
            for kept, bang, merged in ((before, after, lambda b: replace(b, start=arc.start)),
                                       (after, before, lambda b: replace(b, end=arc.end))):
                if arc in arcs and kept is not None and kept.kind in KEPT_ARCS and bang is not None and \
                        bang.kind == "control-bound" and bang.side == -arc.side and bang in arcs:
                    arcs.remove(arc)
                    arcs.remove(bang)
                    arcs.append(merged(bang))
                    break
    return _with_arcs(structure, arcs, structure)


def _with_arcs(structure: Structure, arcs: list[Arc], otherwise):
    """``structure`` with ``arcs`` instead of its own (its touch points kept), or ``otherwise``
    where nothing changed or the arcs do not form a structure."""
    if len(arcs) == len(structure.arcs):
        return otherwise
    try:
        return Structure(tuple(arcs), structure.tf, structure.objective, touches=structure.touches)
    except (StructureError, ValueError):
        return otherwise


SPLIT_HALF_WIDTH = 0.0075
"""Half the length of the bang arc that :func:`with_split_singular` puts across a junction, as a
share of tf (Newton then finds its ends: 0.005 s each side of the junctions of maneuver 27 of
``benchmarks/maneuvers.py``, tf = 0.786 s)."""

SPLIT_SLOPE = 1e-3
"""The jump of dW~_s/dt at another joint's junction, relative to max |W~_s| / tf, above which
:func:`with_split_singular` splits the singular arc of joint s there (a junction that leaves
dW~_s/dt continuous changes it by the integration error only)."""


def with_split_singular(trial: ShootingSolution) -> Structure | None:
    """The trial's structure with each singular arc split by a short bang arc across the junctions
    of other joints inside it at which dW~_s/dt jumps (minimum time, where the trial fails the
    singular arcs' check W~_s = 0); else None.

    On a singular arc of joint s, W~_s = dW~_s/dt = 0 (the singular control keeps d2W~_s/dt2 = 0).
    At the entry or exit of another joint's velocity bound the multiplier eta of that bound enters or
    leaves W~_s, and dW~_s/dt jumps by a term in deta/dt: the singular arc cannot go on through such
    a junction, and W~_s drifts away from zero after it.  The bang arc's side is the sign of the
    jump, a rule found on maneuver 27 of ``benchmarks/maneuvers.py``, where the other sides at its
    first two junctions do not converge; the verification judges the result.  Its ends are Newton's
    to find (:data:`SPLIT_HALF_WIDTH`)."""
    problem, traj, structure = trial.problem, trial.trajectory, trial.structure
    if problem.objective != "time" or trial.verification.get("singular_switching", 0.0) <= \
            VERIFICATION_TOLERANCES["singular_switching"]:
        return None
    arcs, half = list(structure.arcs), SPLIT_HALF_WIDTH * structure.tf
    for n, event in enumerate(structure.events):
        arc = next((a for a in arcs if a.kind == "singular" and a.joint != event.joint
                    and a.start + half < event.time < a.end - half), None)
        side = None if arc is None else _slope_jump_side(traj, arc.joint - 1, n, structure.tf)
        if side is not None:
            arcs.remove(arc)
            arcs += [replace(arc, end=event.time - half), Arc("control-bound", arc.joint, event.time - half,
                                                              event.time + half, side),
                     replace(arc, start=event.time + half)]
    return _with_arcs(structure, arcs, None)


def _slope_jump_side(traj, s: int, n: int, tf: float) -> int | None:
    """The sign of the jump of dW~_s/dt at event n (from straight lines through the last and the
    first 4 samples of the intervals before and after it), or None where it is below
    :data:`SPLIT_SLOPE`."""
    w = traj.W_tilde[:, s]
    slopes = []
    for interval, part in ((n, slice(-4, None)), (n + 1, slice(None, 4))):
        rows = np.flatnonzero(traj.interval == interval)[part]
        if len(rows) < 2:
            return None
        slopes.append(np.polyfit(traj.t[rows], w[rows], 1)[0])
    jump = slopes[1] - slopes[0]
    return int(np.sign(jump)) if abs(jump) * tf > SPLIT_SLOPE * (np.max(np.abs(w)) or 1.0) else None


def _crossing(t: np.ndarray, r: np.ndarray, m: int, n: int) -> float:
    """Where r, linear between samples m and n, crosses zero (t[m] if it does not)."""
    return float(t[m] + (t[n] - t[m]) * r[m] / (r[m] - r[n])) if r[m] * r[n] < 0 else float(t[m])


def _run_around(mask: np.ndarray, k: int) -> tuple[int, int]:
    """The first and last index of the run of True in ``mask`` that holds index k."""
    lo, hi = k, k
    while lo > 0 and mask[lo - 1]:
        lo -= 1
    while hi + 1 < len(mask) and mask[hi + 1]:
        hi += 1
    return lo, hi


def _converged(sol: ShootingSolution) -> bool:
    """False for the last iterate of a Newton that did not converge (:func:`~r3lib.indirect.solution.last_iterate`)."""
    return sol.verification.get("newton_converged", True)


def _failures(problem: Problem, sol: ShootingSolution) -> str:
    """The failed checks of a rejected solution, in words."""
    return "; ".join(failed_checks(problem, sol.verification, sol.trajectory)) or "verified"


def shoot_trial(problem: Problem, structure: Structure, guess_of, nodes_of, options: NewtonOptions) -> ShootingSolution:
    """The unchecked shooting solution of ``structure`` (``guess_of(structure, nodes)`` its guess,
    ``nodes_of(structure)`` its node count), shot again without the arcs Newton shrinks to zero
    length (:meth:`~r3lib.indirect.structure.Structure.without_empty_arcs`) until none does.
    Raises StructureError where such arcs cannot be dropped, ConvergenceError where Newton fails."""
    while True:  # each round drops an arc, so it ends
        n = nodes_of(structure)
        try:
            return shoot(problem, structure, guess_of(structure, n), nodes=n, options=options, check=False)
        except EmptyArcError as err:
            if err.structure is None:
                raise
            structure = err.structure


def arc_kinds(structure: Structure) -> list[tuple]:
    """The structure's arcs and touch points without their times: (joint, kind, side) of each."""
    return [(a.joint, a.kind, a.side) for a in structure.arcs] + [(s.joint, s.kind, s.side) for s in structure.touches]


def shoot_and_update(problem: Problem, structure: Structure, guess, nodes: int = 15,
                     options: NewtonOptions = NewtonOptions(), tolerances: Tolerances | None = None) -> ShootingSolution:
    """The certified shooting solution of ``structure`` (``guess`` a collocation solution), or of a
    structure read again from its rejected solution (:func:`verified`), or from the last iterate
    where Newton does not converge but its residual is below :data:`LAST_ITERATE_RESIDUAL`.  Raises
    StructureError or ConvergenceError (with the update's outcome after Newton's message)."""
    try:
        trial = shoot_trial(problem, structure, lambda s, n: guess, lambda s: nodes, options)
    except ConvergenceError as err:
        history = err.diagnostics.get("history", [])
        if not history or history[-1].residual > LAST_ITERATE_RESIDUAL:
            raise
        trial = last_iterate(problem, structure, err, nodes)
        if trial is None:
            raise
        try:
            return verified(problem, trial, nodes, options, tolerances)
        except StructureError as update:  # verified turns the updates' Newton failures into its message
            raise ConvergenceError(f"{err}; read again from the last iterate: {update}", err.diagnostics) from err
    return verified(problem, trial, nodes, options, tolerances)
