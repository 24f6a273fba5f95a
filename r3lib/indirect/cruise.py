"""Cruise arcs: joints that minimum time leaves free while another joint rides its velocity bound (issue 12).

**Why such joints are free.**  Let the joints C (one or two) ride their velocity bounds,
qd_c = +-qd_c,max, on [t1, t2] (BDD, :mod:`r3lib.indirect.conditions`), and let the controls of the
other joints F lie inside their bounds there.  With qdd = a + B u and B = M^-1 D invertible, the
minimum-time conditions dH/du = 0 of all three controls read
B^T (lambda_qd + sum_C 2 qd_c eta_c e_c) = 0, so

    lambda_qd,F = 0,   lambda_qd,c = -2 qd_c eta_c,                                   (C1)

and lambda' = -H_x (u, eta fixed) gives lambda_q' = 0, lambda_qd,c' = -lambda_q,c and
lambda_qd,F' = -lambda_q,F.  H = -1 on the arc with qd_F varying forces lambda_q,F = 0 and
sum_C lambda_q,c qd_c = -1.  So all three switching functions vanish on the arc, the adjoints of
the free joints vanish identically, and none of it depends on x_F or u_F: minimum time does not
determine u_F there.  Where a joint is on a bang arc instead, W_j != 0 and lambda_qd != 0.  A free
joint may itself reach its velocity bound on the cruise (then that is part of its free motion) and
stay on it after the cruise (then its velocity-bound arc starts where the cruise ends), or come
from it (its arc ends where the cruise starts).

**The BVP.**  The minimum-time motion splits into the arcs before t1 (every joint accelerating),
the cruise, and the arcs after t2.  The transversality of the free joints' states at t1 and t2
gives the conditions (:func:`r3lib.indirect.bvp.build_residual`):

* entry t1 (a riding joint enters its bound): the velocity entry's conditions and lambda_F(t1-) = 0
  (2 per free joint; the shooting keeps lambda_F = 0 on the cruise);
* exit t2 (a riding joint leaves its bound): eta(t2-) = 0 of that joint, and the free joints'
  states x_F(t2+) are unknowns (2 per free joint); a free joint that goes on its velocity bound
  there has qd on the bound and the entry jump -2 nu qd on lambda_qd instead, nu the unknown.

On the cruise the BVP integrates only what the conditions need (:func:`cruise_expressions`):
q_C' = qd_C, qd_C' = 0 and the adjoints above, with x_F held; the square system then fixes tf,
the junctions and x_F(t1), x_F(t2).

**The second criterion** chooses the free joints' motion from x_F(t1) to x_F(t2) in t2 - t1 with
the riding joints on their bounds: the least control energy int sum u_i^2 dt (J2 of eq. 7) that keeps every
bound, over controls of the free joints linear between the CRUISE_INTERVALS + 1 points of a uniform
mesh, found by direct multiple shooting with IPOPT (:func:`connect`).  Its states are integrated
by CVODES, so the spliced motion satisfies the state equations to the integrator's accuracy.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..errors import ConvergenceError
from ..model import integrand
from .families import NX, ParametricProblem, split_dynamics
from .grid_runs import Tolerances, constrained_runs, true_runs
from .structure import Arc, Structure

CRUISE_INTERVALS = 32
"""Mesh intervals of the second criterion's controls on a cruise (:func:`connect`)."""

RK_STEPS = (12, 24, 48)
"""RK4 steps per mesh interval in the connection's NLP: the first, and the finer ones tried in turn
where CVODES, integrating the connection's controls again, misses its mesh states by more than
:data:`CONNECTION_TARGET`."""

CONNECTION_TARGET = 1e-10
"""The largest mismatch between a connection's mesh states (and the BVP's states at the cruise's
ends) and CVODES along its controls that :func:`with_cruise_connections` accepts without trying a
finer RK4 (a tenth of the verification's ``cruise_connection_error``)."""

CRUISE_CRITERION = ("least int sum u_i^2 dt over the cruise, the other joints' controls linear between the points "
                   "of a uniform mesh, every bound kept with a relative margin")
"""The second criterion in words (the JSON's ``second_criterion``)."""

PATH_POINTS = 6
"""The connection keeps its bounds at the mesh points and at the RK4 steps that split each mesh
interval into this many equal parts (a divisor of every count of :data:`RK_STEPS`): where only the
mesh points kept them, qd1 peaked 1 % beyond its bound between two of them (maneuver 38 of
``benchmarks/maneuvers.py``)."""

BOUND_MARGIN = 1e-3
"""The connection keeps |u|, |qd_F| and |q| this far (relative) inside their bounds at its mesh points,
so that the dense check between them (:mod:`r3lib.indirect.verification`) holds too."""


def cruise_joints(law) -> tuple[list[int], list[int]]:
    """(riding, free): the joints (0-based) on their velocity bound and the cruising ones of a law."""
    riding = [i for i, e in enumerate(law) if e.rstrip("+-") == "velocity"]
    free = [i for i, e in enumerate(law) if e == "cruise"]
    if not riding or not free or len(riding) + len(free) != 3:
        raise ValueError(f"a cruise law has every joint on its velocity bound or cruising, both kinds, got {law}")
    return riding, free


def free_slots(free: list[int]) -> list[int]:
    """Indices into x (and into lambda) of the free joints' q and qd."""
    return sorted(list(free) + [3 + j for j in free])


def _boundary_controls(a, b, riding: list[int], free: list[int], u_free):
    """u (3) with the free joints' controls ``u_free`` and the riding joints' from qdd_C = 0:
    B_CC u_C = -a_C - B_CF u_F."""
    rhs = -ca.vertcat(*[a[c] + sum(b[c, j] * u_free[k] for k, j in enumerate(free)) for c in riding])
    u_c = ca.solve(b[riding, riding], rhs)
    return ca.vertcat(*[u_c[riding.index(i)] if i in riding else u_free[free.index(i)] for i in range(3)])


def cruise_slots(law) -> list[int]:
    """Indices into x (and, shifted by 6, into lambda) of the free joints' q and qd on a cruise law."""
    return free_slots(cruise_joints(law)[1])


def cruise_expressions(problem: ParametricProblem, law, x, lam) -> dict:
    """u, eta, x', lambda', H, W and W~ of the BVP on a cruise (eq. C1 and what follows it): the
    riding joints C and the adjoints exactly, the free joints held (their motion is the second
    criterion's, :func:`connect`), u_F = 0 and the boundary controls u_C that go with it."""
    riding, free = cruise_joints(law)
    slots = free_slots(free)
    lam0 = ca.vertcat(*[0 * lam[i] if i in slots else lam[i] for i in range(NX)])  # lambda_F = 0
    a, b = split_dynamics(x, problem.load)
    u = _boundary_controls(a, b, riding, free, ca.DM.zeros(len(free)))
    eta = ca.vertcat(*[-lam0[3 + i] / (2 * x[3 + i]) if i in riding else 0 * x[0] for i in range(3)])
    xdot = ca.vertcat(*[x[3 + i] if i in riding else 0 * x[0] for i in range(3)], ca.DM.zeros(3))
    lamdot = ca.vertcat(ca.DM.zeros(3), *[-lam0[i] if i in riding else 0 * x[0] for i in range(3)])
    return {"u": u, "eta": eta, "xdot": xdot, "lamdot": lamdot, "h": sum(lam0[c] * x[3 + c] for c in riding),
            "w": ca.mtimes(b.T, lam0[3:6]), "w_tilde": ca.DM.zeros(3)}


CRUISE_POINTS = 5
"""Fewest grid points of a cruise that the structure reader reads as one."""


def cruise_runs(sol, tol: Tolerances) -> list[tuple[int, int, tuple[int, ...]]]:
    """(first, last, riding joints) of the cruises of a collocation solution (``tol.cruise``): runs of
    at least CRUISE_POINTS grid points on which the same joints (1-based) ride their velocity bounds
    and every other joint's switching function estimate stays below ``tol.cruise`` times its largest
    magnitude (on a cruise they vanish, :mod:`r3lib.indirect.cruise`), cut to start where a riding
    joint enters its bound and end where one leaves it; the riding joints are those on their
    bounds all through (a joint on its bound in part of it moves freely there; where all three
    are, none is free).  With ``tol.free_bounds`` a run goes on where all three are on their
    bounds at once (a free joint touching its own bound), and where it reaches past the riding
    joints' bounds (after the cruise the free joints' W~ may stay small while they ride their own
    bounds) the cruise is the longest run of one joint on its bound in it that fits."""
    problem = sol.problem
    if tol.cruise <= 0 or problem.objective != "time" or problem.qd_max is None:
        return []
    w = np.abs(sol.switching_functions())
    small = w <= tol.cruise * np.max(w, axis=0)
    on = np.zeros(w.shape, dtype=bool)
    starts, ends, bound_runs = set(), set(), []
    for c in range(3):
        for a, b, _ in constrained_runs(sol.x[:, 3 + c], problem.qd_max[c], tol, f"qd{c + 1}", sol.t, touches=True):
            on[a : b + 1, c] = True
            starts.add((a, c))
            ends.add((b, c))
            bound_runs.append((a, b))
    like = (on | small).all(axis=1) & on.any(axis=1) & (tol.free_bounds | ~on.all(axis=1))
    out = []
    for lo, hi in true_runs(like):
        entries = [k for k, c in starts if lo <= k <= hi]
        exits = [k for k, c in ends if lo <= k <= hi]
        if not entries or not exits:
            continue
        # the cruise: from the first entry in the run to the last exit, else the longest bound run in it
        inner = sorted(((a, b) for a, b in bound_runs if lo <= a and b <= hi), key=lambda r: r[0] - r[1]) \
            if tol.free_bounds else []
        for a, b in [(min(entries), max(exits)), *inner]:
            riding = [c for c in range(3) if on[a : b + 1, c].all()]  # one on its bound in part of it is free
            if b - a + 1 >= CRUISE_POINTS and riding and len(riding) < 3 and any((a, c) in starts for c in riding) \
                    and any((b, c) in ends for c in riding):
                out.append((a, b, tuple(c + 1 for c in riding)))
                break
    return out


def singular_as_cruise(structure: Structure) -> Structure | None:
    """``structure`` with each singular arc of a joint f on which both other joints ride their
    velocity bounds read as a cruise instead, or None if it has no such arc.

    By (C1) the adjoints of f vanish there, so u_f appears in no time derivative of W~_f and the
    singular control cannot be computed (the BVP refuses such an arc,
    :func:`~r3lib.indirect.solution.check_singular_order`): minimum time leaves u_f free, and the
    second criterion chooses it.  The cruise spans the interval on which both ride, [t1, t2], from
    the later entry to the earlier exit; f's arcs that reach into it end at t1 or start at t2, and
    its arcs and touch points inside it become part of its free motion."""
    arcs, touches, converted = list(structure.arcs), list(structure.touches), False
    for arc in (a for a in structure.arcs if a.kind == "singular"):
        others = [structure.arc_at(j, 0.5 * (arc.start + arc.end)) for j in (1, 2, 3) if j != arc.joint]
        riding = [o for o in others if o.kind == "velocity-bound"]
        if arc not in arcs or not (len(riding) == 2 or (riding and all(o.kind in ("velocity-bound", "singular")
                                                                        for o in others))):
            continue  # not in arcs: in a cruise already
        t1, t2 = max(o.start for o in riding), min(o.end for o in riding)
        for j in [arc.joint] + [o.joint for o in others if o.kind == "singular"]:
            mine = [a for a in arcs if a.joint == j and a.kind != "cruise"]
            kept = [a for a in mine if a.end <= t1 or a.start >= t2] + \
                [replace(a, end=t1) for a in mine if a.start < t1 < a.end] + \
                [replace(a, start=t2) for a in mine if a.start < t2 < a.end]
            arcs = [a for a in arcs if a.joint != j or a.kind == "cruise"] + \
                _without_singular_remnants(sorted(kept, key=lambda a: a.start), t1, t2) + [Arc("cruise", j, t1, t2, 0)]
            touches = [s for s in touches if s.joint != j or not t1 <= s.time <= t2]
        converted = True
    if not converted:
        return None
    return replace(structure, arcs=tuple(arcs), touches=tuple(touches), grid_times=())


def _without_singular_remnants(arcs: list[Arc], t1: float, t2: float) -> list[Arc]:
    """The free joint's ``arcs`` outside the cruise [t1, t2] (in time order) with a singular arc
    that ends at t1 or starts at t2 merged into its neighbour away from the cruise.

    (C1) leaves lambda_f = 0 at the cruise's ends, so W~_f and its time derivatives vanish there
    whatever the control: a singular arc that meets the cruise adds junction conditions that hold
    identically.  On benchmark maneuver 49 Newton's matrix was singular for it; on maneuver 30 (remnants
    of 0.4 and 4 ms) the guess could not be integrated, and with the merge 30 is certified.  What the
    collocation shows there is W~_f growing from zero into the neighbouring arc."""
    out = list(arcs)
    for k, a in enumerate(arcs):
        if a.kind != "singular":
            continue
        if a.end == t1 and k > 0 and arcs[k - 1].end == a.start:
            out[k - 1], out[k] = replace(arcs[k - 1], end=t1), None
        elif a.start == t2 and k + 1 < len(arcs) and arcs[k + 1].start == a.end:
            out[k + 1], out[k] = replace(arcs[k + 1], start=t2), None
    return [a for a in out if a is not None]


# --------------------------------------------------------------------------
# The second criterion: the least-energy connection of the free joints
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Connection:
    """The free joints' motion on a cruise: mesh times t (from t1), controls u (mesh points, 3
    joints), states x (mesh points, 6) and the energy int sum u_i^2 over the cruise."""

    t: np.ndarray
    u: np.ndarray
    x: np.ndarray
    energy: float
    law: tuple


@dataclass(frozen=True)
class _CruiseOde:
    """The state equations on a cruise with u_F linear in time over one mesh interval, s in [0, 1]."""

    dae: dict  # x = (x, energy, power integrals), p = (u_F at both ends, h, d)
    control: ca.Function  # (x, u_F, d) -> u (3)

    def integrator(self, n_out: int = 0) -> ca.Function:
        """CVODES over one mesh interval: its end (n_out = 0) or n_out equidistant points in (0, 1]."""
        grid = [1.0] if n_out == 0 else list(np.linspace(0, 1, n_out + 1)[1:])
        return ca.integrator("cruise", "cvodes", self.dae, 0.0, grid, {"abstol": 1e-12, "reltol": 1e-12})

    def steps(self, rk_steps: int) -> ca.Function:
        """The NLP's integrator over one mesh interval: the classical RK4 in ``rk_steps`` equal steps
        of s, one SX expression (x0, p) -> xf whose exact derivatives IPOPT evaluates fast;
        :func:`connection_samples` measures its error against CVODES."""
        return _rk4_steps(self.dae, rk_steps)


def _rk4_steps(dae: dict, rk_steps: int) -> ca.Function:
    """x(1) from x(0) = x0 of x' = ode(x, s, p) on s in [0, 1] by ``rk_steps`` classical RK4 steps
    (``xf``), and x at the steps' inner ends s = 1/rk_steps, ..., 1 - 1/rk_steps (``inner``, one
    column each)."""
    x, s, p = dae["x"], dae["t"], dae["p"]
    f = ca.Function("cruise_ode", [x, s, p], [dae["ode"]])
    x0 = ca.SX.sym("x0", x.numel())
    h, y, inner = 1.0 / rk_steps, x0, []
    for i in range(rk_steps):
        k1 = f(y, i * h, p)
        k2 = f(y + 0.5 * h * k1, (i + 0.5) * h, p)
        k3 = f(y + 0.5 * h * k2, (i + 0.5) * h, p)
        k4 = f(y + h * k3, (i + 1) * h, p)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        inner.append(y)
    return ca.Function("cruise_rk", [x0, p], [y, ca.horzcat(*inner[:-1])], ["x0", "p"], ["xf", "inner"])


@functools.lru_cache(maxsize=None)
def cruise_ode(law: tuple) -> _CruiseOde:
    """x' = (qd, a + B u) with u_C from qdd_C = 0 and u_F = (1 - s) u_F0 + s u_F1, and the integrals;
    built once per law (the load is the parameter d[0])."""
    riding, free = cruise_joints(law)
    n = len(free)
    x, s = ca.SX.sym("x", NX), ca.SX.sym("s")
    u0, u1, h, d = ca.SX.sym("u0", n), ca.SX.sym("u1", n), ca.SX.sym("h"), ca.SX.sym("d", 3)
    uf = ca.SX.sym("uf", n)
    a, b = split_dynamics(x, d[0])
    control = ca.Function("cruise_u", [x, uf, d], [_boundary_controls(a, b, riding, free, uf)])
    u_s = control(x, (1 - s) * u0 + s * u1, d)
    qdd = a + ca.mtimes(b, u_s)
    e = ca.SX.sym("e", 2)
    dae = {"x": ca.vertcat(x, e), "t": s, "p": ca.vertcat(u0, u1, h, d),
           "ode": h * ca.vertcat(x[3:], qdd, integrand("energy", x[3:], u_s), integrand("power", x[3:], u_s))}
    return _CruiseOde(dae, control)


def connect(problem, law, x1: np.ndarray, x2_free: np.ndarray, duration: float,
            intervals: int = CRUISE_INTERVALS, rk_steps: int = RK_STEPS[0]) -> Connection:
    """The second criterion's motion on a cruise: from x(t1) = ``x1`` to the free joints' states
    ``x2_free`` (q and qd in :func:`free_slots` order) at t1 + ``duration``, the riding joint on
    its bound, least int sum u_i^2 dt, every bound kept with :data:`BOUND_MARGIN` at the mesh
    points and at :data:`PATH_POINTS` - 1 RK4 steps between each two (direct multiple shooting
    with ``rk_steps`` RK4 steps per interval, IPOPT).  Raises ConvergenceError if IPOPT fails."""
    riding, free = cruise_joints(law)
    slots = free_slots(free)
    ode = cruise_ode(tuple(law))
    step = ode.steps(rk_steps)
    d = ca.DM(problem.arc_parameters())
    h = duration / intervals
    keep = 1 - BOUND_MARGIN
    opti = ca.Opti()
    uf = opti.variable(len(free), intervals + 1)
    xs = opti.variable(NX, intervals + 1)
    opti.subject_to(xs[:, 0] == ca.DM(x1[:NX]))
    energy = 0
    for k in range(intervals):
        out = step(x0=ca.vertcat(xs[:, k], 0, 0), p=ca.vertcat(uf[:, k], uf[:, k + 1], h, d))
        opti.subject_to(xs[:, k + 1] == out["xf"][:NX])
        energy += out["xf"][NX]
        for n in range(rk_steps // PATH_POINTS - 1, rk_steps - 1, rk_steps // PATH_POINTS):  # between the mesh points
            s = (n + 1) / rk_steps
            x_n = out["inner"][:NX, n]
            _keep_bounds(opti, problem, free, x_n, ode.control(x_n, (1 - s) * uf[:, k] + s * uf[:, k + 1], d)[riding])
    opti.subject_to(xs[slots, intervals] == ca.DM(x2_free))
    for k in range(intervals + 1):
        u_k = ode.control(xs[:, k], uf[:, k], d)
        opti.subject_to(opti.bounded(-keep * problem.umax, u_k, keep * problem.umax))
        if k not in (0, intervals):  # the states at the ends are given (a free joint may start or end on a bound)
            _keep_bounds(opti, problem, free, xs[:, k])
    opti.minimize(energy)
    start = np.linspace(0, 1, intervals + 1)
    opti.set_initial(xs, np.outer(x1[:NX], 1 - start) + np.outer(_end_guess(x1, slots, x2_free, riding, duration),
                                                                   start))
    opti.set_initial(uf, 0.0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10, "max_iter": 500,
                                                 "hessian_approximation": "limited-memory"})
    try:
        sol = opti.solve()
    except RuntimeError as err:
        raise ConvergenceError(f"the second criterion's connection on the cruise [{duration:.4g} s] did not "
                               f"converge: {opti.stats()['return_status']}") from err
    x = np.array(sol.value(xs)).T
    u_f = np.array(sol.value(uf)).reshape(len(free), -1).T
    u = np.array([np.array(ode.control(x[k], u_f[k], d)).ravel() for k in range(intervals + 1)])
    return Connection(np.linspace(0, duration, intervals + 1), u, x, float(sol.value(energy)), tuple(law))


def _keep_bounds(opti: ca.Opti, problem, free: list[int], x, u_riding=None) -> None:
    """The connection's path constraints at one point: the free joints' |qd_j| and |q_j|, and the
    riding joints' controls ``u_riding`` (their u follows from qdd_C = 0), kept
    :data:`BOUND_MARGIN` inside their bounds.  The free joints' controls are linear between the
    mesh points, so their bounds there hold where they hold at the mesh points."""
    keep = 1 - BOUND_MARGIN
    for j in free:
        for bounds, k in ((problem.qd_max, 3 + j), (problem.q_max, j)):
            if bounds is not None:
                opti.subject_to(opti.bounded(-keep * bounds[j], x[k], keep * bounds[j]))
    if u_riding is not None:
        opti.subject_to(opti.bounded(-keep * problem.umax, u_riding, keep * problem.umax))


def _end_guess(x1, slots, x2_free, riding: list[int], duration: float) -> np.ndarray:
    """x(t2) for the straight-line start of :func:`connect`: the riding joints moved on, x_F given."""
    x2 = np.array(x1[:NX], dtype=float)
    x2[riding] += x1[[3 + c for c in riding]] * duration
    x2[slots] = x2_free
    return x2


def connection_samples(problem, conn: Connection, per_interval: int) -> tuple[np.ndarray, ...]:
    """Dense values along a connection, integrated from its mesh values at ``per_interval`` points
    per mesh interval and the first mesh point: t (n,) from t1, x (n, 6), u (n, 3), the integrals
    int sum u_i^2 and int sum (qd_i u_i)^2 from t1 (n, 2), and the largest mismatch between an
    interval's integrated end and the next mesh state."""
    ode = cruise_ode(conn.law)
    dense = ode.integrator(per_interval)
    free = cruise_joints(conn.law)[1]
    d = np.asarray(problem.arc_parameters(), dtype=float)
    s = np.linspace(0, 1, per_interval + 1)[1:]
    ts, xs, us, qs, gap = [conn.t[:1]], [conn.x[:1]], [conn.u[:1]], [np.zeros((1, 2))], 0.0
    for k in range(len(conn.t) - 1):
        h = conn.t[k + 1] - conn.t[k]
        p = np.r_[conn.u[k, free], conn.u[k + 1, free], h, d]
        out = np.array(dense(x0=np.r_[conn.x[k], 0.0, 0.0], p=p)["xf"]).T
        gap = max(gap, float(np.max(np.abs(out[-1, :NX] - conn.x[k + 1]))))
        ts.append(conn.t[k] + s * h)
        xs.append(out[:, :NX])
        us.append(np.array([np.array(ode.control(out[n, :NX], (1 - sk) * conn.u[k, free] + sk * conn.u[k + 1, free],
                                                 d)).ravel() for n, sk in enumerate(s)]))
        qs.append(qs[-1][-1] + out[:, NX:])
    return np.concatenate(ts), np.vstack(xs), np.vstack(us), np.vstack(qs), gap
