"""Radau IIA (Legendre-Gauss-Radau) collocation: a second, independent direct method (issue 17, route B).

On a mesh 0 = s_0 < s_1 < ... < s_K = tf of K elements, each of length h_k, the
states are polynomials of degree d on every element, continuous across element
boundaries, and collocate the ODE at the d Radau IIA points
t_kj = s_k + c_j h_k (c_1 < ... < c_d = 1, the roots of P_d - P_{d-1} on [0, 1]):

    sum_{r=0..d} D_rj x_kr = h_k f(x_kj, u_kj),   j = 1..d,                  (R1)

where x_k0 = x(s_k) and x_kj = x(t_kj) (so x_kd = x_{k+1,0}), and D_rj = l_r'(c_j)
are the derivatives of the Lagrange polynomials on 0 = c_0, c_1..c_d.  The
controls are the values u_kj at the collocation points only.  For a Mayer state
x7' = L(qd, u) (eq. 14), (R1) integrates the cost with the Radau quadrature
sum_k h_k sum_j b_j L(x_kj, u_kj), b_j = int_0^1 l_j(c) dc (R2).  The scheme has
stage order d and (at the element boundaries) order 2d - 1 for smooth solutions:
d = 3 gives order 5.  Bounds (eqs. 9-11) are box constraints at every
state point and every control point.

Nothing here is shared with the Hermite-Simpson transcription of
:mod:`~r3lib.collocation.transcription` (cubic states, linear controls, midpoint
collocation): only the problem statement (:class:`~r3lib.problem.Problem`,
the model's ODE of eqs. 13-14) is common.  CasADi differentiates the NLP
(exact Jacobian and Hessian), IPOPT solves it.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConvergenceError
from ..model import integrand
from ..problem import Problem
from .dircol import robot_ode

NQ, NX, NU = 3, 7, 3
"""Joints; states (q, qd, x7) of eqs. 12-14; controls."""


@functools.lru_cache(maxsize=None)
def radau_coefficients(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c, D, b): the nodes c_0 = 0, c_1..c_d = 1 of Radau IIA, the differentiation matrix
    D[r, j-1] = l_r'(c_j) of (R1), (d + 1, d), and the quadrature weights b_j of (R2), (d,)."""
    if int(d) < 1:
        raise ValueError(f"Radau collocation needs d >= 1 points per element, got {d!r}")
    c = np.concatenate([[0.0], np.asarray(ca.collocation_points(int(d), "radau"), float)])
    dmat = np.zeros((d + 1, d))
    b = np.zeros(d)
    for r in range(d + 1):
        poly = np.poly1d([1.0])
        for m in range(d + 1):
            if m != r:
                poly *= np.poly1d([1.0, -c[m]]) / (c[r] - c[m])
        dmat[r] = np.polyder(poly)(c[1:])
        if r > 0:
            b[r - 1] = np.polyint(poly)(1.0)
    return c, dmat, b


def lagrange_basis(nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
    """L[i, r] = l_r(s_i): the Lagrange polynomials on ``nodes`` at the points ``s``."""
    s = np.atleast_1d(np.asarray(s, float))
    out = np.ones((len(s), len(nodes)))
    for r, cr in enumerate(nodes):
        for m, cm in enumerate(nodes):
            if m != r:
                out[:, r] *= (s - cm) / (cr - cm)
    return out


@dataclass(frozen=True)
class SmoothControl:
    """A window [lo, hi] (normalized time) where the controls u_{joint+1} at the collocation points
    lie on one polynomial of ``degree`` (R3).  Where c_i = qd_i^2 vanishes with W_i (the regular
    singular point of J3, chapter 6) the cost hardly depends on u_i at single collocation points,
    and the pointwise controls of (R1) oscillate between the bounds; the optimal u_i is smooth there."""

    joint: int
    lo: float
    hi: float
    degree: int = 6

    def basis(self, tau: np.ndarray) -> np.ndarray:
        """Chebyshev polynomials T_0..T_degree on [lo, hi] at the normalized times ``tau``."""
        s = (2 * np.asarray(tau, float) - self.lo - self.hi) / (self.hi - self.lo)
        return np.polynomial.chebyshev.chebvander(s, self.degree)


@dataclass(frozen=True)
class RadauMesh:
    """Element boundaries (normalized to [0, 1]), the number d of Radau points per element and
    the windows of :class:`SmoothControl` (R3)."""

    tau: np.ndarray
    d: int = 3
    smooth: tuple = ()

    def __post_init__(self) -> None:
        tau = np.asarray(self.tau, float)
        if tau.ndim != 1 or len(tau) < 2 or tau[0] != 0.0 or tau[-1] != 1.0 or np.any(np.diff(tau) <= 0):
            raise ValueError("element boundaries must increase strictly from 0 to 1")
        object.__setattr__(self, "tau", tau)
        radau_coefficients(self.d)

    @property
    def elements(self) -> int:
        return len(self.tau) - 1

    def times(self, tf: float) -> np.ndarray:
        """All state points: 0, then t_k1..t_kd of every element, (K d + 1,)."""
        c = radau_coefficients(self.d)[0]
        h = np.diff(self.tau)
        inner = self.tau[:-1, None] + h[:, None] * c[None, 1:]
        return tf * np.concatenate([[0.0], inner.ravel()])

    def bisected(self, times: int = 1) -> "RadauMesh":
        """Every element halved ``times`` times (the refinement of a convergence study)."""
        tau = self.tau
        for _ in range(int(times)):
            tau = np.sort(np.concatenate([tau, (tau[:-1] + tau[1:]) / 2]))
        return RadauMesh(tau, self.d, self.smooth)

    def window_points(self, window: SmoothControl) -> np.ndarray:
        """Indices of the collocation points (into the (K d,) controls) inside a window."""
        t = self.times(1.0)[1:]
        return np.flatnonzero((t >= window.lo) & (t <= window.hi))


@functools.lru_cache(maxsize=None)
def _control_jacobian(objective: str) -> ca.Function:
    """(x, u, m_L) -> (df/du)^T, (3, 7), of the robot's ODE f(x, u, m_L) (eqs. 13-14,
    :func:`~r3lib.collocation.dircol.robot_ode`: the problem statement, not its discretization)."""
    x, u, ml = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("mL")
    return ca.Function("fu", [x, u, ml], [ca.jacobian(robot_ode(objective)(x, u, ml), u).T])


def _assembly(mesh: RadauMesh) -> tuple[ca.DM, np.ndarray]:
    """The sparse (K d + 1, K d) matrix A with (X A)[:, k d + j - 1] = sum_r D_rj x_kr of (R1),
    and the element index of every collocation point."""
    _, dmat, _ = radau_coefficients(mesh.d)
    d, k = mesh.d, mesh.elements
    rows, cols, vals = [], [], []
    for e in range(k):
        for j in range(d):
            for r in range(d + 1):
                rows.append(e * d + r)
                cols.append(e * d + j)
                vals.append(dmat[r, j])
    a = ca.DM(ca.Sparsity.triplet(k * d + 1, k * d, rows, cols), vals)
    return a, np.repeat(np.arange(k), d)


@dataclass(frozen=True)
class RadauNLP:
    """The NLP of (R1) for the robot on one mesh: w = (vec X, vec U[, tf]), X (7, K d + 1), U (3, K d)."""

    mesh: RadauMesh
    objective: str
    solver: ca.Function
    build_seconds: float

    @property
    def free_tf(self) -> bool:
        return self.objective == "time"

    @property
    def npoints(self) -> int:
        return self.mesh.elements * self.mesh.d

    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (K d + 1, 7) and controls (K d, 3) from the NLP vector."""
        nxs = NX * (self.npoints + 1)
        x = np.reshape(w[:nxs], (self.npoints + 1, NX))
        u = np.reshape(w[nxs:nxs + NU * self.npoints], (self.npoints, NU))
        return x, u


@functools.lru_cache(maxsize=16)
def _robot_nlp(objective: str, tau: tuple, d: int, smooth: tuple, tol: float, max_iter: int) -> RadauNLP:
    t0 = time.perf_counter()
    mesh = RadauMesh(np.array(tau), d, smooth)
    n = mesh.elements * d
    free_tf = objective == "time"
    ncoef = sum(win.degree + 1 for win in smooth)
    w = ca.MX.sym("w", NX * (n + 1) + NU * n + int(free_tf) + ncoef)
    p = ca.MX.sym("p", 1 + int(not free_tf))  # load [, tf]
    x = ca.reshape(w[:NX * (n + 1)], NX, n + 1)
    u = ca.reshape(w[NX * (n + 1):NX * (n + 1) + NU * n], NU, n)
    tf = w[NX * (n + 1) + NU * n] if free_tf else p[1]
    a, element = _assembly(mesh)
    h = ca.DM(np.diff(mesh.tau)[element]).T * tf
    rhs = robot_ode(objective).map(n)(x[:, 1:], u, p[0])
    g = [ca.vec(ca.mtimes(x, a) - rhs * ca.repmat(h, NX, 1))]
    first = NX * (n + 1) + NU * n + int(free_tf)
    for win in smooth:  # (R3): u_i(t_kj) = sum_m a_m T_m(t_kj) in the window
        idx = mesh.window_points(win)
        coef = w[first:first + win.degree + 1]
        g.append(u[win.joint, idx.tolist()].T - ca.mtimes(ca.DM(win.basis(mesh.times(1.0)[1:][idx])), coef))
        first += win.degree + 1
    g = ca.vertcat(*g)
    f = tf if free_tf else x[NX - 1, n]
    options = {"print_time": False, "ipopt": {
        "tol": tol, "max_iter": max_iter, "print_level": 0, "sb": "yes", "bound_relax_factor": 0.0,
        "honor_original_bounds": "yes", "mu_strategy": "adaptive", "acceptable_iter": 0}}
    solver = ca.nlpsol("radau", "ipopt", {"x": w, "p": p, "f": f, "g": g}, options)
    return RadauNLP(mesh, objective, solver, time.perf_counter() - t0)


@dataclass(frozen=True)
class RadauSolution:
    """A converged Radau IIA solution: states at all points, controls at the collocation points."""

    problem: Problem
    mesh: RadauMesh
    tf: float
    x: np.ndarray  # (K d + 1, 7) at mesh.times(tf)
    u: np.ndarray  # (K d, 3) at the collocation points mesh.times(tf)[1:]
    objective: float
    iterations: int
    seconds: float
    multipliers: np.ndarray  # (K d, 7) IPOPT's multipliers mu_kj of (R1)

    @property
    def t(self) -> np.ndarray:
        return self.mesh.times(self.tf)

    @property
    def boundaries(self) -> np.ndarray:
        return self.mesh.tau * self.tf

    def _element(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        if np.any(t < -1e-12) or np.any(t > self.tf * (1 + 1e-12)):
            raise ValueError(f"times must lie in [0, tf] = [0, {self.tf:g}]")
        s = self.boundaries
        k = np.clip(np.searchsorted(s, t, side="right") - 1, 0, self.mesh.elements - 1)
        return k, (t - s[k]) / (s[k + 1] - s[k])

    def state(self, t) -> np.ndarray:
        """The degree-d state polynomial of each element at times t, (len(t), 7)."""
        k, s = self._element(t)
        c = radau_coefficients(self.mesh.d)[0]
        d = self.mesh.d
        out = np.empty((len(k), NX))
        for i, (e, si) in enumerate(zip(k, s)):
            out[i] = lagrange_basis(c, [si])[0] @ self.x[e * d:e * d + d + 1]
        return out

    def control(self, t) -> np.ndarray:
        """The degree-(d-1) polynomial through the controls of each element at times t, (len(t), 3);
        for d = 1 the element's constant control."""
        k, s = self._element(t)
        c = radau_coefficients(self.mesh.d)[0][1:]
        d = self.mesh.d
        out = np.empty((len(k), NU))
        for i, (e, si) in enumerate(zip(k, s)):
            out[i] = lagrange_basis(c, [si])[0] @ self.u[e * d:e * d + d]
        return out

    def switching_functions(self) -> tuple[np.ndarray, np.ndarray]:
        """(W, c) at the collocation points, (K d, 3) each: W_i = lambda_2^T B e_i / lambda_7 with the
        adjoint estimates lambda_kj proportional to mu_kj (the stationarity of the NLP Lagrangian in
        u_kj is mu_kj^T f_u = 0 off the bounds, eq. 22), B = dqdd/du = M^-1 D, and c_i the weight of
        u_i^2 in the integrand (1 for J2, qd_i^2 for J3).  dH/du_i = W_i + 2 c_i u_i (eq. 26)."""
        jac = _control_jacobian(self.problem.objective).map(len(self.u))
        fu = np.array(jac(self.x[1:].T, self.u.T, self.problem.load)).reshape(NU, len(self.u), NX).transpose(1, 0, 2)
        mu = self.multipliers
        w = np.einsum("kij,kj->ki", fu[:, :, NQ:2 * NQ], mu[:, NQ:2 * NQ]) / mu[:, NX - 1:NX]
        c = np.ones_like(w) if self.problem.objective == "energy" else self.x[1:, NQ:2 * NQ] ** 2
        return w, c

    def integral(self, objective: str) -> float:
        """int_0^tf L dt of eq. 7 or 8 by the Radau quadrature (R2) on the collocation values."""
        _, _, b = radau_coefficients(self.mesh.d)
        h = np.diff(self.boundaries)
        qd = self.x[1:, NQ:2 * NQ]
        values = np.asarray(integrand(objective, qd.T, self.u.T), float)
        return float(np.sum(np.repeat(h, self.mesh.d) * np.tile(b, self.mesh.elements) * values))

    def integrals(self) -> dict[str, float]:
        """Energy (eq. 7) and power (eq. 8) integrals by the quadrature (R2)."""
        return {name: self.integral(name) for name in ("energy", "power")}


def _bounds(problem: Problem, nlp: RadauNLP) -> tuple[np.ndarray, np.ndarray]:
    """Box bounds of w: eqs. 9-11 at every point, boundary values (eq. 5) fixed, x7(0) = 0, tf > 0."""
    n = nlp.npoints
    inf = np.full(NQ, np.inf)
    x_hi = np.concatenate([inf if problem.q_max is None else problem.q_max,
                           inf if problem.qd_max is None else problem.qd_max, [np.inf]])
    xlo, xhi = np.tile(-x_hi, (n + 1, 1)), np.tile(x_hi, (n + 1, 1))
    xlo[0] = xhi[0] = problem.x0
    xlo[-1, :2 * NQ] = xhi[-1, :2 * NQ] = problem.xf
    ulo, uhi = np.full((n, NU), -problem.umax), np.full((n, NU), problem.umax)
    tf = [0.0] if nlp.free_tf else []
    lo = np.concatenate([xlo.ravel(), ulo.ravel(), tf])
    hi = np.concatenate([xhi.ravel(), uhi.ravel(), [np.inf] if nlp.free_tf else []])
    return lo, hi


def _guess(problem: Problem, mesh: RadauMesh, guess, tf_guess: float) -> tuple[np.ndarray, np.ndarray, float]:
    """States and controls to start from: a solution with ``state``/``control`` (Radau or
    Hermite-Simpson) interpolated, or q linear, qd = 0, u = 0."""
    if guess is None:
        t = mesh.times(tf_guess)
        s = t / tf_guess
        q = np.asarray(problem.q0) + s[:, None] * (np.asarray(problem.qf) - np.asarray(problem.q0))
        return np.column_stack([q, np.zeros((len(t), NX - NQ))]), np.zeros((len(t) - 1, NU)), tf_guess
    tf = guess.tf if problem.tf is None else problem.tf
    t = mesh.times(guess.tf)
    return guess.state(t), guess.control(t[1:]), tf


def _fit(window: SmoothControl, mesh: RadauMesh, u: np.ndarray) -> np.ndarray:
    """Least-squares coefficients of (R3) for the guessed controls."""
    idx = mesh.window_points(window)
    if len(idx) < window.degree + 1:
        raise ValueError(f"the smooth-control window [{window.lo:g}, {window.hi:g}] holds {len(idx)} collocation "
                         f"points, fewer than the {window.degree + 1} coefficients of its polynomial")
    return np.linalg.lstsq(window.basis(mesh.times(1.0)[1 + idx]), u[idx, window.joint], rcond=None)[0]


def solve_radau(problem: Problem, mesh: RadauMesh | int, guess=None, tol: float = 1e-12,
                max_iter: int = 3000) -> RadauSolution:
    """Solve ``problem`` by Radau IIA collocation (R1) on ``mesh`` (a :class:`RadauMesh`, or a number
    of equal elements with d = 3).  ``guess``: a solution (anything with tf, state(t), control(t))
    interpolated onto the mesh, or None for the paper's guess (q linear, qd = 0, u = 0; tf = 1 s
    for the minimum time).  Raises ConvergenceError unless IPOPT succeeds."""
    if isinstance(mesh, (int, np.integer)):
        mesh = RadauMesh(np.linspace(0.0, 1.0, int(mesh) + 1))
    nlp = _robot_nlp(problem.objective, tuple(mesh.tau), mesh.d, tuple(mesh.smooth), float(tol), int(max_iter))
    x0, u0, tf0 = _guess(problem, mesh, guess, 1.0 if problem.tf is None else problem.tf)
    lo, hi = _bounds(problem, nlp)
    coefs = [_fit(win, mesh, u0) for win in mesh.smooth]
    w0 = np.concatenate([x0.ravel(), u0.ravel(), [tf0] if nlp.free_tf else [], *coefs])
    lo = np.concatenate([lo, np.full(sum(len(c) for c in coefs), -np.inf)])
    hi = np.concatenate([hi, np.full(sum(len(c) for c in coefs), np.inf)])
    p = [problem.load] if nlp.free_tf else [problem.load, problem.tf]
    start = time.perf_counter()
    res = nlp.solver(x0=np.clip(w0, lo, hi), lbx=lo, ubx=hi, lbg=0, ubg=0, p=p)
    seconds = time.perf_counter() - start
    stats = nlp.solver.stats()
    if stats["return_status"] != "Solve_Succeeded":
        raise ConvergenceError(f"IPOPT did not converge on {mesh.elements} Radau elements (d = {mesh.d}): "
                               f"{stats['return_status']} after {stats['iter_count']} iterations",
                               {"status": stats["return_status"], "elements": mesh.elements})
    w = np.array(res["x"]).ravel()
    x, u = nlp.split(w)
    tf = float(w[NX * (nlp.npoints + 1) + NU * nlp.npoints]) if nlp.free_tf else float(problem.tf)
    mu = np.reshape(np.array(res["lam_g"]).ravel()[:NX * nlp.npoints], (nlp.npoints, NX))
    return RadauSolution(problem, mesh, tf, x, u, float(res["f"]), int(stats["iter_count"]), seconds, mu)
