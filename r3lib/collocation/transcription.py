"""The Hermite-Simpson transcription of DIRCOL (paper sec. 3.3, Table 1, Remarks 1-2), for any ODE.

The discretization of von Stryk's DIRCOL: on a grid 0 = t_1 < ... < t_N = tf
the controls are continuous and piecewise linear, the states continuously
differentiable and piecewise cubic (Hermite interpolation of x_k and
f(x_k, u_k)), and the ODE is collocated at the interval midpoints
(Hermite-Simpson with the midpoint control the mean of its neighbours):

    x_c = (x_k + x_{k+1}) / 2 + h_k / 8 (f_k - f_{k+1}),   u_c = (u_k + u_{k+1}) / 2,
    0 = x_{k+1} - x_k - h_k / 6 (f_k + 4 f(x_c, u_c) + f_{k+1}).

Bounds on states and controls are box constraints at the grid points
(Remark 1), so the NLP has only the 7 (N - 1) defect equations.  The
variables are x and u at the grid points (and tf for the minimum-time
problem) without the fixed boundary values; for the paper's problem that is
NY = 10 N - 12 (Table 1).  IPOPT solves the NLP through CasADi with exact
sparse first and second derivatives.

The adjoint estimates (:mod:`r3lib.collocation.solve`) come from the defect
multipliers; :mod:`r3lib.collocation.dircol` applies :func:`transcribe` (generic:
any CasADi ODE ``f(x, u[, theta])``) to a :class:`~r3lib.problem.Problem`.

Speed: the Jacobian and the Hessian of the Lagrangian are assembled from
the exact derivatives of one interval (:func:`interval_functions`), mapped
over the grid, instead of letting CasADi differentiate the whole NLP; the
caller may pass these two interval functions compiled to C
(:mod:`r3lib.codecache`).  See ``benchmarks/collocation.py``.
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..quiet import quiet_c_stdout


# --------------------------------------------------------------------------
# Generic Hermite-Simpson transcription
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Transcription:
    """A Hermite-Simpson NLP for ``ode`` on the normalized grid ``tau``.

    The full variable vector is z = (x_1..x_N, u_1..u_N, tf) with the states
    of grid point k at z[k nx : (k+1) nx]; the NLP variables w are the
    entries of z that are not fixed (boundary values, and tf when it is
    prescribed).  The parameter vector p holds the fixed entries in the
    order of :meth:`fixed_indices`: start values, end values, then tf.
    """

    ode: ca.Function
    tau: np.ndarray
    free_tf: bool
    fixed_start: tuple[int, ...]
    fixed_end: tuple[int, ...]
    mayer_state: int | None
    solver: ca.Function
    free: np.ndarray
    nzjac: float
    build_seconds: float
    nlp_solver: str = "ipopt"
    smoothing: float | None = None

    @property
    def n_slack(self) -> int:
        """Slack variables of the total variation term (:func:`smoothing_terms`): one per control
        and interval, after the free entries of z in the NLP's variables."""
        return self.nu * (self.n - 1) if self.smoothing else 0

    @property
    def nx(self) -> int:
        return self.ode.size1_in(0)

    @property
    def nu(self) -> int:
        return self.ode.size1_in(1)

    @property
    def n(self) -> int:
        return len(self.tau)

    @property
    def ny(self) -> int:
        """Number of free NLP variables (Table 1: NY)."""
        return len(self.free)

    @property
    def nleq(self) -> int:
        """Number of equality constraints (Table 1: NLEQ)."""
        return self.nx * (self.n - 1)

    @property
    def nz(self) -> int:
        return (self.nx + self.nu) * self.n + 1

    def pack(self, x: np.ndarray, u: np.ndarray, tf: float) -> np.ndarray:
        """Full vector z from states (N, nx), controls (N, nu) and tf."""
        return np.concatenate([np.ravel(x), np.ravel(u), [tf]])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """States (N, nx), controls (N, nu) and tf from a full vector z."""
        nxs = self.nx * self.n
        x = np.reshape(z[:nxs], (self.n, self.nx))
        u = np.reshape(z[nxs : nxs + self.nu * self.n], (self.n, self.nu))
        return x, u, float(z[-1])

    def fixed_indices(self) -> np.ndarray:
        """Positions in z of the fixed entries, in the order of the parameter vector."""
        return _fixed_indices(self.nx, self.nu, self.n, self.fixed_start, self.fixed_end, self.free_tf)

    def parameters(self, x_start: np.ndarray, x_end: np.ndarray, tf: float, theta=()) -> np.ndarray:
        """The parameter vector p: fixed start values, fixed end values[, tf], ODE parameters theta."""
        p = [np.asarray(x_start, float)[list(self.fixed_start)], np.asarray(x_end, float)[list(self.fixed_end)]]
        if not self.free_tf:
            p.append([float(tf)])
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        if len(theta) != n_theta(self.ode):
            raise ValueError(f"the ODE has {n_theta(self.ode)} parameters, got {len(theta)}")
        return np.concatenate(p + [theta])


def _fixed_indices(nx: int, nu: int, n: int, fixed_start, fixed_end, free_tf: bool) -> np.ndarray:
    last = (n - 1) * nx
    tf = [] if free_tf else [(nx + nu) * n]
    return np.array(list(fixed_start) + [last + i for i in fixed_end] + tf, dtype=int)


def n_theta(ode: ca.Function) -> int:
    """Number of constant ODE parameters: the size of the optional third input of ``ode``."""
    return ode.size1_in(2) if ode.n_in() > 2 else 0


def interval_functions(ode: ca.Function) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The DIRCOL defect of one interval, its Jacobian and the Hessian of nu^T defect (CasADi SX).

    Local variables zeta = (x_k, u_k, x_{k+1}, u_{k+1}, tf) and h = tf dtau:
    x_c = (x_k + x_{k+1})/2 + h/8 (f_k - f_{k+1}), u_c = (u_k + u_{k+1})/2,
    defect = x_{k+1} - x_k - h/6 (f_k + 4 f(x_c, u_c) + f_{k+1}).
    ``ode`` is f(x, u) or f(x, u, theta) with constant parameters theta.
    """
    nx, nu = ode.size1_in(0), ode.size1_in(1)
    zeta = ca.SX.sym("zeta", 2 * (nx + nu) + 1)
    dtau = ca.SX.sym("dtau")
    theta = ca.SX.sym("theta", n_theta(ode))
    nu_k = ca.SX.sym("nu", nx)
    xk, uk = zeta[:nx], zeta[nx : nx + nu]
    xk1, uk1 = zeta[nx + nu : 2 * nx + nu], zeta[2 * nx + nu : 2 * (nx + nu)]
    h = zeta[-1] * dtau

    def f(x, u):
        return ode(x, u, theta) if n_theta(ode) else ode(x, u)

    fk, fk1 = f(xk, uk), f(xk1, uk1)
    x_mid = (xk + xk1) / 2 + h / 8 * (fk - fk1)
    defect = xk1 - xk - h / 6 * (fk + 4 * f(x_mid, (uk + uk1) / 2) + fk1)
    jac = ca.jacobian(defect, zeta)
    hess = ca.triu(ca.hessian(ca.dot(nu_k, defect), zeta)[0])
    return (
        ca.Function(f"{ode.name()}_defect", [zeta, dtau, theta], [defect]),
        ca.Function(f"{ode.name()}_defect_jac", [zeta, dtau, theta], [jac]),
        ca.Function(f"{ode.name()}_defect_hess", [zeta, dtau, theta, nu_k], [hess]),
    )


def _local_indices(nx: int, nu: int, n: int) -> np.ndarray:
    """(2 (nx + nu) + 1, N - 1): position in z of each local variable of each interval."""
    k = np.arange(n - 1)
    xs = [k * nx + i for i in range(nx)]
    us = [nx * n + k * nu + j for j in range(nu)]
    rows = xs + us + [r + nx for r in xs] + [r + nu for r in us] + [np.full(n - 1, (nx + nu) * n)]
    return np.array(rows)


def _scatter(local_sp: ca.Sparsity, local: np.ndarray, pos: np.ndarray, shape: tuple[int, int], hessian: bool):
    """Sum the stacked per-interval nonzeros into one sparse matrix in the free variables.

    Returns (sparsity, A) with global nonzeros = A @ (local nonzeros of all
    intervals).  Jacobian: local row r of interval k is row k nx + r.  Hessian
    (``hessian=True``): rows are variables too, kept in the upper triangle.
    """
    lr, lc = (np.array(v) for v in local_sp.get_triplet())
    nnz, nx = local_sp.nnz(), local_sp.size1()
    rows, cols, src = [], [], []
    for k in range(local.shape[1]):
        col = pos[local[lc, k]]
        row = pos[local[lr, k]] if hessian else k * nx + lr
        keep = (col >= 0) & (row >= 0)
        a, b = row[keep], col[keep]
        if hessian:
            a, b = np.minimum(a, b), np.maximum(a, b)
        rows.append(a)
        cols.append(b)
        src.append(k * nnz + np.flatnonzero(keep))
    rows, cols, src = (np.concatenate(v).tolist() for v in (rows, cols, src))
    sp, mapping = ca.Sparsity.triplet(shape[0], shape[1], rows, cols, True)
    a = ca.DM(ca.Sparsity.triplet(sp.nnz(), nnz * local.shape[1], list(mapping), src), 1.0)
    return sp, a


def _selection(nz: int, idx: np.ndarray) -> ca.DM:
    """The nz x len(idx) 0/1 matrix that puts a vector at the positions idx of z."""
    return ca.DM(ca.Sparsity.triplet(nz, len(idx), idx.tolist(), list(range(len(idx)))), 1.0)




NLP_SOLVERS = ("ipopt", "sqp")
"""IPOPT (interior point, the default) or CasADi's SQP method with qpOASES (active set, like NPSOL)."""


def _sqp_options(tol: float, max_iter: int) -> dict:
    """CasADi's sqpmethod with the sparse active-set QP solver qpOASES, exact Hessian, no output."""
    quiet = {"print_time": False, "print_header": False, "print_iteration": False, "print_status": False}
    return {
        **quiet,
        "qpsol": "qpoases",
        "qpsol_options": {"printLevel": "none", "sparse": True, "error_on_fail": False},
        "max_iter": max_iter,
        "tol_pr": tol,
        "tol_du": tol,
        "error_on_fail": False,
    }


def smoothing_terms(z, w, nx: int, nu: int, n: int, weight: float):
    """The total variation of the controls, weight sum_{k,j} |u_{k+1,j} - u_{k,j}|, as slack
    variables s >= |u_{k+1} - u_k| (linear constraints u_{k+1} - u_k - s <= 0 and
    u_k - u_{k+1} - s <= 0): (s, weight sum s, the constraints, their constant Jacobian in (w, s)).

    On a velocity-constrained arc (Remark 4), and where a joint barely affects tf, the
    minimum-time NLP hardly fixes the controls, and they alternate between grid points; the term
    makes the choice, at a cost in tf below ``weight`` times the variation it removes.  A bang-bang
    switch costs its jump whether sharp or spread over several intervals (a monotone path has the
    same variation), so the term gives no reason to smear a switch.  Being linear it adds nothing
    to the Hessian of the Lagrangian.
    """
    s = ca.MX.sym("s", nu * (n - 1))
    u = ca.reshape(z[nx * n : (nx + nu) * n], nu, n)
    du = ca.vec(u[:, 1:] - u[:, :-1])
    g = ca.vertcat(du - s, -du - s)
    return s, weight * ca.sum1(s), g, ca.jacobian(g, ca.vertcat(w, s))


def _derivative_options(nlp_solver: str, w, p, objective, g, jac, hess) -> dict:
    """The assembled derivatives in the form each solver plugin expects."""
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    hess = hess(lam_g)
    if nlp_solver == "ipopt":
        return {
            "jac_g": ca.Function("jac_g", [w, p], [g, jac], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function(
                "hess_l", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]
            ),
        }
    full = hess + hess.T - ca.diag(ca.diag(hess))
    return {
        "jac_fg": ca.Function(
            "jac_fg", [w, p], [objective, ca.gradient(objective, w), g, jac], ["x", "p"],
            ["f", "grad_f_x", "g", "jac_g_x"],
        ),
        "hess_lag": ca.Function(
            "hess_l", [w, p, lam_f, lam_g], [full], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
        ),
    }


def _ipopt_options(tol: float, max_iter: int) -> dict:
    """IPOPT options: exact bounds (bound_relax_factor 0) for 8-digit tf, no output."""
    return {
        "print_time": False,
        "ipopt": {
            "tol": tol,
            "max_iter": max_iter,
            "print_level": 0,
            "sb": "yes",
            "bound_relax_factor": 0.0,
            "honor_original_bounds": "yes",
            "mu_strategy": "adaptive",
            "acceptable_iter": 0,
        },
    }


def transcribe(
    ode: ca.Function,
    tau,
    free_tf: bool,
    fixed_start=None,
    fixed_end=None,
    mayer_state: int | None = None,
    tol: float = 1e-10,
    max_iter: int = 3000,
    interval: tuple[ca.Function, ca.Function, ca.Function] | None = None,
    nlp_solver: str = "ipopt",
    regularization: float | None = None,
    smoothing: float | None = None,
) -> Transcription:
    """Build the Hermite-Simpson NLP of an ODE ``ode(x[nx], u[nu][, theta]) -> xdot``.

    tau : normalized grid, strictly increasing from 0 to 1.
    free_tf : minimize tf (J1, eq. 6) when True; otherwise tf is a parameter.
    fixed_start, fixed_end : indices of the states fixed at t = 0 and t = tf
        (default: all at the start, all but the Mayer state at the end).
    mayer_state : index of the state whose final value is minimized
        (x7 of eq. 14); None with ``free_tf`` minimizes tf.
    regularization : with ``free_tf`` and ``mayer_state``, the weight epsilon of the
        objective tf + epsilon x_mayer(tf) (the regularized minimum time).
    smoothing : a weight rho > 0 adds rho times the total variation of the controls to the
        objective (:func:`smoothing_terms`); None (default) leaves the NLP as DIRCOL's.
    interval : the (defect, Jacobian, Hessian) functions of one interval, by
        default :func:`interval_functions` of ``ode`` (pass compiled ones,
        see :func:`compile_functions`, for speed).
    nlp_solver : 'ipopt' (interior point) or 'sqp' (CasADi's sqpmethod with
        qpOASES, an active-set SQP method like the paper's NPSOL).

    The constraint Jacobian and the Hessian of the Lagrangian are exact,
    assembled from the per-interval derivatives of :func:`interval_functions`.
    """
    t0 = time.perf_counter()
    tau = _check_tau(tau)
    if nlp_solver not in NLP_SOLVERS:
        raise ValueError(f"unknown NLP solver {nlp_solver!r}: expected one of {NLP_SOLVERS}")
    nx, nu, n = ode.size1_in(0), ode.size1_in(1), len(tau)
    if not free_tf and mayer_state is None:
        raise ValueError("with a prescribed tf the objective needs a Mayer state (mayer_state)")
    if regularization is not None and not (free_tf and mayer_state is not None and regularization > 0):
        raise ValueError("a regularization weight needs a free tf, a Mayer state and a positive weight")
    if smoothing is not None and not smoothing > 0:
        raise ValueError(f"the smoothing weight must be positive, got {smoothing!r}")
    fixed_start = tuple(range(nx)) if fixed_start is None else tuple(int(i) for i in fixed_start)
    if fixed_end is None:
        fixed_end = tuple(i for i in range(nx) if i != mayer_state)
    fixed_end = tuple(int(i) for i in fixed_end)
    nz = (nx + nu) * n + 1
    fixed = _fixed_indices(nx, nu, n, fixed_start, fixed_end, free_tf)
    free = np.setdiff1d(np.arange(nz), fixed)
    pos = np.full(nz, -1)
    pos[free] = np.arange(len(free))
    w, p = ca.MX.sym("w", len(free)), ca.MX.sym("p", len(fixed) + n_theta(ode))
    z = ca.mtimes(_selection(nz, free), w) + ca.mtimes(_selection(nz, fixed), p[: len(fixed)])
    theta = p[len(fixed) :]
    local = _local_indices(nx, nu, n)
    zeta = ca.reshape(z[local.T.ravel().tolist()], local.shape[0], n - 1)
    dtau = ca.DM(np.diff(tau)).T
    d_fun, j_fun, h_fun = interval_functions(ode) if interval is None else interval
    g = ca.vec(d_fun.map(n - 1)(zeta, dtau, theta))
    objective = z[nz - 1] if mayer_state is None else z[(n - 1) * nx + mayer_state]
    if regularization is not None:  # tf + epsilon * x_mayer(tf), both free
        objective = z[nz - 1] + regularization * objective
    jac_sp, jac_a = _scatter(j_fun.sparsity_out(0), local, pos, (nx * (n - 1), len(free)), hessian=False)
    hess_sp, hess_a = _scatter(h_fun.sparsity_out(0), local, pos, (len(free), len(free)), hessian=True)
    jac = ca.sparsity_cast(ca.mtimes(jac_a, j_fun.map(n - 1)(zeta, dtau, theta).nz[:]), jac_sp)

    def hess(lam_g):
        local = h_fun.map(n - 1)(zeta, dtau, theta, ca.reshape(lam_g, nx, n - 1))
        return ca.sparsity_cast(ca.mtimes(hess_a, local.nz[:]), hess_sp)

    variables = w
    if smoothing:  # the total variation term: slack variables after w, linear constraints after the defects
        s, variation, g_tv, jac_tv = smoothing_terms(z, w, nx, nu, n, smoothing)
        variables, objective, n_def = ca.vertcat(w, s), objective + variation, g.numel()
        g, jac = ca.vertcat(g, g_tv), ca.vertcat(ca.horzcat(jac, ca.MX(jac.size1(), s.numel())), jac_tv)
        hess_def = hess

        def hess(lam_g):
            return ca.diagcat(hess_def(lam_g[:n_def]), ca.MX(s.numel(), s.numel()))

    options = _ipopt_options(tol, max_iter) if nlp_solver == "ipopt" else _sqp_options(tol, max_iter)
    options.update(_derivative_options(nlp_solver, variables, p, objective, g, jac, hess))
    plugin = "ipopt" if nlp_solver == "ipopt" else "sqpmethod"
    with quiet_c_stdout() if nlp_solver == "sqp" else contextlib.nullcontext():
        solver = ca.nlpsol("dircol", plugin, {"x": variables, "p": p, "f": objective, "g": g}, options)
    nzjac = 100.0 * jac_sp.nnz() / (jac_sp.size1() * jac_sp.size2())
    return Transcription(
        ode, tau, free_tf, fixed_start, fixed_end, mayer_state, solver, free, nzjac, time.perf_counter() - t0,
        nlp_solver, smoothing,
    )


def _check_tau(tau) -> np.ndarray:
    tau = np.asarray(tau, dtype=float)
    if tau.ndim != 1 or len(tau) < 3:
        raise ValueError(f"a collocation grid needs at least 3 points, got {tau!r}")
    if not np.all(np.isfinite(tau)) or tau[0] != 0.0 or tau[-1] != 1.0 or np.any(np.diff(tau) <= 0):
        raise ValueError("a normalized grid must increase strictly from 0 to 1")
    return tau


def normalized_grid(grid: int | np.ndarray) -> np.ndarray:
    """Equidistant normalized grid with ``grid`` points, or a checked user grid in [0, 1]."""
    if isinstance(grid, (int, np.integer)):
        if grid < 3:
            raise ValueError(f"grid = {grid}: the collocation needs at least 3 grid points")
        return np.linspace(0.0, 1.0, int(grid))
    return _check_tau(grid)


def refined_grid(tau, where, width: int = 2) -> np.ndarray:
    """The normalized grid ``tau`` with the ``width`` intervals on either side of each point of
    ``where`` (normalized times in [0, 1]) bisected: local mesh refinement around events."""
    tau = _check_tau(tau)
    split = set()
    for s in np.atleast_1d(np.asarray(where, dtype=float)):
        k = int(np.clip(np.searchsorted(tau, s, side="right") - 1, 0, len(tau) - 2))
        split.update(range(max(k - width, 0), min(k + width, len(tau) - 2) + 1))
    mids = [(tau[k] + tau[k + 1]) / 2 for k in sorted(split)]
    return np.unique(np.concatenate([tau, mids]))
