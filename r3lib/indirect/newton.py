"""The damped Newton method of the multiple shooting (paper sec. 3.2; Deuflhard's natural monotonicity test).

One Newton method serves every boundary value problem of r3lib: the BVP of the
necessary conditions (:mod:`r3lib.indirect.bvp`) and the adjoint-free
switching-time system (:mod:`r3lib.indirect.cross_check`).  The Jacobian comes
from CasADi's automatic differentiation of the residual (through CVODES).
"""
from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..quiet import quiet_c_stdout

from ..errors import ConvergenceError


@dataclass(frozen=True)
class NewtonOptions:
    """Damped Newton: stop when the scaled correction is below ``step_tol`` and the
    residual below ``residual_tol`` (after a full step the simplified correction
    J(z_k)^-1 F(z_k+1) of the monotonicity test counts); the damping factor never falls
    below ``min_damping``.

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


@dataclass
class NewtonRecord:
    """One Newton iteration: residual max norm before the step, scaled step norm, damping, and
    whether its Jacobian was a rank-1 update (:func:`broyden_update`) rather than a new one."""

    iteration: int
    residual: float
    step: float
    damping: float
    updated: bool = False


def safe_eval(fun: ca.Function, z: np.ndarray) -> np.ndarray | None:
    """fun(z), or None where the evaluation fails (an integration that does not finish) or is
    not finite; what CasADi prints about a failed integration is silenced."""
    try:
        with quiet_c_stdout(stderr=True):
            out = np.array(fun(z)).ravel()
    except RuntimeError:
        return None
    return out if np.all(np.isfinite(out)) else None


def positive_lengths(where: slice) -> Callable[[np.ndarray], bool]:
    """A damped_newton ``admissible`` test: the interval lengths z[where] are all positive."""
    return lambda z: bool(np.all(z[where] > 0))


def _at_noise_floor(history: list[NewtonRecord], norm: float, options: NewtonOptions) -> bool:
    """The last step was a full one, and the correction is tiny but no longer contracting."""
    if not history or history[-1].damping != 1.0:
        return False
    return norm < options.noise_step_tol and norm > 0.5 * history[-1].step


_FAILURE_DETAILS = re.compile(r"(damped Newton failed) in iteration \d+(: no damping factor >= \S+ reduces the Newton "
                              r"correction) \(scaled norm [^,]+, residual [^)]+\)")


def without_failure_details(message: str) -> str:
    """``message`` with each damped Newton failure of :func:`damped_newton` shortened to what failed:
    the iteration it failed in and its last correction and residual change with the machine's
    rounding where the rest does not, so a table of reasons (the book's) keeps them out."""
    return _FAILURE_DETAILS.sub(r"\1\2", message)


BROYDEN_CONTRACTION = 0.25
"""After a full step whose simplified correction contracted at least this much,
||J^-1 F(z_k+1)|| <= 0.25 ||dz_k||, the next iteration uses the Broyden rank-1 update of the
Jacobian instead of a new one (Deuflhard's rank-1 update, as in his NLEQ1): the sensitivities
through CVODES are most of the cost of an iteration."""


def broyden_update(j: np.ndarray, f_new: np.ndarray, dz: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The good Broyden update after the full step dz (J dz = -F(z)) in the scaled variables
    z / scale: J + F(z + dz) (D^-2 dz)^T / ||D^-1 dz||^2 with D = diag(scale)."""
    w = dz / scale**2
    return j + np.outer(f_new, w) / float(dz @ w)


def _jacobian(jac: ca.Function, z: np.ndarray, f: np.ndarray, it: int, history: list) -> np.ndarray:
    try:
        with quiet_c_stdout(stderr=True):
            return np.array(jac(z, f))
    except RuntimeError as err:
        raise ConvergenceError(f"the Jacobian cannot be evaluated in iteration {it} (integration failed)",
                               {"history": history}) from err


def damped_newton(residual: ca.Function, z0: np.ndarray, floors: np.ndarray,
                  options: NewtonOptions = NewtonOptions(),
                  admissible: Callable[[np.ndarray], bool] | None = None) -> tuple[np.ndarray, list[NewtonRecord]]:
    """Solve F(z) = 0 by Newton's method damped with the natural monotonicity test
    ||J(z_k)^-1 F(z_k + l dz)|| <= (1 - l/4) ||dz|| (Deuflhard); scaled norms.  After a
    strongly contracting full step the Jacobian is updated by rank 1 (:data:`BROYDEN_CONTRACTION`);
    where the updated one does not give a full step, the iteration is repeated with a new one.

    ``admissible(z) -> bool`` (optional) rejects trial points before F is evaluated
    there (e.g. negative interval lengths); they count as failed evaluations.
    Raises ConvergenceError with the iteration history when it fails.
    """
    jac = residual.jacobian()
    z = np.array(z0, dtype=float)
    history: list[NewtonRecord] = []
    damping = 1.0
    f = safe_eval(residual, z)
    if f is None:
        raise ConvergenceError("the residual cannot be evaluated at the initial guess (integration failed)",
                               {"history": history})
    j, updated = None, False
    for it in range(1, options.max_iter + 1):
        if j is None:
            j, updated = _jacobian(jac, z, f, it, history), False
        try:
            dz = -np.linalg.solve(j, f)  # LAPACK's LU; importing scipy.linalg would cost 0.1-0.2 s per process
        except np.linalg.LinAlgError:
            if updated:  # the rank-1 update made it singular: a new Jacobian
                j = None
                continue
            raise ConvergenceError(f"the Newton matrix is singular in iteration {it}: the conditions of this "
                                   "structure do not fix all its unknowns there", {"history": history, "z": z})
        scale = np.maximum(np.abs(z), floors)
        norm = float(np.max(np.abs(dz) / scale))
        if np.max(np.abs(f)) < options.residual_tol and (
                norm < options.step_tol or _at_noise_floor(history, norm, options)):
            history.append(NewtonRecord(it, float(np.max(np.abs(f))), norm, 0.0))
            return z, history
        damping = 1.0 if updated else min(1.0, 2 * damping)
        while True:
            trial = z + damping * dz
            f_trial = safe_eval(residual, trial) if admissible is None or admissible(trial) else None
            if f_trial is not None:
                dz_bar = -np.linalg.solve(j, f_trial)
                if np.max(np.abs(dz_bar) / scale) <= (1 - damping / 4) * norm or norm < 1e3 * options.step_tol:
                    break
            if updated:  # the rank-1 update does not give a full step: a new Jacobian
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
        if updated and (f_trial is None or (np.max(np.abs(dz_bar) / scale) > (1 - damping / 4) * norm
                                            and norm >= 1e3 * options.step_tol)):
            j = None  # the rank-1 update failed (its trial point cannot even be evaluated): a new Jacobian
            continue
        history.append(NewtonRecord(it, float(np.max(np.abs(f))), norm, damping, updated))
        simplified = float(np.max(np.abs(dz_bar) / scale))
        j = broyden_update(j, f_trial, dz, scale) if damping == 1.0 and simplified <= BROYDEN_CONTRACTION * norm \
            else None
        updated = j is not None
        z, f = trial, f_trial  # F at the accepted point is known: the next iteration starts from it
        if damping == 1.0 and np.max(np.abs(f)) < options.residual_tol and simplified < options.step_tol:
            # the simplified correction J(z_k)^-1 F(z_k+1) of the monotonicity test is below the
            # tolerance (Deuflhard's NLEQ): converged without a Jacobian at z_k+1
            history.append(NewtonRecord(it + 1, float(np.max(np.abs(f))), simplified, 0.0))
            return z, history
    raise ConvergenceError(
        f"damped Newton did not converge in {options.max_iter} iterations",
        {"history": history, "z": z},
    )
