"""Does a singular arc fit?  The singular control and the generalized Legendre-Clebsch condition
evaluated on estimates of the state and the adjoints, before or instead of solving the BVP (issue 12).

On a singular arc of joint j, W~_j = dW~_j/dt = 0 and u_j follows from d^2 W~_j/dt^2 = 0; the arc
is of order 1 and -d(d^2 W~_j/dt^2)/du_j >= 0 is necessary (Kelley;
:func:`~r3lib.indirect.conditions.singular_derivatives`).  Both are functions of (x, lambda) alone,
so the collocation's state and adjoint estimates (Remark 5) already tell whether a singular arc of
u_j fits where its control lies inside its bounds: where the singular control they give lies far
beyond u_max, or the condition fails, the interior control is not a singular arc of order 1.
"""
from __future__ import annotations

from dataclasses import replace
from functools import partial

import numpy as np

from ..problem import Problem
from . import conditions as cond
from .bvp import Layout
from .grid_runs import true_runs
from .guess import bdd_from_direct, eta_from_bound_multipliers
from .structure import Arc, Structure

SINGULAR_REACH = 2.0
"""A singular control beyond this multiple of u_max at a shooting node of the guess is far outside
what the collocation's interior control suggests (:func:`singular_guess_notes`)."""


def segment_start(problem: Problem, layout: Layout, z: np.ndarray, s: int) -> np.ndarray:
    """y = (x, lambda, 0, 0) at the start of segment ``s`` of the unknowns ``z``."""
    y = np.r_[problem.x0[: cond.NX], z[:6]] if s == 0 else z[layout.node(s)]
    return np.r_[y, 0.0, 0.0]


def _singular_runs(layout: Layout) -> list[tuple[int, list[int]]]:
    """(joint, segment indices) of each run of consecutive segments on which the joint (0-based) is singular."""
    runs: list[tuple[int, list[int]]] = []
    for s, seg in enumerate(layout.segments):
        for j in cond.singular_joints(seg.law):
            last = next((r for r in reversed(runs) if r[0] == j), None)
            if last is not None and last[1][-1] == s - 1:
                last[1].append(s)
            else:
                runs.append((j, [s]))
    return runs


def singular_check(problem: Problem, law, y: np.ndarray, j: int) -> tuple[float, float]:
    """(u_j / u_max, -d(phi2)/du_j) at y = (x, lambda, 0, 0) on an arc of ``law`` on which joint j
    (0-based) is singular: its singular control from phi2 = 0 relative to the bound, and the value
    of the generalized Legendre-Clebsch condition, >= 0 where it holds
    (:func:`~r3lib.indirect.conditions.singular_derivatives`)."""
    u = float(np.array(cond.arc_functions(problem, law).controls(y)[0]).ravel()[j])
    gain = np.atleast_2d(np.array(cond.singular_functions(problem, law)(y)[2]))
    k = cond.singular_joints(law).index(j)
    return u / problem.umax, float(-gain[k, k])


def _singular_at(problem: Problem, layout: Layout, z: np.ndarray, s: int, j: int) -> tuple[float, bool]:
    """|u_j| / u_max of the singular control of joint j (0-based) at the start of segment ``s`` of
    ``z``, and whether the generalized Legendre-Clebsch condition holds there."""
    ratio, kelley = singular_check(problem, layout.segments[s].law, segment_start(problem, layout, z, s), j)
    return abs(ratio), kelley >= 0


def singular_guess_notes(problem: Problem, layout: Layout, z: np.ndarray) -> list[str]:
    """Why a singular arc's BVP may not converge from the guess ``z``: the singular control and the
    generalized Legendre-Clebsch condition (:func:`~r3lib.indirect.conditions.singular_derivatives`)
    at each singular arc's shooting nodes, on the collocation's state and adjoint estimates.  A note
    for each arc on which at every node the singular control lies beyond :data:`SINGULAR_REACH`
    u_max or the condition fails: by those estimates the collocation's interior control there is
    not a singular arc of order 1 (rather switches of a control whose switching function is nearly
    zero, which the grid does not resolve)."""
    notes, times = [], np.r_[0.0, layout.structure.switching_times]
    for j, segs in _singular_runs(layout):
        at = [_singular_at(problem, layout, z, s, j) for s in segs]
        if all(reach > SINGULAR_REACH or not legendre for reach, legendre in at):
            start = times[layout.segments[segs[0]].interval]
            notes.append(f"no singular arc of u{j + 1} from t = {start:.4g} s by the collocation's adjoints: at each of "
                         f"its {len(segs)} shooting nodes the singular control lies beyond {SINGULAR_REACH:g} u_max "
                         f"(up to {max(r for r, _ in at):.2g} u_max) or violates the Legendre-Clebsch condition "
                         f"(at {sum(not g for _, g in at)} of them)")
    return notes


ON_BOUND = 1e-5
"""|qd_i| this close to its bound (rad/s) is on it, as for the structure reader (``Tolerances.state``)."""


def on_velocity_bounds(sol, tol: float = ON_BOUND) -> np.ndarray:
    """(N, 3) mask of the grid points of the collocation ``sol`` on a velocity bound: within ``tol``
    of it, or a single point between two such points of the same joint (on a velocity-bound arc the
    collocation's qd_i leaves the bound at every other grid point, Remark 4's oscillation: by 5e-4
    to 7.4e-3 rad/s on qd2's two arcs of maneuver 9 of ``benchmarks/maneuvers.py``, 81 points)."""
    if sol.problem.qd_max is None:
        return np.zeros((len(sol.t), 3), dtype=bool)
    on = np.abs(sol.x[:, 3:6]) >= np.asarray(sol.problem.qd_max) - tol
    bridged = on.copy()
    bridged[1:-1] |= on[:-2] & on[2:]
    return bridged


def collocation_law(sol, joint: int, tol: float = ON_BOUND) -> list[tuple[str, str, str] | None]:
    """At each grid point of the collocation ``sol``: the law with joint ``joint`` (0-based) singular
    and the others on their velocity bounds where :func:`on_velocity_bounds` says so, else on the
    bang arc of their control's sign; None where the joint itself is on its velocity bound."""
    qd, mask = sol.x[:, 3:6], on_velocity_bounds(sol, tol)
    laws = []
    for k in range(len(sol.t)):
        on = mask[k]
        laws.append(None if on[joint] else tuple(
            "singular" if i == joint else (f"velocity{'+' if qd[k, i] > 0 else '-'}" if on[i]
                                           else f"bang{'+' if sol.u[k, i] > 0 else '-'}") for i in range(3)))
    return laws


def bdd_adjoints(sol, tol: float = ON_BOUND) -> np.ndarray:
    """(N, 6) adjoint estimates of the collocation ``sol`` in the BDD form of the BVP: on every run of
    grid points on a velocity bound (:func:`on_velocity_bounds`), lambda = lambda~ - eta_i grad_x S_{3+i}
    with eta_i from the collocation's bound multipliers (Remark 5,
    :func:`~r3lib.indirect.guess.bdd_from_direct`); the direct-adjoining estimates elsewhere
    (angle-bound arcs are not converted)."""
    x, qd, on = sol.x[:, : cond.NX], sol.x[:, 3:6], on_velocity_bounds(sol, tol)
    eta = np.zeros((len(sol.t), 3))
    for i in range(3):
        for a, b in (r for r in true_runs(on[:, i]) if r[1] > r[0]):  # two points or more
            eta[:, i] += eta_from_bound_multipliers(sol.t, qd[:, i], sol.bound_multipliers["qd"][:, i], a, b)
    kinds = ["velocity" if np.any(eta[:, i]) else None for i in range(3)]
    return bdd_from_direct(sol.costate[:, : cond.NX], x, eta, kinds)


def singular_estimates(sol, joint: int, tol: float = ON_BOUND) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, u_j / u_max, -d(phi2)/du_j) of the singular control of joint ``joint`` (0-based) at the grid
    points of the collocation ``sol`` where the joint is off its velocity bound and not both others
    ride theirs (:func:`on_velocity_bounds`), with the laws of :func:`collocation_law`, on the
    collocation's states and its adjoint estimates in the BDD form (:func:`bdd_adjoints`)."""
    rows, lam = [], bdd_adjoints(sol, tol)
    for k, law in enumerate(collocation_law(sol, joint, tol)):
        if law is None or all(cond.law_kind(e) == "velocity" for i, e in enumerate(law) if i != joint):
            continue  # both others riding: minimum time leaves u_j free there (a cruise)
        y = np.r_[sol.x[k, : cond.NX], lam[k], 0.0, 0.0]
        rows.append((sol.t[k], *singular_check(sol.problem, law, y, joint)))
    t, ratio, kelley = (np.array(c) for c in zip(*rows)) if rows else (np.array([]),) * 3
    return t, ratio, kelley


def bang_for_unfit_singular(sol, structure: Structure, opposite: bool = False,
                            fitting_too: bool = False) -> Structure | None:
    """``structure`` (read from the collocation ``sol``) with each singular arc on which the singular
    control fits at none of sol's grid points (:func:`singular_estimates`: beyond
    :data:`SINGULAR_REACH` u_max or against the Legendre-Clebsch condition at every one tested, or
    none tested) read as a bang arc instead, u_j = -u_max sign W_j with the mean of sol's switching
    function estimates there (with ``opposite``, every such arc on the other side), merged into
    like neighbours; with ``fitting_too`` every singular arc so (the bang-bang reading of the
    estimates' signs).  None where nothing changes.

    Reading a regularized collocation, controls inside their bounds at a few grid points are read as
    a singular arc where the switching function is still of the order of 2 epsilon u_max (maneuver 34
    of ``benchmarks/maneuvers.py``: 0.15 s of u2 between -0.5 and -1 u_max with W2 of 1e-6 at
    epsilon = 1e-7), or at another joint's junction (maneuver 18: u2 at the entry of qd3, its
    singular control beyond 100 u_max there; the bang arc on the other side is the one certified)."""
    arcs, changed, w, estimates = list(structure.arcs), False, sol.switching_functions(), {}
    for arc in (a for a in structure.arcs if a.kind == "singular"):
        if not fitting_too:
            if arc.joint not in estimates:
                estimates[arc.joint] = singular_estimates(sol, arc.joint - 1)
            t, ratio, kelley = estimates[arc.joint]
            on = (t >= arc.start) & (t <= arc.end)
            if np.any((np.abs(ratio[on]) <= SINGULAR_REACH) & (kelley[on] >= 0)):
                continue
        side = -1 if np.mean(w[(sol.t >= arc.start) & (sol.t <= arc.end), arc.joint - 1]) > 0 else 1
        arcs[arcs.index(arc)] = Arc("control-bound", arc.joint, arc.start, arc.end, -side if opposite else side)
        changed = True
    if not changed:
        return None
    return replace(structure, arcs=tuple(_merged(arcs)))


def _merged(arcs: list[Arc]) -> list[Arc]:
    """``arcs`` with consecutive bang arcs of one joint and one side joined."""
    out: list[Arc] = []
    for arc in sorted(arcs, key=lambda a: (a.joint, a.start)):
        last = out[-1] if out else None
        if last is not None and last.joint == arc.joint and last.kind == arc.kind == "control-bound" \
                and last.side == arc.side:
            out[-1] = replace(last, end=arc.end)
        else:
            out.append(arc)
    return out


BANG_READINGS = (bang_for_unfit_singular, partial(bang_for_unfit_singular, opposite=True),
                 partial(bang_for_unfit_singular, fitting_too=True))
"""The readings of a structure's singular arcs as bang arcs that :func:`r3lib.hybrid.solve` tries
after the singular arcs themselves, on the regularized collocation: the unfit ones by the sign of
W, on the other side, and every one by the sign of W."""
