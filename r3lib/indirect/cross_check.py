"""The adjoint-free cross-check of a minimum-time structure (chapter 5): the switching times from the state equations alone.

With the controls fixed by the structure (bang and boundary controls, no
adjoints), the terminal conditions x(tf) = xf, the entry tangencies and the
touch conditions (qd on its bound with qdd = 0; q on its bound with qd = 0, also at the entry of
an angle-bound arc; qd on its bound alone at a touch-switch) and, where a held velocity bound starts or ends (hold, release), the boundary
control on its bound, determine tf and the switching times when their count matches.  This is an
independent check of the BVP's tf: a different system of equations, solved by
the same Newton method.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import StructureError
from ..problem import Problem
from . import conditions as cond
from .state_arcs import state_arc_functions
from .bvp import TOUCHES, angle_entry, check_supported, tangency, touch_conditions, velocity_on_bound
from .integrators import state_integrator
from .newton import NewtonOptions, damped_newton, positive_lengths
from .structure import TOUCH_SWITCH, Structure


@dataclass(frozen=True)
class CrossCheck:
    """tf and the switching times from the state equations alone (controls fixed by the structure)."""

    tf: float
    switching_times: list[float]
    iterations: int
    residual: float
    integrals: dict


def _cross_check_residual(problem: Problem, structure: Structure) -> tuple[ca.Function, ca.Function]:
    """Residual (entry tangencies; S = S^(1) = 0 at touch points; terminal states)
    of the interval lengths, and the end state."""
    laws = structure.interval_laws()
    events = structure.events
    n_entries = sum(1 + angle_entry(e) for e in events if e.kind == "entry")  # two at an angle-bound entry
    n_entries += sum(e.kind == TOUCH_SWITCH for e in events)  # qd_i on its bound, where u_i switches
    n_touches = sum(e.kind in TOUCHES for e in events)
    n_holds = sum(e.kind in ("hold", "release") for e in events)
    if any(a.kind == "held" and any(a.switched) for a in structure.arcs):
        raise StructureError("a held velocity bound starts or ends with a switch of the controls, whose time "
                             "follows from the adjoints")
    if len(laws) != n_entries + 2 * n_touches + n_holds + cond.NX:
        raise StructureError(
            f"the state equations alone do not fix the times of this structure: {len(laws)} interval lengths "
            f"against {n_entries} entry tangencies + {2 * n_touches} touch conditions + "
            + (f"{n_holds} held-bound junctions + " if n_holds else "") + "6 terminal conditions"
        )
    lengths = ca.MX.sym("T", len(laws))
    zz = ca.DM(np.r_[problem.x0[: cond.NX], 0, 0])
    res = []
    for k, law in enumerate(laws):
        zz = state_integrator(problem, law)(x0=zz, p=lengths[k])["xf"]
        event = events[k] if k < len(events) else None
        if event is not None and event.kind == "entry":
            res += tangency(problem, event, zz)
        if event is not None and event.kind == TOUCH_SWITCH:
            res.append(velocity_on_bound(problem, event.joint - 1, event.side, zz))
        if event is not None and event.kind in TOUCHES:
            res += touch_conditions(problem, event, zz, state_arc_functions(problem, law).rhs(zz))
        if event is not None and event.kind in ("hold", "release"):
            i = event.joint - 1 if event.kind == "hold" else law.index("holding")
            side = event.after.control_side if event.kind == "hold" else cond.law_side(laws[k + 1][i])
            res.append(state_arc_functions(problem, law).controls(zz)[i] - side * problem.umax)
    res.append(zz[: cond.NX] - ca.DM(problem.xf[: cond.NX]))
    return ca.Function("cross", [lengths], [ca.vertcat(*res)]), ca.Function("end", [lengths], [zz])


def solve_switching_times(problem: Problem, structure: Structure, options: NewtonOptions = NewtonOptions()) -> CrossCheck:
    """The adjoint-free cross-check: solve the terminal and entry (tangency)
    conditions for the interval lengths, with bang and boundary controls fixed
    by ``structure`` (minimum time only)."""
    if problem.objective != "time":
        raise ValueError("the adjoint-free cross-check needs the minimum-time objective (controls fixed by the structure)")
    check_supported(problem, structure)
    residual, end = _cross_check_residual(problem, structure)
    lengths0 = np.diff([0.0] + structure.switching_times + [structure.tf])
    lengths, history = damped_newton(residual, lengths0, np.full(len(lengths0), 1e-4), options,
                                     positive_lengths(slice(None)))
    if np.any(lengths <= 0):
        raise StructureError(f"the cross-check gives a non-positive interval length: {lengths}")
    zz = np.array(end(lengths)).ravel()
    return CrossCheck(
        tf=float(np.sum(lengths)),
        switching_times=[float(v) for v in np.cumsum(lengths)[:-1]],
        iterations=len(history) - 1,
        residual=history[-1].residual,
        integrals={"energy": float(zz[cond.NX]), "power": float(zz[cond.NX + 1])},
    )
