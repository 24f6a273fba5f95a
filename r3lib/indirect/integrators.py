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
from pathlib import Path

import casadi as ca
import numpy as np

from ..codecache import compile_functions, digest
from ..model.robot import model_key
from ..problem import Problem
from . import conditions as cond
from .families import N_PARAMETERS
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


ODE_KINDS = ("bvp", "dense", "state")
"""The right-hand sides compiled per law: the 12 ODEs of the BVP, the 14 of the dense output and
the state equations of the cross-check."""


def derivative_order(kind: str, stiff: bool) -> int:
    """Orders of forward derivatives compiled with a right-hand side.  The BVP's and the
    cross-check's integrators give the Newton Jacobian by forward sensitivities, which need the
    first order; the dense output needs none.  BDF (``stiff``) evaluates one order more, in the
    Jacobian of its Newton iteration; Adams with functional iteration never does, and CasADi
    gets the derivative functions it builds there by finite differences, never evaluated
    (:func:`codecache.compile_functions`), which halves the compilation of a cold cache."""
    return (0 if kind == "dense" else 1) + int(stiff)


COMPILER_FLAGS = ("-O1",)
"""gcc's flags for the right-hand sides: -O1 compiles in about two thirds of the time of -O2, and the
integrators ran as fast with it (benchmarks/hybrid.py)."""

_COMPILED: dict[tuple[str, int], ca.Function] = {}
"""Compiled DAE functions of this process, by name (:func:`_ode_function`) and derivative order."""


@functools.lru_cache(maxsize=None)
def _ode_function(kind: str, family: Problem, law: tuple) -> ca.Function:
    """The DAE function (t, x, z, p, u) -> (ode, alg, quad, zero) of one law and kind of
    :data:`ODE_KINDS` for a problem family (:meth:`Problem.arc_family`), with p = (T, fraction, d)
    ('bvp', 'dense': y' = T * fraction * F_law(y, d)) or p = (T, d) ('state': z' = T F_law(z, d))."""
    if kind == "state":
        rhs = state_arc_functions(family, law, with_parameters=True).rhs
        y, p = ca.SX.sym("z", cond.NX + 2), ca.SX.sym("p", 1 + N_PARAMETERS)
        ode = p[0] * rhs(y, p[1:])
    else:
        rhs = cond.arc_functions(family, law, with_parameters=True).rhs
        ny = cond.NY if kind == "dense" else NXL
        y, p = ca.SX.sym("y", ny), ca.SX.sym("p", 2 + N_PARAMETERS)
        full = y if kind == "dense" else ca.vertcat(y, ca.DM.zeros(cond.NY - NXL))
        ode = rhs(full, p[2:])[:ny] * p[0] * p[1]
    name = f"{kind}_{digest(repr(family), repr(law))}"
    t, empty = ca.SX.sym("t"), ca.SX.sym("none", 0)
    return ca.Function(name, [t, y, empty, p, empty], [ode, ca.SX(0, 1), ca.SX(0, 1), ca.SX(0, 1)],
                       ca.dyn_in(), ca.dyn_out())


@functools.lru_cache(maxsize=None)
def _source_key() -> str:
    """What the right-hand sides of a :class:`Problem` family are built from: the model
    (:func:`~r3lib.model.robot.model_key`) and the source of the modules that write the canonical
    equations.  The compiled libraries are named after it and the function's name (which names
    the family and the law), so no function is serialized to find its library; a subclass of
    Problem (its running cost is its own code) is keyed by its serialized function instead."""
    from . import conditions, cruise, families, state_arcs
    from .. import problem
    from ..model import body_data, robot
    modules = (problem, families, conditions, cruise, state_arcs, robot, body_data)  # robot: the integrands; body_data: D
    sources = [Path(m.__file__).read_text(encoding="utf-8") for m in modules]
    return digest(model_key(), Path(__file__).read_text(encoding="utf-8"), *sources)


def compile_laws(problem: Problem, laws, kinds=ODE_KINDS, stiff: bool = False) -> None:
    """Compile the right-hand sides of ``laws`` (and the ``kinds`` of :data:`ODE_KINDS`) for the
    problem's family as C, all at once so that gcc runs in parallel (a cold disk cache), and keep
    them for the integrators of this process.  Laws a kind does not apply to (the cross-check's
    state equations need bang and boundary controls) are left out."""
    family = problem.arc_family()
    funs, orders = [], []
    for kind in kinds:
        for law in dict.fromkeys(cond.check_law(law) for law in laws):
            try:
                fun = _ode_function(kind, family, law)
            except ValueError:  # a law without a state-only form
                continue
            order = derivative_order(kind, stiff)
            if (fun.name(), order) not in _COMPILED:
                funs.append(fun)
                orders.append(order)
    keys = [_source_key() if type(family) is Problem else None] * len(funs)
    compiled = compile_functions(funs, flags=COMPILER_FLAGS, forward=orders, keys=keys, finite_differences=True)
    for fun, order, lib in zip(funs, orders, compiled):
        _COMPILED[fun.name(), order] = lib


def _compiled_ode(kind: str, family: Problem, law: tuple, stiff: bool) -> ca.Function:
    """The compiled DAE function of :func:`_ode_function` (CasADi's virtual machine if no C
    compiler works)."""
    key = _ode_function(kind, family, law).name(), derivative_order(kind, stiff)
    if key not in _COMPILED:
        compile_laws(family, [law], (kind,), stiff)
    return _COMPILED[key]


@functools.lru_cache(maxsize=None)
def _law_integrator(family: Problem, law: tuple, options: CvodesOptions, n_out: int) -> ca.Function:
    """CVODES on y' = T * fraction * F_law(y, d) over s in [0, 1], p = (T, fraction, d), for a problem
    family (:meth:`Problem.arc_family`): one integrator, and one compiled right-hand side, per
    law, serves every fraction, load, u_max and cost parameter."""
    grid = np.linspace(0, 1, n_out + 1)[1:] if n_out > 0 else 1.0
    ode = _compiled_ode("dense" if n_out > 0 else "bvp", family, law, options.stiff)
    return ca.integrator("seg", "cvodes", ode, 0.0, grid, options.as_dict())


@functools.lru_cache(maxsize=1024)
def segment_integrator(problem: Problem, law: tuple, fraction: float, options: CvodesOptions = CvodesOptions(),
                       n_out: int = 0) -> ca.Function:
    """Integrator of y' = T * fraction * F_law(y) over s in [0, 1] (eqs. 13, 21); parameter T.

    With ``n_out`` = 0 it integrates the 12 ODEs of the BVP and returns y(1); with
    ``n_out`` > 0 it carries the two integrals of eqs. 7-8 along and returns y at
    n_out equidistant s in (0, 1] (dense output).  It calls the family's integrator of
    :func:`_law_integrator` with the fraction and the problem's parameters filled in.
    """
    integ = _law_integrator(problem.arc_family(), cond.check_law(law), options, int(n_out))
    return _filled_in("seg", integ, problem, float(fraction))


@functools.lru_cache(maxsize=None)
def _state_law_integrator(family: Problem, law: tuple, options: CvodesOptions) -> ca.Function:
    """CVODES on the state equations and the two integrals, z' = T F_law(z, d), p = (T, d)."""
    return ca.integrator("state", "cvodes", _compiled_ode("state", family, law, options.stiff), 0.0, 1.0, options.as_dict())


@functools.lru_cache(maxsize=1024)
def state_integrator(problem: Problem, law: tuple, options: CvodesOptions = CvodesOptions()) -> ca.Function:
    """Integrator of the state equations (and the two integrals) alone, for the adjoint-free cross-check."""
    return _filled_in("state", _state_law_integrator(problem.arc_family(), cond.check_law(law), options), problem)


def _filled_in(name: str, integ: ca.Function, problem: Problem, *fixed: float) -> ca.Function:
    """A family's integrator as a Function (x0, T) -> xf of one problem: p = (T, *fixed, d) with
    d the problem's :meth:`~r3lib.problem.Problem.arc_parameters`."""
    x0, length = ca.MX.sym("x0", integ.size1_in("x0")), ca.MX.sym("T")
    p = ca.vertcat(length, *fixed, ca.DM(problem.arc_parameters()))
    return ca.Function(name, [x0, length], [integ(x0=x0, p=p)["xf"]], ["x0", "p"], ["xf"])
