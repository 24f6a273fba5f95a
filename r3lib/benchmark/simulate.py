"""Integrate given controls from a case's q0 with the model (eqs. 12-14), row interval by row interval.

The checker's model run: controls u(t) given at rows t_0 = 0 < ... < t_K = t_f
are piecewise linear between rows (or piecewise constant, u = u_k on
[t_k, t_k+1)); two rows with the same t are the left and right limits of a
jump there.  Each row interval is integrated on its own on normalized time
s in [0, 1] (dx/ds = h f(x, u(s)), h = t_k+1 - t_k), so no integration step
crosses a kink or jump of the controls, by CVODES (CasADi) at relative and
absolute tolerance :data:`RTOL`, :data:`ATOL`; the states are sampled at
:data:`SAMPLES` equidistant points inside every interval, for the bounds.
Both integrals of eqs. 7 and 8 are carried along as quadrature states, from zero on
every interval and summed afterwards (math.fsum), so that their relative accuracy does
not degrade with the number of rows.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model import casadi_functions, integrand

RTOL = 1e-12
"""CVODES relative tolerance of the checker's integration."""

ATOL = 1e-12
"""CVODES absolute tolerance (states in rad, rad/s; integrals in V^2 s, V^2 rad^2/s)."""

SAMPLES = 10
"""States are sampled at this many equidistant points inside every row interval (end included)."""

CONTROL_MODES = ("linear", "constant")
"""How the controls are read between rows."""


@functools.lru_cache(maxsize=None)
def interval_integrator(load: float, samples: int = SAMPLES) -> ca.Function:
    """CVODES integrator of z = (q, qd, int sum u^2, int sum (qd u)^2) over one row interval.

    Parameters p = (h, u_start, u_end): u(s) = u_start + s (u_end - u_start)
    for s in [0, 1] (u_end = u_start for piecewise constant controls).
    Output: z at s = 1/samples, 2/samples, ..., 1.
    """
    f = casadi_functions()
    z, s = ca.SX.sym("z", 8), ca.SX.sym("s")
    h, u0, u1 = ca.SX.sym("h"), ca.SX.sym("u0", 3), ca.SX.sym("u1", 3)
    u = u0 + s * (u1 - u0)
    q, qd = z[0:3], z[3:6]
    rhs = ca.vertcat(qd, f.qdd(q, qd, u, load), integrand("energy", qd, u), integrand("power", qd, u))
    dae = {"x": z, "t": s, "p": ca.vertcat(h, u0, u1), "ode": h * rhs}
    grid = np.linspace(0.0, 1.0, samples + 1)[1:]
    opts = {"reltol": RTOL, "abstol": ATOL, "max_num_steps": 100000, "disable_internal_warnings": True}
    return ca.integrator("check_interval", "cvodes", dae, 0.0, grid, opts)


@dataclass(frozen=True)
class Simulation:
    """The model run of :func:`simulate`: ``t`` (M,) and ``x`` (M, 6) at the rows and the samples
    in between (row times included), ``row_x`` (K, 6) the states at the rows, the integrals
    ``energy`` = int sum u^2 (eq. 7) and ``power`` = int sum (qd u)^2 (eq. 8) over [0, t_f]."""

    t: np.ndarray
    x: np.ndarray
    row_x: np.ndarray
    energy: float
    power: float

    @property
    def final_state(self) -> np.ndarray:
        return self.row_x[-1]


def simulate(load: float, x0: np.ndarray, t: np.ndarray, u: np.ndarray, controls: str = "linear",
             samples: int = SAMPLES) -> Simulation:
    """Integrate eqs. 12-14 from (q0, qd0) = ``x0`` with the controls ``u`` (K, 3) at rows ``t`` (K,).

    ``t`` must start at 0 and not decrease; an interval of zero length (two rows with
    the same t, a jump of the controls) is skipped.
    """
    if controls not in CONTROL_MODES:
        raise ValueError(f"controls must be one of {CONTROL_MODES}, got {controls!r}")
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
    integ = interval_integrator(float(load), samples)
    x = np.asarray(x0, dtype=float)[:6]
    ts, xs, rows, quad = [t[:1]], [x[None, :]], [x], []
    for k in range(len(t) - 1):
        h = t[k + 1] - t[k]
        if h > 0:
            u_end = u[k + 1] if controls == "linear" else u[k]
            out = np.array(integ(x0=np.r_[x, 0.0, 0.0], p=np.r_[h, u[k], u_end])["xf"]).T
            ts.append(t[k] + h * np.linspace(0.0, 1.0, samples + 1)[1:])
            xs.append(out[:, :6])
            x = out[-1, :6]
            quad.append(out[-1, 6:])
        rows.append(x)
    energy, power = (math.fsum(q[i] for q in quad) for i in (0, 1))
    return Simulation(np.concatenate(ts), np.vstack(xs), np.array(rows), energy, power)
