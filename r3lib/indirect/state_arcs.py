"""Arcs of the state equations alone (the adjoint-free cross-check, :mod:`r3lib.indirect.cross_check`).

On an arc whose joints follow bang or boundary controls (eqs. 24, 17-19) the
controls do not need the adjoints: u_j = +-u_max, or the boundary control that
keeps a state constraint active.  The state equations (eqs. 12-13) and the two
integrals then form an ODE in z = (x, int sum u^2, int sum (qd u)^2).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..problem import Problem
from . import conditions as cond
from .families import ParametricProblem, parametric, split_dynamics


def state_controls(problem: Problem, law, x):
    """Controls that do not need adjoints: bang and boundary controls only (cross-check)."""
    law = cond.check_law(law)
    if any(cond.law_kind(e) in ("stationary", "singular") for e in law):
        raise ValueError(f"law {law} has a stationary or singular control, which needs the adjoints")
    a, b = split_dynamics(x, problem.load)
    u_sym = ca.SX.sym("u", 3)
    qdd = a + ca.mtimes(b, u_sym)
    fixed = {i: cond.law_side(e) * problem.umax for i, e in enumerate(law) if cond.law_kind(e) in ("bang", "held")}
    active = [i for i in range(3) if i not in fixed]  # boundary and holding controls
    u_vec = ca.vertcat(*[fixed.get(i, u_sym[i]) for i in range(3)])
    if not active:
        return u_vec
    z = ca.vertcat(*[u_sym[i] for i in active])
    kinds = [cond.constraint_kind(e) for e in law]
    if sum(k is not None for k in kinds) != len(active):
        raise ValueError(f"law {law} has controls that neither a bound nor a state constraint fixes")
    r = ca.vertcat(*[qdd[i] - cond.constraint_target_qdd(kind, x[i], x[3 + i]) for i, kind in enumerate(kinds) if kind])
    r = ca.substitute(r, u_sym, u_vec)
    z_sol = -ca.solve(ca.jacobian(r, z), ca.substitute(r, z, ca.DM.zeros(z.shape)))
    return ca.substitute(u_vec, z, z_sol)


@dataclass(frozen=True)
class StateArcFunctions:
    """Adjoint-free arc: z = (x[6], int sum u^2, int sum (qd u)^2), ``rhs(z)``, ``controls(z) -> u``."""

    law: tuple[str, str, str]
    rhs: ca.Function
    controls: ca.Function


@parametric
def _state_arc_list(problem: ParametricProblem, law: tuple[str, str, str]) -> list[ca.Function]:
    """rhs and controls of :class:`StateArcFunctions` as Functions of (z, d)."""
    z, d = ca.SX.sym("z", cond.NX + 2), problem.d
    x = z[:cond.NX]
    u = state_controls(problem, law, x)
    a, b = split_dynamics(x, problem.load)
    zdot = ca.vertcat(x[3:], a + ca.mtimes(b, u), cond.quadratures(x, u))
    return [ca.Function("rhs_state", [z, d], [zdot], ["z", "d"], ["zdot"]),
            ca.Function("u", [z, d], [u], ["z", "d"], ["u"])]


def state_arc_functions(problem: Problem, law, with_parameters: bool = False) -> StateArcFunctions:
    """Arc functions of the state equations alone, for laws without stationary or singular controls
    (built once per problem family, see :func:`conditions.arc_functions`)."""
    law = cond.check_law(law)
    return StateArcFunctions(law, *_state_arc_list(problem, law, with_parameters))
