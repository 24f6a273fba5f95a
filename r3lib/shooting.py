"""Multiple shooting for the multipoint boundary value problem (paper sec. 3.2, Tables 1-2).

From a :class:`~r3lib.structure.Structure` the necessary conditions of
:mod:`r3lib.conditions` become a multipoint BVP in y = (x, lambda) (12 ODEs):

* unknowns: lambda(0); the values y at the interior shooting nodes; the
  lengths T_k of the intervals between consecutive switching points (so tf and
  the switching times); a jump parameter nu for every entry into a velocity
  bound;
* conditions: matching of the trajectory at every node (with the jump
  lambda+ = lambda- - nu dS/dx at entries), the junction conditions of every
  switching point, x(tf) = xf, and H(tf) = -1 (free tf, eq. 25) or
  sum T_k = tf (prescribed tf).  Junctions for minimum time (H linear in u):
  tangency and W~_i = 0 at an entry, eta_i = 0 at an exit, W~_j = 0 at a
  bang-bang switch.  For energy and power (H strictly convex in u, a regular
  Hamiltonian) the control is continuous at every junction: u_j(t+) = u_j(t-)
  for the joint j of the junction, plus tangency at an entry; this covers
  velocity bounds next to free (stationary) arcs, where the entry condition
  is S^(1)(t_e-) = 0, nu is fixed by the exit condition eta_i(t_x-) = 0, and
  nu = eta_i(t_e+) follows (the direct-adjoining costate is continuous).

Each interval is integrated on normalized time s in [0, 1] with its length
as a parameter (dy/ds = T_k F_k(y)), so no integration step crosses a
junction, where the right-hand side jumps.  CVODES (CasADi) integrates with
relative tolerance 1e-12; the Jacobian comes from CasADi's automatic
differentiation through the integrator; a damped Newton method with
Deuflhard's natural monotonicity test solves the system.

The control law on each interval is the per-joint law of the structure
(``bang+``, ``velocity-``, ``stationary``, ... see :mod:`r3lib.conditions`),
so the same machinery shoots the minimum-energy problem (stationary controls
from dH/du = 0, with saturated arcs) and the unconstrained minimum-time
problem (bang-bang arcs only).

:func:`solve_switching_times` is the adjoint-free cross-check: with the
controls fixed by the structure, the state equations alone determine tf and
the switching times (terminal conditions and entry tangency).
"""
from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg as sla

from . import conditions as cond
from .errors import ConvergenceError, StructureError
from .problem import Problem
from .structure import Event, Structure

NXL = 2 * cond.NX
"""ODEs of the BVP: 6 states and 6 adjoints."""

INTEGRATOR_OPTIONS = {"reltol": 1e-12, "abstol": 1e-14, "max_num_steps": 100000,
                      "linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional",
                      "disable_internal_warnings": True}
"""CVODES tolerances for the shooting integration.  CVODES's own warnings (e.g. on a
trial Newton step that drives a segment unstable) are not printed; a failed
integration still raises, and Newton's damping takes a shorter step."""


@dataclass(frozen=True)
class NewtonOptions:
    """Damped Newton: stop when the scaled correction is below ``step_tol`` and the
    residual below ``residual_tol``; the damping factor never falls below ``min_damping``.

    ``noise_step_tol``: also stop, with the residual below ``residual_tol``, when a
    correction below this size fails to halve the previous one after a full step, or
    no damping factor passes the monotonicity test: the iteration has reached the
    noise floor of the integrator (ill-conditioned BVPs, e.g. a minimum-energy motion
    close to the minimum time, stall there with scaled corrections of 1e-10 to 1e-8).
    The verification of the solution, not this test, certifies the result.
    """

    max_iter: int = 40
    step_tol: float = 1e-11
    residual_tol: float = 1e-10
    min_damping: float = 1e-4
    noise_step_tol: float = 1e-7


# --------------------------------------------------------------------------
# Integrators (one per control law and interval fraction)
# --------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _segment_integrator(problem: Problem, law: tuple, fraction: float, n_out: int = 0) -> ca.Function:
    """Integrator of y' = T * fraction * F_law(y) over s in [0, 1]; parameter T.

    With ``n_out`` > 0 the integrator returns y at n_out equidistant s in (0, 1].
    The 12-dimensional BVP uses the first 12 components of the arc's rhs; the
    dense version (n_out > 0) carries the two integrals along.
    """
    rhs = cond.arc_functions(problem, law).rhs
    dense = n_out > 0
    ny = cond.NY if dense else NXL
    y = ca.SX.sym("y", ny)
    p = ca.SX.sym("T")
    full = y if dense else ca.vertcat(y, ca.DM.zeros(cond.NY - NXL))
    f = rhs(full)[:ny] * p * fraction
    grid = np.linspace(0, 1, n_out + 1)[1:] if dense else 1.0
    return ca.integrator("seg", "cvodes", {"x": y, "p": p, "ode": f}, 0.0, grid, INTEGRATOR_OPTIONS)


@functools.lru_cache(maxsize=None)
def _state_integrator(problem: Problem, law: tuple) -> ca.Function:
    """Integrator of the state equations (and the two integrals) alone, for the cross-check."""
    rhs = cond.state_arc_functions(problem, law).rhs
    z = ca.SX.sym("z", cond.NX + 2)
    p = ca.SX.sym("T")
    return ca.integrator("state", "cvodes", {"x": z, "p": p, "ode": p * rhs(z)}, 0.0, 1.0, INTEGRATOR_OPTIONS)


# --------------------------------------------------------------------------
# The layout of the BVP
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Segment:
    """A shooting segment: part ``fraction`` of interval ``interval`` (law ``law``)."""

    interval: int
    fraction: float
    law: tuple


@dataclass(frozen=True)
class Layout:
    """Where the unknowns sit in z: lambda(0), the node values, the interval lengths, the nu's."""

    structure: Structure
    segments: tuple[Segment, ...]
    entries: tuple[int, ...]  # indices into structure.events of the velocity entries

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def n_intervals(self) -> int:
        return self.structure.ns + 1

    def node(self, s: int) -> slice:
        """y at the start of segment s >= 1."""
        start = 6 + NXL * (s - 1)
        return slice(start, start + NXL)

    @property
    def lengths(self) -> slice:
        start = 6 + NXL * (self.n_segments - 1)
        return slice(start, start + self.n_intervals)

    @property
    def nus(self) -> slice:
        start = self.lengths.stop
        return slice(start, start + len(self.entries))

    @property
    def size(self) -> int:
        return self.nus.stop

    @property
    def nodes(self) -> int:
        """NKNOT: shooting nodes including t = 0 and t = tf."""
        return self.n_segments + 1

    def floors(self) -> np.ndarray:
        """Scales below which a component counts as zero in the Newton norm."""
        w = np.empty(self.size)
        w[:6] = 1e-4
        for s in range(1, self.n_segments):
            w[self.node(s)] = np.r_[np.full(6, 1e-3), np.full(6, 1e-4)]
        w[self.lengths] = 1e-4
        w[self.nus] = 1e-6
        return w


def _check_supported(problem: Problem, structure: Structure) -> None:
    """Refuse structures the BVP assembly does not implement, naming them."""
    if structure.objective != problem.objective:
        raise StructureError(f"structure for {structure.objective!r} but problem objective {problem.objective!r}")
    for e in structure.events:
        if "angle-bound" in (e.before.kind, e.after.kind):
            raise StructureError(
                f"joint {e.joint} has an angle-bound arc (second order state constraint) at t = {e.time:.4g}: "
                "its junction conditions are not implemented in the BVP"
            )
        if e.kind in ("entry", "exit") and not cond.regular_hamiltonian(problem.objective):
            other = e.before if e.kind == "entry" else e.after
            if other.kind != "control-bound":
                raise StructureError(
                    f"the {e.kind} of joint {e.joint} at t = {e.time:.4g} joins a {other.kind} arc: "
                    "in a minimum-time structure only junctions of velocity bounds with bang arcs are implemented"
                )
        if e.kind == "switch" and problem.objective == "time" and "free" in (e.before.kind, e.after.kind):
            raise StructureError(f"a free (stationary) arc in a minimum-time structure at t = {e.time:.4g}")
    times = [0.0] + structure.switching_times + [structure.tf]
    if np.any(np.diff(times) <= 0):
        raise StructureError(f"switching points are not strictly increasing in (0, tf): {times}")


def make_layout(problem: Problem, structure: Structure, nodes: int = 15) -> Layout:
    """Split the intervals into segments so that there are ``nodes`` shooting nodes
    (including 0 and tf, at least one per switching point); extra nodes go to the
    longest intervals."""
    _check_supported(problem, structure)
    laws = structure.interval_laws()
    bounds = np.array([0.0] + structure.switching_times + [structure.tf])
    lengths = np.diff(bounds)
    parts = np.ones(len(laws), dtype=int)
    if nodes < len(laws) + 1:
        raise ValueError(f"nodes = {nodes} is fewer than the {len(laws) + 1} junctions and end points")
    for _ in range(nodes - 1 - len(laws)):
        parts[np.argmax(lengths / parts)] += 1
    segments = tuple(Segment(k, 1.0 / m, laws[k]) for k, m in enumerate(parts) for _ in range(m))
    entries = tuple(i for i, e in enumerate(structure.events) if e.kind == "entry")
    return Layout(structure, segments, entries)


# --------------------------------------------------------------------------
# Residual of the BVP
# --------------------------------------------------------------------------


def _junction_residuals(problem: Problem, event: Event, law_before: tuple, law_after: tuple, y_minus, y_plus):
    """Conditions of one switching point from y(t-) and y(t+) (after the entry jump).

    Minimum time (H linear in u): tangency and W~_i(t_e-) = 0 at an entry,
    eta_i(t_x-) = 0 at an exit, W~_j = 0 at a switch.  Energy and power (H
    strictly convex in u, :func:`conditions.regular_hamiltonian`): the control
    u_j is continuous at every junction of joint j, plus tangency at an entry
    (:func:`conditions.control_continuity`).  Each is the continuity of H.
    """
    j = event.joint - 1
    y_minus, y_plus = _extended(y_minus), _extended(y_plus)
    tangency = [y_minus[3 + j] - event.after.side * problem.qd_max[j]] if event.kind == "entry" else []
    if cond.regular_hamiltonian(problem.objective):
        return tangency + [cond.control_continuity(problem, law_before, law_after, j, y_minus, y_plus)]
    af = cond.arc_functions(problem, law_before)
    if event.kind == "exit":
        _, eta = af.controls(y_minus)
        return [eta[j]]
    _, w_tilde = af.switching(y_minus)
    return tangency + [w_tilde[j]]


def _entry_jump(event: Event, y_minus, nu):
    """y(t+) at an entry: lambda(t+) = lambda(t-) - nu dS_{3+i}/dx (BDD, first order)."""
    jump = cond.entry_jump("velocity", event.joint - 1, y_minus[: cond.NX], nu)
    return y_minus + ca.vertcat(ca.MX.zeros(cond.NX), jump)


def _extended(y12):
    return ca.vertcat(y12, ca.MX.zeros(cond.NY - NXL))


def build_residual(problem: Problem, layout: Layout) -> ca.Function:
    """The residual F(z) of the BVP as a CasADi Function (matching, junction, terminal conditions)."""
    z = ca.MX.sym("z", layout.size)
    lengths = z[layout.lengths]
    nus = z[layout.nus]
    events = layout.structure.events
    laws = layout.structure.interval_laws()
    y = ca.vertcat(ca.DM(problem.x0[: cond.NX]), z[:6])
    res = []
    for s, seg in enumerate(layout.segments):
        y_end = _segment_integrator(problem, seg.law, seg.fraction)(x0=y, p=lengths[seg.interval])["xf"]
        last_of_interval = s + 1 == layout.n_segments or layout.segments[s + 1].interval != seg.interval
        if last_of_interval and seg.interval < len(events):
            event = events[seg.interval]
            y_plus = (_entry_jump(event, y_end, nus[layout.entries.index(seg.interval)])
                      if event.kind == "entry" else y_end)
            res += _junction_residuals(problem, event, laws[seg.interval], laws[seg.interval + 1], y_end, y_plus)
            y_end = y_plus
        if s + 1 < layout.n_segments:
            y = z[layout.node(s + 1)]
            res.append(y_end - y)
    res.append(y_end[: cond.NX] - ca.DM(problem.xf[: cond.NX]))
    if problem.objective == "time":
        res.append(cond.arc_functions(problem, laws[-1]).hamiltonian(_extended(y_end)) + 1)
    else:
        res.append(ca.sum1(lengths) - problem.tf)
    return ca.Function("bvp", [z], [ca.vertcat(*res)], ["z"], ["F"])


# --------------------------------------------------------------------------
# Damped Newton method
# --------------------------------------------------------------------------


@dataclass
class NewtonRecord:
    """One Newton iteration: residual max norm before the step, scaled step norm, damping."""

    iteration: int
    residual: float
    step: float
    damping: float


def _safe_eval(fun: ca.Function, z: np.ndarray) -> np.ndarray | None:
    try:
        out = np.array(fun(z)).ravel()
    except RuntimeError:
        return None
    return out if np.all(np.isfinite(out)) else None


def _positive_lengths(where: slice) -> Callable[[np.ndarray], bool]:
    """A damped_newton ``admissible`` test: the interval lengths z[where] are all positive."""
    return lambda z: bool(np.all(z[where] > 0))


def _at_noise_floor(history: list[NewtonRecord], norm: float, options: NewtonOptions) -> bool:
    """The last step was a full one, and the correction is tiny but no longer contracting."""
    if not history or history[-1].damping != 1.0:
        return False
    return norm < options.noise_step_tol and norm > 0.5 * history[-1].step


def damped_newton(residual: ca.Function, z0: np.ndarray, floors: np.ndarray,
                  options: NewtonOptions = NewtonOptions(),
                  admissible: Callable[[np.ndarray], bool] | None = None) -> tuple[np.ndarray, list[NewtonRecord]]:
    """Solve F(z) = 0 by Newton's method damped with the natural monotonicity test
    ||J(z_k)^-1 F(z_k + l dz)|| <= (1 - l/4) ||dz|| (Deuflhard); scaled norms.

    ``admissible(z) -> bool`` (optional) rejects trial points before F is evaluated
    there (e.g. negative interval lengths); they count as failed evaluations.
    Raises ConvergenceError with the iteration history when it fails.
    """
    jac = residual.jacobian()
    z = np.array(z0, dtype=float)
    history: list[NewtonRecord] = []
    damping = 1.0
    for it in range(1, options.max_iter + 1):
        f = _safe_eval(residual, z)
        if f is None:
            raise ConvergenceError("the residual cannot be evaluated at the initial guess (integration failed)",
                                   {"history": history})
        j = np.array(jac(z, f))
        lu = sla.lu_factor(j)
        dz = -sla.lu_solve(lu, f)
        scale = np.maximum(np.abs(z), floors)
        norm = float(np.max(np.abs(dz) / scale))
        if np.max(np.abs(f)) < options.residual_tol and (
                norm < options.step_tol or _at_noise_floor(history, norm, options)):
            history.append(NewtonRecord(it, float(np.max(np.abs(f))), norm, 0.0))
            return z, history
        damping = min(1.0, 2 * damping)
        while True:
            trial = z + damping * dz
            f_trial = _safe_eval(residual, trial) if admissible is None or admissible(trial) else None
            if f_trial is not None:
                dz_bar = -sla.lu_solve(lu, f_trial)
                if np.max(np.abs(dz_bar) / scale) <= (1 - damping / 4) * norm or norm < 1e3 * options.step_tol:
                    break
            damping /= 2
            if damping < options.min_damping and np.max(np.abs(f)) < options.residual_tol \
                    and norm < options.noise_step_tol:
                history.append(NewtonRecord(it, float(np.max(np.abs(f))), norm, 0.0))
                return z, history
            if damping < options.min_damping:
                history.append(NewtonRecord(it, float(np.max(np.abs(f))), norm, damping))
                raise ConvergenceError(
                    f"damped Newton failed in iteration {it}: no damping factor >= {options.min_damping} "
                    f"reduces the Newton correction (scaled norm {norm:.3e}, residual {np.max(np.abs(f)):.3e})",
                    {"history": history, "z": z},
                )
        history.append(NewtonRecord(it, float(np.max(np.abs(f))), norm, damping))
        z = trial
    raise ConvergenceError(
        f"damped Newton did not converge in {options.max_iter} iterations",
        {"history": history, "z": z},
    )


# --------------------------------------------------------------------------
# Initial guess from a collocation solution (sec. 3.4)
# --------------------------------------------------------------------------


def collocation_eta(sol, structure: Structure) -> np.ndarray:
    """BDD multipliers eta (N, 3) on the velocity-bound arcs, estimated from the
    collocation's bound multipliers of qd (see :func:`conditions.eta_from_bound_multipliers`)."""
    t = np.asarray(sol.t)
    eta = np.zeros((len(t), 3))
    for arc in structure.arcs:
        if arc.kind != "velocity-bound":
            continue
        j = arc.joint - 1
        a = int(np.argmin(np.abs(t - arc.start)))
        b = max(a + 1, int(np.argmin(np.abs(t - arc.end))) - 1)
        eta[:, j] += cond.eta_from_bound_multipliers(t, sol.x[:, 3 + j], sol.bound_multipliers["qd"][:, j], a, b)
    return eta


def collocation_adjoints(sol, structure: Structure) -> tuple[np.ndarray, np.ndarray]:
    """The collocation's adjoint estimates converted to BDD adjoints (Remark 5), and eta, at the grid points."""
    eta = collocation_eta(sol, structure)
    kinds = ["velocity" if any(a.kind == "velocity-bound" for a in structure.joint_arcs(j)) else None
             for j in (1, 2, 3)]
    lam = cond.bdd_from_direct(sol.costate[:, : cond.NX], sol.x[:, : cond.NX], eta, kinds)
    return lam, eta


def segment_start_times(layout: Layout, lengths: np.ndarray) -> np.ndarray:
    """Times of the shooting nodes at the start of every segment, and tf at the end."""
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    out, done = [], {}
    for seg in layout.segments:
        k = seg.interval
        out.append(starts[k] + done.get(k, 0) * seg.fraction * lengths[k])
        done[k] = done.get(k, 0) + 1
    return np.array(out + [starts[-1]])


def initial_guess(problem: Problem, layout: Layout, sol) -> np.ndarray:
    """z from a collocation solution: states by its Hermite interpolant, adjoints
    converted to BDD and interpolated linearly, times from the structure, nu = eta(t_e)."""
    structure = layout.structure
    lam, eta = collocation_adjoints(sol, structure)
    lengths = np.diff([0.0] + structure.switching_times + [structure.tf])
    times = segment_start_times(layout, lengths)
    z = np.zeros(layout.size)
    z[:6] = lam[0]
    for s in range(1, layout.n_segments):
        x = sol.state([times[s]])[0, : cond.NX]
        lam_s = [np.interp(times[s], sol.t, lam[:, i]) for i in range(cond.NX)]
        z[layout.node(s)] = np.r_[x, lam_s]
    z[layout.lengths] = lengths
    events = structure.events
    for n, i in enumerate(layout.entries):
        k = int(np.argmin(np.abs(sol.t - events[i].time)))
        z[layout.nus][n] = eta[k, events[i].joint - 1]
    return z


# --------------------------------------------------------------------------
# The solution, its dense evaluation and its verification
# --------------------------------------------------------------------------


@dataclass
class Trajectory:
    """Dense values along the shooting solution: t (n,), y (n, 14) = (x, lambda, int u^2,
    int (qd u)^2), u (n, 3), eta (n, 3), H (n,), W (n, 3), W~ (n, 3), interval index (n,)."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    eta: np.ndarray
    H: np.ndarray
    W: np.ndarray
    W_tilde: np.ndarray
    interval: np.ndarray


def _node_values(layout: Layout, z: np.ndarray, problem: Problem) -> list[np.ndarray]:
    y0 = np.r_[problem.x0[: cond.NX], z[:6]]
    return [y0] + [z[layout.node(s)] for s in range(1, layout.n_segments)]


def dense_trajectory(problem: Problem, layout: Layout, z: np.ndarray, per_segment: int = 40) -> Trajectory:
    """Integrate every segment from its node value with dense output and evaluate
    controls, multipliers, H and the switching functions there."""
    lengths = z[layout.lengths]
    times = segment_start_times(layout, lengths)
    ts, ys, ks = [], [], []
    quad = np.zeros(2)
    for s, (seg, y_start) in enumerate(zip(layout.segments, _node_values(layout, z, problem))):
        y_s = np.r_[y_start, quad]
        out = np.array(_segment_integrator(problem, seg.law, seg.fraction, per_segment)(
            x0=y_s, p=lengths[seg.interval])["xf"]).T
        block = np.vstack([y_s, out])
        ys.append(block)
        ts.append(times[s] + np.linspace(0, 1, per_segment + 1) * (times[s + 1] - times[s]))
        ks.append(np.full(per_segment + 1, seg.interval))
        quad = out[-1, NXL:]
    t, y, k = np.concatenate(ts), np.vstack(ys), np.concatenate(ks)
    n = len(t)
    u, eta, h, w, wt = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3))
    laws = layout.structure.interval_laws()
    for interval in np.unique(k):
        idx = np.flatnonzero(k == interval)
        af = cond.arc_functions(problem, laws[interval])
        yy = y[idx].T
        uu, ee = af.controls.map(len(idx))(yy)
        ww, wwt = af.switching.map(len(idx))(yy)
        u[idx], eta[idx] = np.array(uu).T, np.array(ee).T
        w[idx], wt[idx] = np.array(ww).T, np.array(wwt).T
        h[idx] = np.array(af.hamiltonian.map(len(idx))(yy)).ravel()
    return Trajectory(t, y, u, eta, h, w, wt, k)


VERIFICATION_TOLERANCES = {
    "terminal_error": 1e-10,
    "hamiltonian_max_deviation": 1e-8,
    "hamiltonian_relative_deviation": 1e-8,
    "switching_sign_violation": 1e-8,
    "eta_min": -1e-10,
    "nu_min": 0.0,
    "bound_violation": 1e-9,
    "stationarity": 1e-8,
    "control_jump": 1e-8,
}
"""Pass criteria of :func:`verify` (max of the first, second, third and sixth; min of eta and nu;
H constant: for minimum time max |H + 1| (eq. 25), for a prescribed tf (energy, power)
max |H - mean H| / max(1, |mean H|), since there H takes an arbitrary value (large close to
the minimum time) and the integration error of H scales with it;
for energy and power also max |dH/du_j| on the free controls and the largest relative jump of u
at a junction, both zero for a regular Hamiltonian)."""

_MAX_CHECKS = ("terminal_error", "switching_sign_violation", "bound_violation",
               "stationarity", "control_jump")


def _stationarity(traj: Trajectory, laws: list) -> float:
    """max |dH/du_j| = |W~_j| over the stationary controls (eq. 26); 0 if there are none."""
    free = np.array([[cond.law_kind(laws[k][j]) == "stationary" for j in range(3)] for k in traj.interval])
    return float(np.max(np.abs(traj.W_tilde[free]))) if free.any() else 0.0


def control_jumps(problem: Problem, traj: Trajectory) -> np.ndarray:
    """max_j |u_j(t+) - u_j(t-)| / u_max at every junction between intervals (the dense
    trajectory holds both one-sided values at the same t)."""
    k = np.flatnonzero(np.diff(traj.interval) != 0)
    return np.max(np.abs(traj.u[k + 1] - traj.u[k]), axis=1) / problem.umax if len(k) else np.zeros(0)


def _sign_violation(traj: Trajectory, laws: list) -> float:
    """max over bang controls of W~_j u_j / max|W~_j| (<= 0 when eq. 24 holds)."""
    worst = -np.inf
    for j in range(3):
        bang = np.array([cond.law_kind(laws[k][j]) == "bang" for k in traj.interval])
        if not bang.any():
            continue
        scale = np.max(np.abs(traj.W_tilde[:, j])) or 1.0
        sides = np.array([cond.law_side(laws[k][j]) for k in traj.interval])
        worst = max(worst, float(np.max(traj.W_tilde[bang, j] * sides[bang]) / scale))
    return worst if np.isfinite(worst) else 0.0


def bound_excess(problem: Problem, traj: Trajectory) -> tuple[float, str]:
    """Largest relative excess over the bounds of u, qd, q (eqs. 9-11) along the dense
    trajectory, and where it occurs."""
    x = traj.y[:, : cond.NX]
    parts = [("u", np.abs(traj.u) / problem.umax - 1)]
    if problem.qd_max is not None:
        parts.append(("qd", np.abs(x[:, 3:]) / problem.qd_max - 1))
    if problem.q_max is not None:
        parts.append(("q", np.abs(x[:, :3]) / problem.q_max - 1))
    name, excess = max(parts, key=lambda p: np.max(p[1]))
    k, j = np.unravel_index(np.argmax(excess), excess.shape)
    value = float(max(0.0, excess[k, j]))
    return value, f"{name}{j + 1} exceeds its bound by {value:.2e} (relative) at t = {traj.t[k]:.4g}"


def failed_checks(problem: Problem, ver: dict, traj: Trajectory) -> list[str]:
    """The checks of :func:`verify` that fail, in words."""
    tol = VERIFICATION_TOLERANCES
    out = [f"{k} = {ver[k]:.3g} > {tol[k]:g}" for k in ("hamiltonian_relative_deviation",) + _MAX_CHECKS
           if k != "bound_violation" and k in ver and ver[k] > tol[k]]
    if ver["eta_min"] < tol["eta_min"]:
        out.append(f"eta < 0 on a constrained arc (min {ver['eta_min']:.3g})")
    if ver["nu_min"] < tol["nu_min"]:
        out.append(f"a jump parameter nu < 0 ({ver['nu_min']:.3g})")
    if ver["bound_violation"] > tol["bound_violation"]:
        out.append(bound_excess(problem, traj)[1])
    return out


def verify(problem: Problem, layout: Layout, z: np.ndarray, traj: Trajectory) -> dict:
    """The certificate of a shooting solution (issue 4): terminal conditions, H = -1
    (minimum time; H constant for the prescribed tf of energy and power), signs of the
    switching functions (eq. 24), eta >= 0, nu >= 0, bounds between the nodes; for energy
    and power also dH/du = 0 on the free controls and the continuity of u at the junctions."""
    laws = layout.structure.interval_laws()
    x_end = traj.y[-1, : cond.NX]
    h_ref = -1.0 if problem.objective == "time" else float(np.mean(traj.H))
    constrained = np.array([[cond.law_kind(laws[k][j]) in ("velocity", "angle") for j in range(3)]
                            for k in traj.interval])
    nus = z[layout.nus]
    out = {
        "terminal_error": float(np.max(np.abs(x_end - problem.xf[: cond.NX]))),
        "hamiltonian_max_deviation": float(np.max(np.abs(traj.H - h_ref))),
        "switching_sign_violation": _sign_violation(traj, laws),
        "eta_min": float(np.min(traj.eta[constrained])) if constrained.any() else 0.0,
        "nu_min": float(np.min(nus)) if len(nus) else 0.0,
        "bound_violation": bound_excess(problem, traj)[0],
        "nu_minus_eta_entry": _nu_eta_gap(layout, nus, traj),
    }
    out["hamiltonian_value"] = float(np.mean(traj.H))
    out["hamiltonian_relative_deviation"] = out["hamiltonian_max_deviation"] / max(1.0, abs(h_ref))
    if cond.regular_hamiltonian(problem.objective):
        jumps = control_jumps(problem, traj)
        out["stationarity"] = _stationarity(traj, laws)
        out["control_jump"] = float(np.max(jumps, initial=0.0))
    tol = VERIFICATION_TOLERANCES
    out["passed"] = bool(
        all(out[k] <= tol[k] for k in ("hamiltonian_relative_deviation",) + _MAX_CHECKS if k in out)
        and out["eta_min"] >= tol["eta_min"] and out["nu_min"] >= tol["nu_min"]
    )
    return out


def _nu_eta_gap(layout: Layout, nus: np.ndarray, traj: Trajectory) -> float:
    """max |nu - eta_i(t_e+)| over the entries (zero in theory, see conditions)."""
    gaps = [0.0]
    events = layout.structure.events
    for n, i in enumerate(layout.entries):
        first = np.flatnonzero(traj.interval == i + 1)[0]
        gaps.append(abs(nus[n] - traj.eta[first, events[i].joint - 1]))
    return float(max(gaps))


@dataclass
class ShootingSolution:
    """A converged and verified solution of the multipoint BVP."""

    problem: Problem
    structure: Structure  # with the final switching times
    tf: float
    switching_times: list[float]
    nus: np.ndarray
    z: np.ndarray
    layout: Layout
    trajectory: Trajectory
    history: list[NewtonRecord]
    seconds: float
    verification: dict
    integrals: dict = field(default_factory=dict)

    @property
    def iterations(self) -> int:
        """Newton iterations (steps taken)."""
        return len(self.history) - 1

    @property
    def nodes(self) -> int:
        return self.layout.nodes

    @property
    def ndeq(self) -> int:
        """Differential equations of the BVP: 6 states and 6 adjoints."""
        return NXL

    def as_dict(self) -> dict:
        """The JSON-able summary of issue 4 (``shooting`` entry of the CLI)."""
        return {
            "nodes": self.nodes,
            "ndeq": self.ndeq,
            "switches": self.structure.ns,
            "newton_iterations": self.iterations,
            "seconds": self.seconds,
            "switching_times": [float(v) for v in self.switching_times],
            "hamiltonian_max_deviation": self.verification["hamiltonian_max_deviation"],
            "tf": self.tf,
            "nu": [float(v) for v in self.nus],
            "verification": {k: (bool(v) if k == "passed" else float(v)) for k, v in self.verification.items()},
        }


def shoot(problem: Problem, structure: Structure, guess, nodes: int = 15,
          options: NewtonOptions = NewtonOptions(), check: bool = True) -> ShootingSolution:
    """Solve the multipoint BVP of ``structure`` by multiple shooting (sec. 3.2).

    ``guess`` is a collocation solution (states and adjoint estimates) or an
    array z from a previous solve with the same layout; the structure's
    switching times are the initial estimates.  Raises ConvergenceError when
    Newton fails and StructureError when the converged solution violates the
    necessary conditions (``check``), with the verification in the diagnostics.
    """
    start = time.perf_counter()
    layout = make_layout(problem, structure, nodes)
    residual = build_residual(problem, layout)
    z0 = np.asarray(guess, dtype=float) if isinstance(guess, np.ndarray) else initial_guess(problem, layout, guess)
    if z0.shape != (layout.size,):
        raise ValueError(f"guess z must have {layout.size} entries for this layout, got {z0.shape}")
    z, history = damped_newton(residual, z0, layout.floors(), options, _positive_lengths(layout.lengths))
    seconds = time.perf_counter() - start
    return _finish(problem, layout, z, history, seconds, check)


def _finish(problem: Problem, layout: Layout, z: np.ndarray, history: list[NewtonRecord], seconds: float,
            check: bool) -> ShootingSolution:
    """Dense output and verification of a converged z; raise StructureError if it fails (``check``)."""
    lengths = z[layout.lengths]
    if np.any(lengths <= 0):
        raise StructureError(f"an interval has non-positive length after Newton: {lengths}",)
    traj = dense_trajectory(problem, layout, z)
    ver = verify(problem, layout, z, traj)
    times = list(np.cumsum(lengths)[:-1])
    tf = float(np.sum(lengths))
    if check and not ver["passed"]:
        raise StructureError(
            "the BVP converged, but the solution violates the necessary conditions "
            "(wrong switching structure?): " + "; ".join(failed_checks(problem, ver, traj))
        )
    return ShootingSolution(
        problem=problem,
        structure=layout.structure.with_times(times, tf),
        tf=tf,
        switching_times=[float(v) for v in times],
        nus=z[layout.nus].copy(),
        z=z,
        layout=layout,
        trajectory=traj,
        history=history,
        seconds=seconds,
        verification=ver,
        integrals={"energy": float(traj.y[-1, NXL]), "power": float(traj.y[-1, NXL + 1])},
    )


# --------------------------------------------------------------------------
# Adjoint-free cross-check
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class CrossCheck:
    """tf and the switching times from the state equations alone (controls fixed by the structure)."""

    tf: float
    switching_times: list[float]
    iterations: int
    residual: float
    integrals: dict


def _cross_check_residual(problem: Problem, structure: Structure) -> tuple[ca.Function, ca.Function]:
    """Residual (entry tangencies, terminal states) of the interval lengths, and the end state."""
    laws = structure.interval_laws()
    events = structure.events
    n_entries = sum(e.kind == "entry" for e in events)
    if len(laws) != n_entries + cond.NX:
        raise StructureError(
            f"the state equations alone do not fix the times of this structure: {len(laws)} interval lengths "
            f"against {n_entries} entry tangencies + 6 terminal conditions"
        )
    lengths = ca.MX.sym("T", len(laws))
    zz = ca.DM(np.r_[problem.x0[: cond.NX], 0, 0])
    res = []
    for k, law in enumerate(laws):
        zz = _state_integrator(problem, law)(x0=zz, p=lengths[k])["xf"]
        if k < len(events) and events[k].kind == "entry":
            j = events[k].joint - 1
            res.append(zz[3 + j] - events[k].after.side * problem.qd_max[j])
    res.append(zz[: cond.NX] - ca.DM(problem.xf[: cond.NX]))
    return ca.Function("cross", [lengths], [ca.vertcat(*res)]), ca.Function("end", [lengths], [zz])


def solve_switching_times(problem: Problem, structure: Structure, options: NewtonOptions = NewtonOptions()) -> CrossCheck:
    """The adjoint-free cross-check: solve the terminal and entry (tangency)
    conditions for the interval lengths, with bang and boundary controls fixed
    by ``structure`` (minimum time only)."""
    if problem.objective != "time":
        raise ValueError("the adjoint-free cross-check needs the minimum-time objective (controls fixed by the structure)")
    _check_supported(problem, structure)
    residual, end = _cross_check_residual(problem, structure)
    lengths0 = np.diff([0.0] + structure.switching_times + [structure.tf])
    lengths, history = damped_newton(residual, lengths0, np.full(len(lengths0), 1e-4), options,
                                     _positive_lengths(slice(None)))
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
