"""The damped Newton method of r3lib.indirect.newton on small systems with known roots."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from r3lib.errors import ConvergenceError
from r3lib.indirect.newton import NewtonOptions, damped_newton


def _quadratic() -> ca.Function:
    z = ca.SX.sym("z")
    return ca.Function("F", [z], [z + z**2 - 2])  # root z = 1


def test_a_rejected_trial_after_a_rank1_update_takes_a_new_jacobian():
    """After a strongly contracting full step the Jacobian is a rank-1 update; when the next trial
    point cannot be evaluated (here: ``admissible`` rejects it, as a failed integration does) the
    iteration must take a new Jacobian, also when the correction is already tiny (it used to accept
    the rejected point and fail on its missing residual)."""
    calls = []

    def admissible(z: np.ndarray) -> bool:
        calls.append(float(z[0]))
        return len(calls) != 2  # the trial point of the second iteration "fails"

    z, history = damped_newton(_quadratic(), np.array([1 + 3e-5]), np.array([1e-4]), NewtonOptions(), admissible)
    assert abs(z[0] - 1) < 1e-12
    assert len(calls) == 3  # the rejected trial was followed by one with a new Jacobian
    assert [r.damping for r in history][:1] == [1.0]


def test_plain_convergence():
    z, _ = damped_newton(_quadratic(), np.array([3.0]), np.array([1e-4]))
    assert abs(z[0] - 1) < 1e-12


def test_a_singular_newton_matrix_is_a_convergence_failure():
    """F(z) = (z1 + z2, 2 z1 + 2 z2 - 1) has a singular Jacobian everywhere (and no root): Newton
    says so as a ConvergenceError, the structure's failure, never as an internal error."""
    z = ca.SX.sym("z", 2)
    residual = ca.Function("F", [z], [ca.vertcat(z[0] + z[1], 2 * z[0] + 2 * z[1] - 1)])
    with pytest.raises(ConvergenceError, match="singular"):
        damped_newton(residual, np.array([0.3, 0.2]), np.array([1e-4, 1e-4]))


def test_failure_details_are_dropped_from_the_message():
    """F(z) = z^2 + 1 has no root: from two starts Newton fails in different iterations with
    different last corrections; without the details both messages say the same, and text around
    the failure stays as it was."""
    from r3lib.indirect.newton import without_failure_details

    z = ca.SX.sym("z")
    residual = ca.Function("F", [z], [z**2 + 1])
    messages = []
    for z0 in (3.0, 0.7):
        with pytest.raises(ConvergenceError) as failure:
            damped_newton(residual, np.array([z0]), np.array([1e-4]))
        messages.append(f"structure 1: {failure.value}; next")
    assert messages[0] != messages[1]
    short = {without_failure_details(m) for m in messages}
    assert short == {"structure 1: damped Newton failed: no damping factor >= 0.0001 reduces the Newton correction; next"}
    assert without_failure_details("u2 lies between its bounds") == "u2 lies between its bounds"
