"""The regularized minimum time J = tf + epsilon * int sum u_i^2, continued epsilon -> 0 (issue 12).

Where a joint does not fix the minimum time, or follows a singular arc, H of
J1 is linear in u and its switching function vanishes on an interval: the
minimum principle does not give that control, and on an arc where a joint does
not fix tf no criterion does.  Adding epsilon times the energy J2 makes H
strictly convex in u (a regular Hamiltonian, as for J2): every control is the
clipped stationary control u_i = -W_i / max(2 epsilon, |W_i| / u_max) off the
state constraints, continuous at every junction, and the BVP is the one of J2
with a free final time (H(tf) = -1).

The limit.  Let V(epsilon) = min (tf + epsilon E) with E = int sum u^2, t_min = V(0)
and E* the least energy among the fastest motions.  Then

    t_min <= tf(epsilon) <= t_min + epsilon (E* - E(epsilon))
          <= t_min + epsilon (3 u_max^2 tf(epsilon) - E(epsilon))               (*)

(the first since the motion is admissible, the second since a fastest motion
of energy E* is a candidate of the regularized problem; |u_i| <= u_max bounds
E*).  So a certified regularized solution brackets t_min, and as epsilon -> 0
its controls tend to the least-energy motion among the fastest ones: the
second criterion that makes the result unique.  The bracket holds for the
global minimum of the regularized problem; like every indirect certificate,
ours shows a solution of the necessary conditions (a local candidate).

The continuation in epsilon runs in the shooting alone: the collocation
cannot resolve the transitions of the bang joints, whose length shrinks with
epsilon.  When the structure of the previous epsilon no longer verifies, it is
read again (:func:`~r3lib.indirect.reader.read_structure`) from the dense
trajectory of the converged but rejected solution, with the clipped stationary
controls on its free arcs (:func:`trajectory_sample`), and solved again.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import ConvergenceError, StructureError
from ..problem import Problem
from .bvp import make_layout
from .newton import NewtonOptions
from .reader import Tolerances, read_structure
from .solution import ShootingSolution, shoot
from .structure import Arc, Structure
from .verification import failed_checks

STATE_ARCS = ("velocity-bound", "angle-bound")
"""Arcs on which a joint's control is the boundary control, not the clipped stationary one."""

STRUCTURE_UPDATES = 4
"""Times the structure is read again from a rejected solution, per continuation step."""


def regularized(problem: Problem, epsilon: float) -> Problem:
    """The regularized minimum-time problem J1 + epsilon J2 of a minimum-time ``problem``."""
    if problem.objective not in ("time", "regularized"):
        raise ValueError(f"regularization applies to the minimum-time objective, not to {problem.objective!r}")
    return problem.with_(objective="regularized", epsilon=float(epsilon))


def bracket(sol: ShootingSolution) -> tuple[float, float]:
    """The interval (*) of the module docstring that contains t_min: (lower, upper = tf(epsilon))."""
    problem = sol.problem
    if problem.objective != "regularized":
        raise ValueError("a bracket of t_min needs a solution of the regularized problem")
    e_max = 3 * problem.umax**2 * sol.tf
    return sol.tf - problem.epsilon * (e_max - float(sol.integrals["energy"])), sol.tf


@dataclass(frozen=True)
class TrajectorySample:
    """A shooting trajectory in the shape the structure reader reads (t, x, u, tf, problem)."""

    problem: Problem
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    tf: float


def trajectory_sample(sol: ShootingSolution, epsilon: float | None = None) -> TrajectorySample:
    """The dense trajectory of ``sol`` with, off the joint's own state constraints, the clipped
    stationary control -W_i / max(2 epsilon, |W_i| / u_max) of the regularized H, W_i = dH/du_i at
    u_i = 0 with the multipliers eta held (what the control would be without the structure's
    arcs), and one value per time (the later one at a junction).  With ``epsilon`` the clipped
    control is that of another weight, the adjoints held: a prediction for a nearby epsilon.

    Where that control goes from one bound to the other between two samples (a transition
    shorter than the sampling), a sample is added at the zero of W_i, linearly interpolated, so
    that the reader sees the short free arc between the two saturated ones."""
    problem, traj, structure = sol.problem, sol.trajectory, sol.structure
    t, keep = np.unique(traj.t[::-1], return_index=True)
    keep = len(traj.t) - 1 - keep  # the last occurrence of each time
    y, u_arc = traj.y[keep, :6], traj.u[keep]
    # dH/du at u = 0 with the multipliers eta held: W~ = dH/du at u, minus the 2 epsilon u of H's quadratic term
    w = traj.W_tilde[keep] - 2 * problem.epsilon * u_arc
    free = _off_state_arcs(structure, t)
    eps = problem.epsilon if epsilon is None else float(epsilon)
    stationary = _clipped(w, eps, problem.umax)
    flips = (np.abs(stationary[:-1]) >= problem.umax) & (stationary[:-1] * stationary[1:] < 0) & free[:-1] & free[1:]
    extra = [t[k] + (t[k + 1] - t[k]) * w[k, j] / (w[k, j] - w[k + 1, j]) for k, j in zip(*np.nonzero(flips))]
    if extra:
        t_new = np.unique(np.concatenate([t, extra]))
        y, w, u_arc = (np.column_stack([np.interp(t_new, t, a[:, i]) for i in range(a.shape[1])])
                       for a in (y, w, u_arc))
        free = _off_state_arcs(structure, t_new)
        t, stationary = t_new, _clipped(w, eps, problem.umax)
    return TrajectorySample(problem, t, y, np.where(free, stationary, u_arc), float(sol.tf))


def _off_state_arcs(structure: Structure, t: np.ndarray) -> np.ndarray:
    """(len(t), 3): whether joint j is off its state constraints at each time."""
    return np.array([[structure.arc_at(j + 1, tk).kind not in STATE_ARCS for j in range(3)] for tk in t])


def _clipped(w: np.ndarray, epsilon: float, umax: float) -> np.ndarray:
    """-W / max(2 epsilon, |W| / u_max) (eqs. 22, 26 with c_i = epsilon)."""
    return -w / np.maximum(2 * epsilon, np.abs(w) / umax)


def guess_from_solution(problem: Problem, structure: Structure, sol: ShootingSolution, nodes: int) -> np.ndarray:
    """z for ``structure`` from a shooting solution of a nearby problem: node values from its
    dense trajectory (states and BDD adjoints), lengths from the structure, nu = eta(t_e)."""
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
    return z


def predicted_structure(a: ShootingSolution, b: ShootingSolution, epsilon: float) -> Structure | None:
    """The structure at ``epsilon`` extrapolated from two solutions with the same arcs (b the
    later): every junction time and tf linear in log epsilon.  An arc whose predicted length is
    not positive is dropped (its neighbours meet in its middle, and merge if alike); the order of
    junctions of different joints may change.  None if the two structures differ."""
    kinds = [[(x.kind, x.side) for x in sol.structure.joint_arcs(j)] for sol in (a, b) for j in (1, 2, 3)]
    if kinds[:3] != kinds[3:]:
        return None
    r = (np.log(epsilon) - np.log(b.problem.epsilon)) / (np.log(b.problem.epsilon) - np.log(a.problem.epsilon))
    tf = b.tf + r * (b.tf - a.tf)
    arcs = []
    for j in (1, 2, 3):
        old, new = a.structure.joint_arcs(j), b.structure.joint_arcs(j)
        ends = [y.end + r * (y.end - x.end) for x, y in zip(old[:-1], new[:-1])]
        arcs += _without_empty_arcs([(y.kind, y.side) for y in new], [0.0] + ends + [tf], j)
    try:
        return Structure(tuple(arcs), float(tf), b.structure.objective)
    except StructureError:
        return None


def _without_empty_arcs(kinds: list[tuple[str, int]], bounds: list[float], joint: int) -> list[Arc]:
    """Arcs of one joint from their (kind, side) and boundary times, those of non-positive length
    dropped: their neighbours meet in the dropped arc's middle and merge when of the same kind."""
    kinds, bounds = list(kinds), list(bounds)
    start, end = bounds[0], bounds[-1]
    while len(kinds) > 1:
        lengths = np.diff(bounds)
        k = int(np.argmin(lengths))
        if lengths[k] > 0:
            break
        mid = 0.5 * (bounds[k] + bounds[k + 1])
        del kinds[k]
        bounds[k : k + 2] = [mid]
        bounds[0], bounds[-1] = start, end  # a dropped first or last arc does not move 0 or tf
        if 0 < k < len(kinds) and kinds[k - 1] == kinds[k]:  # the neighbours are alike: one arc
            del kinds[k]
            del bounds[k]
    return [Arc(kind, joint, lo, hi, side) for (kind, side), lo, hi in zip(kinds, bounds[:-1], bounds[1:])]


def continue_to(problem: Problem, sol: ShootingSolution, previous: ShootingSolution | None = None,
                options: NewtonOptions = NewtonOptions()) -> ShootingSolution:
    """The certified solution of the regularized ``problem`` from that of a nearby epsilon
    (``sol``; ``previous``, the one before it, allows a prediction of the junctions,
    :func:`predicted_structure`).  Starts from the predicted structure, or else ``sol``'s own;
    if Newton fails there, from the structure of ``sol``'s trajectory with the new epsilon's
    clipped controls (:func:`trajectory_sample`); while the result converges but does not
    verify, the structure is read again from it.  Raises ConvergenceError or StructureError."""
    predicted = None if previous is None else predicted_structure(previous, sol, problem.epsilon)
    if predicted is not None:
        structure, nodes = predicted, max(sol.nodes, predicted.ns + 2)
        z = guess_from_solution(problem, structure, sol, nodes)
    else:
        structure, z, nodes = sol.structure, sol.z, sol.nodes
    try:
        trial = shoot(problem, structure, z, nodes=nodes, options=options, check=False)
    except ConvergenceError:  # the structure changes: read it from sol with the new epsilon's controls
        structure = read_structure(trajectory_sample(sol, problem.epsilon), Tolerances())
        nodes = max(sol.nodes, structure.ns + 2)
        trial = shoot(problem, structure, guess_from_solution(problem, structure, sol, nodes), nodes=nodes,
                      options=options, check=False)
    return _verified(problem, trial, sol.nodes, options)


def _verified(problem: Problem, trial: ShootingSolution, nodes: int, options: NewtonOptions) -> ShootingSolution:
    """``trial`` if it verifies; else the solution with the structure read again from the trial,
    up to :data:`STRUCTURE_UPDATES` times."""
    for _ in range(STRUCTURE_UPDATES):
        if trial.certified:
            return trial
        try:
            structure = read_structure(trajectory_sample(trial), Tolerances())
        except StructureError as err:
            raise StructureError(f"epsilon = {problem.epsilon:g}: the structure cannot be read again from the "
                                 f"rejected solution: {err}") from err
        n = max(nodes, structure.ns + 2)
        trial = shoot(problem, structure, guess_from_solution(problem, structure, trial, n), nodes=n,
                      options=options, check=False)
    if trial.certified:
        return trial
    raise StructureError(f"epsilon = {problem.epsilon:g}: no verified structure after {STRUCTURE_UPDATES} updates "
                         f"(last: {'; '.join(failed_checks(problem, trial.verification, trial.trajectory))})")


@dataclass(frozen=True)
class Continuation:
    """Certified regularized solutions for decreasing epsilon, and why the continuation stopped."""

    solutions: list[ShootingSolution]
    stopped: str

    @property
    def last(self) -> ShootingSolution:
        return self.solutions[-1]

    def rows(self) -> list[tuple[float, float, float, float, float]]:
        """(epsilon, tf, E, lower bracket, upper bracket) per certified step."""
        return [(s.problem.epsilon, s.tf, float(s.integrals["energy"]), *bracket(s)) for s in self.solutions]


def continuation(start: ShootingSolution, epsilon_min: float = 1e-9, factor: float = 0.5,
                 options: NewtonOptions = NewtonOptions(), min_factor: float = 0.97,
                 largest_factor: float = 0.01, seconds: float | None = None) -> Continuation:
    """Continue a certified regularized solution ``start`` towards epsilon_min, every step
    certified: epsilon shrinks by ``factor`` per step; after a success the step's logarithm grows
    by half (up to ``largest_factor``), after a failure it is halved; the continuation stops when
    a step closer than ``min_factor`` fails, or when ``seconds`` have passed (every finished
    step is kept)."""
    if start.problem.objective != "regularized" or not start.certified:
        raise ValueError("the continuation starts from a certified solution of the regularized problem")
    sols, log_step, begin = [start], np.log(factor), time.perf_counter()
    while sols[-1].problem.epsilon > epsilon_min * (1 + 1e-12):
        if seconds is not None and time.perf_counter() - begin > seconds:
            return Continuation(sols, f"stopped after {seconds:g} s at epsilon = {sols[-1].problem.epsilon:.3g}")
        eps = max(sols[-1].problem.epsilon * np.exp(log_step), epsilon_min)
        try:
            sols.append(continue_to(regularized(start.problem, eps), sols[-1], sols[-2] if len(sols) > 1 else None,
                                    options))
            log_step = max(1.5 * log_step, np.log(largest_factor))
        except (ConvergenceError, StructureError) as err:
            if log_step > np.log(min_factor):
                return Continuation(sols, f"epsilon = {eps:.3g}: {err}")
            log_step /= 2
    return Continuation(sols, f"reached epsilon = {sols[-1].problem.epsilon:.3g}")
