"""Direct collocation as in DIRCOL (paper sec. 3.3, Table 1, Remarks 1-5).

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

The adjoint estimates come from the defect multipliers nu_k (CasADi's
Lagrangian f + nu^T g): lambda(t_{k+1/2}) ~ -nu_k and
lambda(t_k) ~ -(nu_{k-1} + nu_k) / 2 (von Stryk's estimates, see
``reference/necessary-conditions-notes.md``).  They estimate the
direct-adjoining costate of Jacobson, Lele and Speyer (Remark 5, eq. 28).

:func:`transcribe` is generic (any CasADi ODE ``f(x, u)``);
:func:`solve_collocation` and :func:`refine` apply it to a :class:`Problem`.

Speed: the Jacobian and the Hessian of the Lagrangian are assembled from
the exact derivatives of one interval (:func:`interval_functions`), mapped
over the grid, instead of letting CasADi differentiate the whole NLP; these
two interval functions are compiled to C by gcc once and kept on disk
(:func:`compile_functions`).  One NLP per objective and grid serves every
maneuver and load (they are NLP parameters).  See ``benchmarks/collocation.py``.
"""
from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import io
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from .errors import ConvergenceError
from .model import casadi_functions, drive_matrix, integrand
from .problem import Problem

NQ = 3
"""Number of joints."""

NX = 7
"""States (q, qd, x7) of eqs. 12-14."""

NU = 3
"""Controls u of eq. 1."""

PAPER_GRIDS = (7, 13, 21, 47, 81)
"""The refinement sequence of Table 1."""

PAPER_GUESS_TF = 1.0
"""Initial estimate of the final time in the paper's sec. 4 [s]."""

SUCCESS = ("Solve_Succeeded",)
"""IPOPT return statuses accepted as a solution."""

INFEASIBLE = ("Infeasible_Problem_Detected",)
"""IPOPT return statuses that indicate an infeasible NLP (a failed restoration phase does not prove it)."""


class InfeasibleProblemError(ConvergenceError, ValueError):
    """The NLP has no feasible point, e.g. a prescribed tf below the minimum time.

    It is both a :class:`ConvergenceError` (IPOPT did not find a solution,
    diagnostics attached) and a :class:`ValueError` (the input is at fault).
    """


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


def cache_dir() -> Path:
    """Where compiled interval functions are kept: $R3LIB_CACHE or ~/.cache/r3lib."""
    return Path(os.environ.get("R3LIB_CACHE", Path.home() / ".cache" / "r3lib"))


def compile_functions(funs: list[ca.Function], flags: tuple[str, ...] = ("-O2",)) -> list[ca.Function]:
    """The functions as C code compiled by gcc (CasADi code generator), cached on disk.

    Each library is named after a hash of the serialized function and the
    flags, so a changed model compiles anew; the compilations run in parallel.
    If no C compiler works, the functions are returned unchanged (CasADi's
    virtual machine evaluates the same expressions, only slower).
    """
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        return list(funs)
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        warnings.warn(f"no cache folder for compiled code ({err}), using CasADi's virtual machine")
        return list(funs)
    libs = [folder / f"{f.name()}_{_digest(f, flags)}.so" for f in funs]
    jobs = [_start_compile(compiler, f, lib, flags) for f, lib in zip(funs, libs) if not lib.exists()]
    if not all(_finish_compile(job) for job in jobs):
        return list(funs)
    return [ca.external(f.name(), str(lib)) for f, lib in zip(funs, libs)]


def _digest(fun: ca.Function, flags: tuple[str, ...]) -> str:
    text = fun.serialize() + " ".join(flags) + ca.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _start_compile(compiler: str, fun: ca.Function, lib: Path, flags: tuple[str, ...]):
    """Generate C for ``fun`` and start gcc on it; returns (process, temporary lib, lib)."""
    tmp = Path(tempfile.mkdtemp(prefix="r3lib_cg_"))
    gen = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False})
    gen.add(fun)
    gen.generate(str(tmp) + os.sep)
    out = tmp / lib.name
    cmd = [compiler, *flags, "-shared", "-fPIC", "-o", str(out), str(tmp / f"{fun.name()}.c")]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE), out, lib


def _finish_compile(job) -> bool:
    proc, out, lib = job
    _, err = proc.communicate()
    if proc.returncode != 0:
        warnings.warn(f"compiling {lib.name} failed, using CasADi's virtual machine: {err.decode()[:500]}")
        return False
    os.replace(out, lib)  # atomic: another process may compile the same library at the same time
    shutil.rmtree(out.parent, ignore_errors=True)
    return True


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
) -> Transcription:
    """Build the Hermite-Simpson NLP of an ODE ``ode(x[nx], u[nu][, theta]) -> xdot``.

    tau : normalized grid, strictly increasing from 0 to 1.
    free_tf : minimize tf (J1, eq. 6) when True; otherwise tf is a parameter.
    fixed_start, fixed_end : indices of the states fixed at t = 0 and t = tf
        (default: all at the start, all but the Mayer state at the end).
    mayer_state : index of the state whose final value is minimized
        (x7 of eq. 14); None with ``free_tf`` minimizes tf.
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
    jac_sp, jac_a = _scatter(j_fun.sparsity_out(0), local, pos, (nx * (n - 1), len(free)), hessian=False)
    hess_sp, hess_a = _scatter(h_fun.sparsity_out(0), local, pos, (len(free), len(free)), hessian=True)
    jac = ca.sparsity_cast(ca.mtimes(jac_a, j_fun.map(n - 1)(zeta, dtau, theta).nz[:]), jac_sp)

    def hess(lam_g):
        local = h_fun.map(n - 1)(zeta, dtau, theta, ca.reshape(lam_g, nx, n - 1))
        return ca.sparsity_cast(ca.mtimes(hess_a, local.nz[:]), hess_sp)

    options = _ipopt_options(tol, max_iter) if nlp_solver == "ipopt" else _sqp_options(tol, max_iter)
    options.update(_derivative_options(nlp_solver, w, p, objective, g, jac, hess))
    plugin = "ipopt" if nlp_solver == "ipopt" else "sqpmethod"
    with _quiet_c_stdout() if nlp_solver == "sqp" else contextlib.nullcontext():
        solver = ca.nlpsol("dircol", plugin, {"x": w, "p": p, "f": objective, "g": g}, options)
    nzjac = 100.0 * jac_sp.nnz() / (jac_sp.size1() * jac_sp.size2())
    return Transcription(
        ode, tau, free_tf, fixed_start, fixed_end, mayer_state, solver, free, nzjac, time.perf_counter() - t0,
        nlp_solver,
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


@dataclass(frozen=True)
class RawSolution:
    """What IPOPT returned for a :class:`Transcription`, unpacked."""

    x: np.ndarray
    u: np.ndarray
    tf: float
    objective: float
    defect_multipliers: np.ndarray  # (N-1, nx)
    lam_z: np.ndarray  # bound multipliers of the full vector z (0 for fixed entries)
    iterations: int
    seconds: float
    status: str
    timings: dict


def solve_transcription(
    tr: Transcription,
    x_guess: np.ndarray,
    u_guess: np.ndarray,
    tf: float,
    lbz: np.ndarray,
    ubz: np.ndarray,
    x_start: np.ndarray,
    x_end: np.ndarray,
    theta=(),
) -> RawSolution:
    """Solve the NLP from a guess; raise ConvergenceError unless IPOPT succeeded.

    lbz, ubz : bounds of the full vector z (only the free entries are used);
    tf : the initial guess of tf (free) or the prescribed tf;
    theta : the constant ODE parameters.
    """
    z0 = np.clip(tr.pack(x_guess, u_guess, tf), lbz, ubz)
    p = tr.parameters(x_start, x_end, tf, theta)
    t0 = time.perf_counter()
    with _quiet_c_stdout() if tr.nlp_solver == "sqp" else contextlib.nullcontext():
        res = tr.solver(x0=z0[tr.free], lbx=lbz[tr.free], ubx=ubz[tr.free], lbg=0, ubg=0, p=p)
    seconds = time.perf_counter() - t0
    stats = tr.solver.stats()
    status = str(stats["return_status"])
    w = np.array(res["x"]).ravel()
    z = np.zeros(tr.nz)
    z[tr.free] = w
    z[tr.fixed_indices()] = p[: len(tr.fixed_indices())]
    lam_z = np.zeros(tr.nz)
    lam_z[tr.free] = np.array(res["lam_x"]).ravel()
    x, u, tf_sol = tr.unpack(z)
    raw = RawSolution(
        x,
        u,
        tf_sol,
        float(res["f"]),
        np.reshape(np.array(res["lam_g"]).ravel(), (tr.n - 1, tr.nx)),
        lam_z,
        int(stats["iter_count"]),
        seconds,
        status,
        {k[7:]: float(v) for k, v in stats.items() if k.startswith("t_wall_nlp")},
    )
    _raise_unless_solved(tr, raw, float(np.abs(np.array(res["g"])).max(initial=0.0)))
    return raw


@contextlib.contextmanager
def _quiet_c_stdout():
    """Silence stdout meanwhile, at the C level and in Python (qpOASES prints its licence banner;
    under IPython CasADi forwards C++ output to ``sys.stdout``)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(io.StringIO()):
            os.dup2(null.fileno(), 1)
            yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C stdio buffers still hold the banner when stdout is a pipe
        os.dup2(saved, 1)
        os.close(saved)


def _raise_unless_solved(tr: Transcription, raw: RawSolution, defect: float) -> None:
    if raw.status in SUCCESS:
        return
    name = "IPOPT" if tr.nlp_solver == "ipopt" else "SQP (qpOASES)"
    diagnostics = {
        "status": raw.status,
        "iterations": raw.iterations,
        "grid": tr.n,
        "tf": raw.tf,
        "objective": raw.objective,
        "max_defect": defect,
    }
    if raw.status in INFEASIBLE:
        hint = "" if tr.free_tf else (
            f": the prescribed tf = {raw.tf:g} s is probably infeasible (shorter than the minimum time)"
        )
        raise InfeasibleProblemError(
            f"{name} found no feasible point on {tr.n} grid points ({raw.status}){hint}", diagnostics
        )
    raise ConvergenceError(
        f"{name} did not converge on {tr.n} grid points: {raw.status} after {raw.iterations} iterations "
        f"(max defect {defect:.2e})",
        diagnostics,
    )


def costate_estimates(nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Adjoint estimates at grid points (N, nx) and midpoints (N-1, nx) from defect multipliers.

    lambda(t_{k+1/2}) = -nu_k; lambda(t_k) = -(nu_{k-1} + nu_k) / 2 at interior
    points; at t_1 and t_N linear extrapolation through the neighbouring
    midpoint and grid point, lambda(t_1) = 2 lambda(t_{3/2}) - lambda(t_2).
    """
    mid = -np.asarray(nu)
    grid = np.empty((len(mid) + 1, mid.shape[1]))
    grid[1:-1] = (mid[:-1] + mid[1:]) / 2
    grid[0] = 2 * mid[0] - grid[1] if len(mid) > 1 else mid[0]
    grid[-1] = 2 * mid[-1] - grid[-2] if len(mid) > 1 else mid[-1]
    return grid, mid


def hermite_states(t_grid: np.ndarray, x: np.ndarray, xdot: np.ndarray, t) -> np.ndarray:
    """The piecewise cubic C^1 state of DIRCOL at times t (Hermite interpolation)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if np.any(t < t_grid[0] - 1e-12) or np.any(t > t_grid[-1] + 1e-12):
        raise ValueError(f"times must lie in [0, tf] = [{t_grid[0]:g}, {t_grid[-1]:g}]")
    k = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, len(t_grid) - 2)
    h = (t_grid[k + 1] - t_grid[k])[:, None]
    s = ((t - t_grid[k]) / h[:, 0])[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * x[k] + h10 * h * xdot[k] + h01 * x[k + 1] + h11 * h * xdot[k + 1]


def evaluate_ode(ode: ca.Function, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """f(x_k, u_k) at all rows, (N, nx)."""
    return np.array(ode.map(len(x))(x.T, u.T)).T


# --------------------------------------------------------------------------
# The robot problem
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class NLPStats:
    """One row of Table 1: grid size, NLP dimensions, iterations, sparsity, time, result."""

    grid: int
    ny: int
    nleq: int
    iterations: int
    nzjac: float  # percent of non-zero entries of the constraint Jacobian
    seconds: float  # IPOPT solve time
    tf: float
    objective: float
    status: str  # IPOPT return status
    build_seconds: float = 0.0  # time to build the NLP (0 when it came from the cache)
    timings: dict = field(default_factory=dict)  # IPOPT's wall times per NLP function [s]


@dataclass(frozen=True)
class CollocationSolution:
    """A converged DIRCOL solution of a :class:`Problem`."""

    problem: Problem
    t: np.ndarray  # (N,) grid times, t[0] = 0, t[-1] = tf
    x: np.ndarray  # (N, 7) states (q, qd, x7) at the grid points
    u: np.ndarray  # (N, 3) controls at the grid points
    tf: float
    objective: float  # x7(tf) for energy/power, tf for time
    t_mid: np.ndarray  # (N-1,) interval midpoints
    costate: np.ndarray  # (N, 7) adjoint estimates at the grid points
    costate_mid: np.ndarray  # (N-1, 7) adjoint estimates at the midpoints
    bound_multipliers: dict  # 'q', 'qd', 'u' -> (N, 3) IPOPT lam_x of the box bounds (signed)
    stats: NLPStats

    @cached_property
    def xdot(self) -> np.ndarray:
        """f(x_k, u_k) at the grid points (eqs. 13-14), (N, 7)."""
        return evaluate_ode(self.problem.robot.ode(self.problem.objective), self.x, self.u)

    def state(self, t) -> np.ndarray:
        """States at times t from the piecewise cubic Hermite interpolant, (len(t), 7)."""
        return hermite_states(self.t, self.x, self.xdot, t)

    def control(self, t) -> np.ndarray:
        """Controls at times t, piecewise linear, (len(t), 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if np.any(t < -1e-12) or np.any(t > self.tf + 1e-12):
            raise ValueError(f"times must lie in [0, tf] = [0, {self.tf:g}]")
        return np.column_stack([np.interp(t, self.t, self.u[:, j]) for j in range(NU)])

    def hamiltonian(self) -> np.ndarray:
        """H = lambda^T f(x, u) at the grid points with the adjoint estimates (eq. 16).

        For the minimum-time problem it should be close to -1 (eq. 25).
        """
        return np.einsum("ij,ij->i", self.costate, self.xdot)

    def switching_functions(self) -> np.ndarray:
        """W_j = lambda2^T M^-1 D e_j at the grid points, (N, 3) (eq. 24 with D, see notes)."""
        rob = self.problem.robot
        dm = drive_matrix()
        return np.array(
            [dm @ np.linalg.solve(rob.mass_matrix(x[:NQ]), lam[NQ : 2 * NQ]) for x, lam in zip(self.x, self.costate)]
        )

    def integrals(self) -> dict[str, float]:
        """Energy (eq. 7) and power (eq. 8) integrals along the collocation solution (Simpson on the cubic)."""
        out = {}
        for name in ("energy", "power"):
            out[name] = _simpson_integral(self, name)
        return out


def _simpson_integral(sol: CollocationSolution, objective: str) -> float:
    """Integral of the eq. 7/8 integrand with Simpson's rule on each interval (as the scheme does)."""
    def run(x, u):
        return np.array([float(integrand(objective, xi[NQ : 2 * NQ], ui)) for xi, ui in zip(x, u)])

    x_mid = sol.state(sol.t_mid)
    u_mid = (sol.u[:-1] + sol.u[1:]) / 2
    left, right, mid = run(sol.x[:-1], sol.u[:-1]), run(sol.x[1:], sol.u[1:]), run(x_mid, u_mid)
    return float(np.sum(np.diff(sol.t) / 6 * (left + 4 * mid + right)))


@functools.lru_cache(maxsize=None)
def robot_ode(objective: str) -> ca.Function:
    """f(x, u, theta) of eqs. 13-14 with the load mass theta = (m_L,) as a parameter."""
    f = casadi_functions()
    x, u, ml = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("mL")
    q, qd = x[:NQ], x[NQ : 2 * NQ]
    rhs = ca.vertcat(qd, f.qdd(q, qd, u, ml), integrand(objective, qd, u))
    return ca.Function(f"r3_{objective}", [x, u, ml], [rhs], ["x", "u", "theta"], ["xdot"])


@functools.lru_cache(maxsize=None)
def _robot_interval_functions(objective: str, compiled: bool) -> tuple[ca.Function, ca.Function, ca.Function]:
    funs = interval_functions(robot_ode(objective))
    if not compiled:
        return funs
    # the defect itself stays a CasADi SX function, so that the NLP remains differentiable
    return (funs[0], *compile_functions(list(funs[1:])))


@functools.lru_cache(maxsize=64)
def _robot_transcription(
    objective: str, tau: tuple, tol: float, max_iter: int, compiled: bool, nlp_solver: str = "ipopt"
) -> Transcription:
    """The NLP of the robot problem on a grid, built once per process.

    Boundary values and the load are NLP parameters, the bounds are given at
    solve time, so one NLP serves every maneuver with this objective and grid.
    """
    free_tf = objective == "time"
    return transcribe(
        robot_ode(objective),
        np.array(tau),
        free_tf,
        fixed_end=range(2 * NQ),  # q(tf), qd(tf) of eq. 5; x7(tf) is free (for J1 too, Remark 2)
        mayer_state=None if free_tf else NX - 1,
        tol=tol,
        max_iter=max_iter,
        interval=_robot_interval_functions(objective, compiled),
        nlp_solver=nlp_solver,
    )


def _box_bounds(problem: Problem, tr: Transcription) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the full vector z: eqs. 9-11 at every grid point (Remark 1), tf > 0."""
    inf = np.inf
    q_max = problem.q_max if problem.q_max is not None else np.full(NQ, inf)
    qd_max = problem.qd_max if problem.qd_max is not None else np.full(NQ, inf)
    x_hi = np.concatenate([q_max, qd_max, [inf]])
    u_hi = np.full(NU, problem.umax)
    hi = tr.pack(np.tile(x_hi, (tr.n, 1)), np.tile(u_hi, (tr.n, 1)), inf)
    lo = -hi
    lo[-1] = 0.0
    return lo, hi


def paper_guess(problem: Problem, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's initial estimate (sec. 4): q linear from q0 to qf, qd = 0, u = 0, x7 = 0."""
    s = (t - t[0]) / (t[-1] - t[0])
    q = np.asarray(problem.q0) + s[:, None] * (np.asarray(problem.qf) - np.asarray(problem.q0))
    return np.column_stack([q, np.zeros((len(t), NX - NQ))]), np.zeros((len(t), NU))


def _initial_guess(problem: Problem, tau: np.ndarray, guess: CollocationSolution | None):
    """States, controls and tf to start from: the paper's guess or an interpolated solution."""
    if guess is None:
        tf = PAPER_GUESS_TF if problem.tf is None else problem.tf
        x, u = paper_guess(problem, tau * tf)
        return x, u, tf
    if not isinstance(guess, CollocationSolution):
        raise ValueError(f"guess must be a CollocationSolution or None, got {type(guess).__name__}")
    tf = guess.tf if problem.tf is None else problem.tf
    t = tau * guess.tf
    return guess.state(t), guess.control(t), tf


def solve_collocation(
    problem: Problem,
    grid: int | np.ndarray,
    guess: CollocationSolution | None = None,
    tol: float = 1e-10,
    max_iter: int = 3000,
    compiled: bool = True,
    nlp_solver: str = "ipopt",
) -> CollocationSolution:
    """Solve ``problem`` by DIRCOL's direct collocation on ``grid`` (sec. 3.3).

    grid : number of equidistant grid points, or a normalized grid in [0, 1].
    guess : a solution to warm-start from (interpolated onto the new grid);
        None starts from the paper's guess (linear q, qd = 0, u = 0, tf = 1 s
        for the minimum-time problem, the prescribed tf otherwise).
    compiled : evaluate the NLP functions as C code compiled by gcc and
        cached on disk (:func:`compile_functions`; same results, faster).
    nlp_solver : 'ipopt' (default) or 'sqp' (an active-set SQP method, to
        compare iteration counts with the paper's NPSOL; slower here).
    Raises ConvergenceError (InfeasibleProblemError for an infeasible NLP,
    e.g. a prescribed tf below the minimum time) unless IPOPT succeeds.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be an r3lib Problem, got {type(problem).__name__}")
    if not (tol > 0 and int(max_iter) >= 0):
        raise ValueError(f"tol = {tol!r} must be positive and max_iter = {max_iter!r} non-negative")
    tau = normalized_grid(grid)
    n_cached = _robot_transcription.cache_info().currsize
    if nlp_solver not in NLP_SOLVERS:
        raise ValueError(f"unknown NLP solver {nlp_solver!r}: expected one of {NLP_SOLVERS}")
    tr = _robot_transcription(problem.objective, tuple(tau), float(tol), int(max_iter), bool(compiled), nlp_solver)
    built = _robot_transcription.cache_info().currsize > n_cached
    x0, u0, tf0 = _initial_guess(problem, tau, guess)
    lbz, ubz = _box_bounds(problem, tr)
    raw = solve_transcription(tr, x0, u0, tf0, lbz, ubz, problem.x0, problem.xf, [problem.load])
    return _solution(problem, tr, raw, built)


def _solution(problem: Problem, tr: Transcription, raw: RawSolution, built: bool) -> CollocationSolution:
    t = tr.tau * raw.tf
    lam, lam_mid = costate_estimates(raw.defect_multipliers)
    lam_x = raw.lam_z[: tr.n * tr.nx].reshape(tr.n, tr.nx)
    lam_u = raw.lam_z[tr.n * tr.nx : tr.n * (tr.nx + tr.nu)].reshape(tr.n, tr.nu)
    stats = NLPStats(
        grid=tr.n,
        ny=tr.ny,
        nleq=tr.nleq,
        iterations=raw.iterations,
        nzjac=tr.nzjac,
        seconds=raw.seconds,
        tf=raw.tf,
        objective=raw.objective,
        status=raw.status,
        build_seconds=tr.build_seconds if built else 0.0,
        timings=raw.timings,
    )
    return CollocationSolution(
        problem=problem,
        t=t,
        x=raw.x,
        u=raw.u,
        tf=raw.tf,
        objective=raw.objective,
        t_mid=(t[:-1] + t[1:]) / 2,
        costate=lam,
        costate_mid=lam_mid,
        bound_multipliers={"q": lam_x[:, :NQ], "qd": lam_x[:, NQ : 2 * NQ], "u": lam_u},
        stats=stats,
    )


def refine(problem: Problem, grids=PAPER_GRIDS, **kw) -> list[CollocationSolution]:
    """The paper's refinement (Table 1): solve on each grid, warm-started from the previous one.

    ``kw`` go to :func:`solve_collocation` (tol, max_iter; ``guess`` for the first grid).
    """
    grids = list(grids)
    if not grids:
        raise ValueError("refine needs at least one grid")
    guess = kw.pop("guess", None)
    out = []
    for grid in grids:
        guess = solve_collocation(problem, grid, guess=guess, **kw)
        out.append(guess)
    return out


# --------------------------------------------------------------------------
# Reading the solution (Remark 4, Table 1)
# --------------------------------------------------------------------------


def active_velocity_bounds(sol: CollocationSolution, tol: float = 1e-5) -> np.ndarray:
    """(N, 3) mask of grid points where |qd_i| is at its bound of eq. 11 within ``tol``.

    IPOPT leaves active variables about 1e-7 inside their bounds, so the
    tolerance is not much smaller than 1e-5 (see the reference notes).
    """
    if sol.problem.qd_max is None:
        return np.zeros((len(sol.t), NQ), dtype=bool)
    return np.abs(sol.x[:, NQ : 2 * NQ]) >= sol.problem.qd_max - tol


def control_oscillation(sol: CollocationSolution, tol: float = 1e-5) -> list[dict]:
    """Per joint: grid points on a velocity-bounded arc and the mean |u_{k+1} - u_k| on and off them.

    Remark 4: on constrained arcs the discretized controls oscillate, since
    the state constraint holds only at the grid points.
    """
    active = active_velocity_bounds(sol, tol)
    rows = []
    for j in range(NQ):
        step = np.abs(np.diff(sol.u[:, j]))
        on = active[:-1, j] & active[1:, j]
        rows.append({
            "joint": j + 1,
            "points on arc": int(active[:, j].sum()),
            "mean |du| on arc": float(step[on].mean()) if on.any() else float("nan"),
            "mean |du| elsewhere": float(step[~on].mean()) if (~on).any() else float("nan"),
        })
    return rows


def dense_block_nonzeros(n: int, n_fixed: int = 13, nx: int = NX, nu: int = NU) -> int:
    """Nonzeros if every entry of each interval's nx x (2 (nx+nu) + 1) Jacobian block counted,
    minus the columns of fixed boundary values (for comparing NZJAC with Table 1)."""
    width = 2 * (nx + nu) + 1
    return nx * width * (n - 1) - nx * n_fixed


@dataclass(frozen=True)
class MultistartResult:
    """Final values of tf from random initial guesses, and how many starts failed (with their statuses)."""

    tf: np.ndarray
    failures: tuple[str, ...]

    def distinct(self, digits: int = 8) -> dict[float, int]:
        """Distinct final values of tf (rounded) and how often each was reached."""
        values, counts = np.unique(np.round(self.tf, digits), return_counts=True)
        return {float(v): int(c) for v, c in zip(values, counts)}


def random_guess(problem: Problem, tau: np.ndarray, rng: np.random.Generator, scale: float):
    """A perturbed paper guess: tf in [0.3, 2] s, q off the line, qd and u uniform within (scale x) their bounds."""
    tf = float(rng.uniform(0.3, 2.0))
    x, u = paper_guess(problem, tau * tf)
    inner = slice(1, len(tau) - 1)
    qd_max = problem.qd_max if problem.qd_max is not None else np.full(NQ, 3.0)
    x[inner, :NQ] += scale * 0.5 * rng.normal(size=(len(tau) - 2, NQ))
    x[inner, NQ : 2 * NQ] = scale * rng.uniform(-1, 1, size=(len(tau) - 2, NQ)) * qd_max
    u = scale * rng.uniform(-problem.umax, problem.umax, size=u.shape)
    return x, u, tf


def multistart(problem: Problem, grid: int, starts: int, seed: int = 0) -> MultistartResult:
    """Solve the minimum-time NLP on ``grid`` from ``starts`` random guesses (for Table 1's 7-point row).

    The perturbation scale cycles through 0 (the paper's guess with a random
    tf), 0.3 and 1.
    """
    if problem.objective != "time":
        raise ValueError("multistart is for the minimum-time problem (free tf)")
    rng = np.random.default_rng(seed)
    tau = normalized_grid(grid)
    tr = _robot_transcription("time", tuple(tau), 1e-10, 3000, True)
    lbz, ubz = _box_bounds(problem, tr)
    tfs, failures = [], []
    for i in range(int(starts)):
        x, u, tf = random_guess(problem, tau, rng, (0.0, 0.3, 1.0)[i % 3])
        try:
            tfs.append(solve_transcription(tr, x, u, tf, lbz, ubz, problem.x0, problem.xf, [problem.load]).tf)
        except ConvergenceError as err:
            failures.append(err.diagnostics.get("status", str(err)))
    return MultistartResult(np.array(tfs), tuple(failures))
