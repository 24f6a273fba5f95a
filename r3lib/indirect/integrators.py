"""CVODES on one arc of the canonical equations (paper sec. 3.2): the one integrator factory of the indirect method.

Every segment is integrated on normalized time s in [0, 1] with its interval
length T as a parameter (dy/ds = T * fraction * F_law(y)), so that no step
crosses a junction, where the right-hand side jumps, and the Newton Jacobian
gets the sensitivities with respect to the switching times for free (CasADi
differentiates through CVODES).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..problem import Problem
from . import conditions as cond
from .state_arcs import state_arc_functions

NXL = 2 * cond.NX
"""ODEs of the BVP: 6 states and 6 adjoints (the two integrals ride along in dense output only)."""


@dataclass(frozen=True)
class CvodesOptions:
    """Tolerances and method of CVODES.

    ``stiff=False`` (the default): Adams with functional iteration, which needs no
    Jacobian of the right-hand side; ``stiff=True``: BDF with Newton iteration, for
    the clip law of J3 near zeros of qd_i.  CVODES's own warnings (e.g. on a trial
    Newton step that drives a segment unstable) are not printed; a failed
    integration still raises, and Newton's damping takes a shorter step.
    """

    rtol: float = 1e-12
    atol: float = 1e-14
    max_num_steps: int = 100000
    stiff: bool = False

    def __post_init__(self) -> None:
        if not (self.rtol > 0 and self.atol > 0 and self.max_num_steps > 0):
            raise ValueError(f"CVODES tolerances and step count must be positive, got {self}")

    def as_dict(self) -> dict:
        """The option dict of ``casadi.integrator``."""
        method = {} if self.stiff else {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}
        return {"reltol": self.rtol, "abstol": self.atol, "max_num_steps": self.max_num_steps,
                "disable_internal_warnings": True, "show_eval_warnings": False, **method}


@functools.lru_cache(maxsize=None)
def segment_integrator(problem: Problem, law: tuple, fraction: float, options: CvodesOptions = CvodesOptions(),
                       n_out: int = 0) -> ca.Function:
    """Integrator of y' = T * fraction * F_law(y) over s in [0, 1] (eqs. 13, 21); parameter T.

    With ``n_out`` = 0 it integrates the 12 ODEs of the BVP and returns y(1); with
    ``n_out`` > 0 it carries the two integrals of eqs. 7-8 along and returns y at
    n_out equidistant s in (0, 1] (dense output).
    """
    rhs = cond.arc_functions(problem, law).rhs
    dense = n_out > 0
    ny = cond.NY if dense else NXL
    y = ca.SX.sym("y", ny)
    p = ca.SX.sym("T")
    full = y if dense else ca.vertcat(y, ca.DM.zeros(cond.NY - NXL))
    f = rhs(full)[:ny] * p * fraction
    grid = np.linspace(0, 1, n_out + 1)[1:] if dense else 1.0
    return ca.integrator("seg", "cvodes", {"x": y, "p": p, "ode": f}, 0.0, grid, options.as_dict())


@functools.lru_cache(maxsize=None)
def state_integrator(problem: Problem, law: tuple, options: CvodesOptions = CvodesOptions()) -> ca.Function:
    """Integrator of the state equations (and the two integrals) alone, for the adjoint-free cross-check."""
    rhs = state_arc_functions(problem, law).rhs
    z = ca.SX.sym("z", cond.NX + 2)
    p = ca.SX.sym("T")
    return ca.integrator("state", "cvodes", {"x": z, "p": p, "ode": p * rhs(z)}, 0.0, 1.0, options.as_dict())
