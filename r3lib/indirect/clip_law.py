"""The structure-free indirect method for J2 and J3: the clip law on every arc (paper eqs. 16, 22, 26).

For J2 and J3 at a prescribed tf, lambda_7 = 1 (eq. 23) and H is quadratic and
separable in u, H = ... + W_i u_i + c_i u_i^2 with c_i = 1 (J2) or qd_i^2 (J3),
so its minimizer over |u_i| <= u_max (eq. 22) is, joint by joint, the stationary
control -W_i / (2 c_i) of eq. 26 clipped to the bound:

    u_i = -W_i / max(2 c_i, |W_i| / u_max)                                  (*)

(the ``clip`` law of :mod:`r3lib.indirect.conditions`).  The law is continuous
and stays finite where qd_i = 0.  :func:`shoot_clipped` integrates the canonical
equations with (*) on one clipped arc per joint (no structure is guessed) and
solves the BVP of :mod:`r3lib.indirect.bvp` on fixed nodes; CVODES steps over
the junctions, where (*) changes branch (the right-hand side is continuous
there), and :func:`junctions` locates them afterwards on the converged
trajectory.  It is the same BVP core as every other objective: only the control
law differs.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..problem import Problem
from . import conditions as cond
from .integrators import CvodesOptions, segment_integrator
from .newton import NewtonOptions
from .solution import ShootingSolution, shoot
from .structure import Structure
from .trajectory import node_values

CLIP_LAW = ("clip", "clip", "clip")
"""The control law of every arc of the structure-free BVP."""

CLIP_CVODES = CvodesOptions(rtol=1e-12, atol=1e-12, max_num_steps=200000, stiff=True)
"""CVODES for the clip law: BDF, since near a zero of qd_i the J3 control varies fast."""


def node_times(tf: float, nodes: int, fine_from: float | None = None, fine_nodes: int = 0) -> np.ndarray:
    """Shooting nodes 0 = t_0 < ... < t_S = tf: ``nodes`` equidistant segments on
    [0, fine_from] and ``fine_nodes`` on [fine_from, tf] (all equidistant when fine_from is None)."""
    if nodes < 1 or fine_nodes < 0:
        raise ValueError(f"nodes = {nodes} must be at least 1 and fine_nodes = {fine_nodes} non-negative")
    if fine_from is None or fine_nodes == 0:
        return np.linspace(0.0, tf, nodes + 1)
    if not 0 < fine_from < tf:
        raise ValueError(f"fine_from = {fine_from} must lie in (0, tf = {tf})")
    return np.concatenate([np.linspace(0.0, fine_from, nodes + 1), np.linspace(fine_from, tf, fine_nodes + 1)[1:]])


def shoot_clipped(problem: Problem, guess, nodes=None, options: NewtonOptions = NewtonOptions(),
                  cvodes: CvodesOptions = CLIP_CVODES, check: bool = True) -> ShootingSolution:
    """Solve the necessary conditions of J2 or J3 with the clip law (*) by multiple shooting.

    ``guess``: a collocation solution with the problem's tf, or the unknowns z of a
    clip-law solution on the same nodes; ``nodes``: the shooting node times (default
    20 equidistant segments, see :func:`node_times`).  Raises as
    :func:`~r3lib.indirect.solution.shoot`.
    """
    if not isinstance(problem, Problem) or problem.objective == "time":
        raise ValueError("the clip law needs an energy or power Problem (H quadratic in u)")
    if not isinstance(guess, np.ndarray) and abs(guess.tf - problem.tf) > 1e-12:
        raise ValueError(f"the guess has tf = {guess.tf}, the problem tf = {problem.tf}")
    nodes = node_times(problem.tf, 20) if nodes is None else np.asarray(nodes, dtype=float)
    return shoot(problem, Structure.clipped(problem.tf, problem.objective), guess, options=options, check=check,
                 cvodes=cvodes, node_times=nodes)


# --------------------------------------------------------------------------
# Junctions: where |u_i| reaches u_max
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Junction:
    """u_joint enters ('entry') or leaves ('exit') the bound side * u_max at time t (joint 0-based)."""

    t: float
    joint: int
    side: int
    kind: str


@functools.lru_cache(maxsize=None)
def margin_function(problem: Problem) -> ca.Function:
    """y -> |W_i| - 2 c_i u_max (positive where joint i is saturated by the clip law)."""
    y = ca.SX.sym("y", cond.NY)
    w, c = cond.free_quadratic_coefficients(problem, y[: cond.NX], y[cond.NX : 2 * cond.NX])
    return ca.Function("margin", [y], [ca.fabs(w) - 2 * c * problem.umax])


def state_at(sol: ShootingSolution, t: float) -> np.ndarray:
    """y(t) of a clip-law solution, integrated by CVODES from the node before t (not interpolated)."""
    layout = sol.layout
    times = layout.node_times(sol.z[layout.lengths])
    s = min(int(np.searchsorted(times, t, side="right")) - 1, layout.n_segments - 1)
    start = np.concatenate([node_values(layout, sol.z, sol.problem)[s], [0.0, 0.0]])
    if t == times[s]:
        return start
    integrator = segment_integrator(sol.problem, CLIP_LAW, 1.0, sol.cvodes, 1)
    return np.array(integrator(x0=start, p=t - times[s])["xf"]).ravel()


def junctions(sol: ShootingSolution) -> list[Junction]:
    """All sign changes of the margin |W_i| - 2 c_i u_max on the dense output of a clip-law
    solution, each located to ~1e-13 s by Brent's method on the re-integrated trajectory."""
    from scipy.optimize import brentq  # here: the solvers need no scipy

    margin = margin_function(sol.problem)
    values = np.array(margin.map(len(sol.t))(sol.trajectory.y.T)).T
    out = []
    for j in range(3):
        for k in np.flatnonzero(np.diff(np.sign(values[:, j])) != 0):
            a, b = sol.t[k], sol.t[k + 1]
            if b <= a:
                continue
            g = lambda s, j=j: float(margin(state_at(sol, s))[j])  # noqa: E731
            ts = brentq(g, a, b, xtol=1e-14) if g(a) * g(b) < 0 else (a if g(a) == 0 else b)
            entering = values[k + 1, j] > values[k, j]
            side = int(np.sign(sol.u[k + 1 if entering else k, j]))
            out.append(Junction(float(ts), j, side, "entry" if entering else "exit"))
    return sorted(out, key=lambda e: e.t)
