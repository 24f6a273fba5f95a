"""One maneuver of a sweep solved by the hybrid method, as one results row (issue 13).

:func:`solve_maneuver` runs :func:`r3lib.hybrid.solve` (minimum time, or minimum
energy at tf = 1.1 t_min with t_min from a minimum-time solve first) and returns
a flat dict: the inputs, certified or not with the reason, tf, the objective,
the energy J2 of the motion, the share of tf each joint's velocity bound is
active, the switching structure in one short text, and the sensitivities of the
optimum to the velocity bounds, the control bound and the load.

The sensitivities are the envelope theorem on the NLP of the finest collocation
(the one the shooting started from when certified): for a bound b of box
constraints at the grid points, d J / d b = -sum_k |lambda_k| (IPOPT's
``lam_x`` of the entries on that bound; upper and lower bound both move with
``vmax_j`` or ``umax``), and d J / d load = -lam_p of the load parameter
(CasADi's multiplier of the parameter, ``CollocationSolution.load_multiplier``).
J is tf for minimum time and J2 (at the fixed tf) for minimum energy; the column
``sensitivity_of`` says which.  :mod:`r3lib.sweep.fd_check` checks them by
finite differences.

``active_share_qdj`` comes from the certified shooting structure (the lengths of
joint j's velocity-bound and held arcs over tf; touch points count zero) or, for an
uncertified maneuver, from the finest collocation: the grid intervals with
|qd_j| within :data:`ACTIVE_TOL` of the bound at both ends; ``active_source``
says which.
"""
from __future__ import annotations

import time
import traceback
from pathlib import Path

import numpy as np

from ..collocation import CollocationSolution, active_velocity_bounds
from ..hybrid import Outcome, solve
from ..indirect import Structure
from ..version import __version__
from .maneuvers import Maneuver

ENERGY_STRETCH = 1.1
"""Minimum energy is solved at tf = ENERGY_STRETCH * t_min (as in benchmarks/maneuvers.py)."""

ACTIVE_TOL = 1e-5
"""|qd_j| within this of its bound [rad/s] counts as on the bound, in a collocation solution
(IPOPT leaves active variables about 1e-7 inside; :func:`~r3lib.collocation.active_velocity_bounds`)."""

_ARC_CODES = {"control-bound": "b", "velocity-bound": "v", "angle-bound": "a", "free": "f", "clipped": "c",
              "singular": "s", "cruise": "r", "held": "h", "holding": "k"}


JOINT_SEPARATOR = " | "
"""Between the joints' parts of :func:`structure_text`."""


def structure_text(structure: Structure) -> str:
    """The switching structure in one short text, per joint the arcs in time order:
    b bang (u on its bound), v velocity bound, a angle bound, f free, c clipped, s singular, r cruise
    (free while another joint rides its velocity bound, :mod:`r3lib.indirect.cruise`), h held velocity
    bound and k holding (:mod:`r3lib.indirect.held`), with the side
    (+ or -); a touch point of a velocity bound as ``t+`` / ``t-`` after its arc.
    E.g. ``1: b- v+ b+ | 2: b- v- b+ b- | 3: b+ v+ b- b+``."""
    parts = []
    for j in (1, 2, 3):
        codes = []
        for arc in structure.joint_arcs(j):
            sign = {1: "+", -1: "-", 0: ""}[arc.side]
            codes.append(_ARC_CODES[arc.kind] + sign)
            codes += [f"t{'+' if s.side > 0 else '-'}" for s in structure.touches
                      if s.joint == j and arc.start <= s.time < arc.end]
        parts.append(f"{j}: " + " ".join(codes))
    return JOINT_SEPARATOR.join(parts)


def joint_structures(text: str) -> list[str]:
    """The joints' parts of a :func:`structure_text`, joint 1 first."""
    return text.split(JOINT_SEPARATOR)


def shooting_active_shares(structure: Structure) -> list[float]:
    """Share of tf on which each joint's velocity bound is active, from a structure's arcs."""
    return [sum(a.end - a.start for a in structure.joint_arcs(j) if a.kind in ("velocity-bound", "held")) / structure.tf
            for j in (1, 2, 3)]


def collocation_active_shares(sol: CollocationSolution, tol: float = ACTIVE_TOL) -> list[float]:
    """Share of tf on which each joint's velocity bound is active in a collocation solution:
    the grid intervals with the bound active (within ``tol``) at both end points."""
    active = active_velocity_bounds(sol, tol)
    h = np.diff(sol.t)
    return [float(h[active[:-1, j] & active[1:, j]].sum() / sol.tf) for j in range(3)]


def sensitivities(sol: CollocationSolution) -> dict[str, float]:
    """d J / d vmax_j, d J / d umax and d J / d load of the NLP optimum J (tf or x7(tf)), from the
    multipliers of the collocation solution (envelope theorem, see the module docstring)."""
    lam = sol.bound_multipliers
    out = {f"dtf_dvmax{j + 1}": -float(np.abs(lam["qd"][:, j]).sum()) for j in range(3)}
    out["dtf_dumax"] = -float(np.abs(lam["u"]).sum())
    out["dtf_dload"] = float("nan") if sol.load_multiplier is None else -sol.load_multiplier
    return out


def outcome_columns(outcome: Outcome) -> dict:
    """The solution columns of a row from a hybrid :class:`Outcome`."""
    sol = outcome.finest
    row = {"status": "certified" if outcome.certified else "uncertified", "certified": outcome.certified,
           "reason": outcome.reason or "", "tf": outcome.tf, "objective_value": outcome.objective,
           "sensitivity_of": "tf" if outcome.problem.objective == "time" else "J2",
           "sensitivity_grid": sol.stats.grid, **sensitivities(sol)}
    if outcome.certified:
        shooting = outcome.result.shooting
        shares, row["active_source"] = shooting_active_shares(shooting.structure), "shooting"
        row["J2"] = shooting.integrals["energy"]
        row["structure"] = structure_text(shooting.structure)
    else:
        shares, row["active_source"] = collocation_active_shares(sol), "collocation"
        row["J2"] = sol.integrals()["energy"]
        row["structure"] = ""
    row.update({f"active_share_qd{j + 1}": s for j, s in enumerate(shares)})
    return row


def solve_outcome(maneuver: Maneuver, objective: str) -> tuple[Outcome, float | None]:
    """The hybrid outcome of a maneuver, and t_min for minimum energy (None for minimum time).  The
    regularized problem that brackets an uncertified t_min is not solved: no column holds it, and
    it costs as much again as the failed minimum-time attempts (on five uncertified maneuvers of
    ``benchmarks/maneuvers.py``, 22 s without it and 45 s with it)."""
    outcome = solve(maneuver.problem("time"), regularize=False)
    if objective == "time":
        return outcome, None
    t_min = outcome.tf
    return solve(maneuver.problem(objective, tf=ENERGY_STRETCH * t_min)), t_min


def solve_maneuver(maneuver: Maneuver, objective: str = "time") -> dict:
    """Solve one maneuver and return its results row.  Never raises for a failing solve: an
    exception of the solvers is recorded as status 'failed' with its message."""
    start = time.perf_counter()
    row = {"key": maneuver.key(objective), **maneuver.as_row(), "objective": objective,
           "r3lib_version": __version__}
    try:
        outcome, t_min = solve_outcome(maneuver, objective)
        row.update(outcome_columns(outcome), t_min="" if t_min is None else t_min)
    except Exception as err:  # noqa: BLE001  every failure of a solve is a result of the sweep
        where = traceback.extract_tb(err.__traceback__)[-1]
        row.update(status="failed", certified=False,
                   error=f"{type(err).__name__}: {err} (at {Path(where.filename).name}:{where.lineno})")
    row["seconds"] = time.perf_counter() - start
    return row
