"""Hypotheses for the paper's cross integrals (Table 3), tested on our motions.

All five cross integrals the paper computed by multiple shooting fall short of
ours by 1.9e-5 to 2.4e-5 (relative), while its optimal values are right to
8 digits.  Each function here evaluates one candidate cause on a
:class:`r3lib.studies.table3.Motion` (dense output of the shooting solution):

- :func:`required_umax`: the u_max that the bang-bang identity 3 u_max^2 t_f
  (eq. 7 with |u_i| = u_max) would need for a printed energy integral;
- :func:`integrals_without_end`: the integrals with the last ``delta`` seconds
  left out (a quadrature that stops short of t_f);
- :func:`trapezoid_integrals`: the trapezoidal rule on an equidistant grid
  (e.g. the paper's 81 collocation points) instead of an adaptive quadrature;
- :func:`accumulated_integrals`: the quadrature summed in single precision,
  rounded to nearest or chopped (truncated towards zero, as on machines with
  truncating arithmetic), step by step on an equidistant grid;
- :func:`largest_control_jump`: how discontinuous the controls are (a cause
  tied to the switches cannot act on a motion with continuous controls).
"""
from __future__ import annotations

import numpy as np

from .table3 import Motion

KEYS = ("energy", "power")
"""The two integrals of Table 3: int sum u_i^2 dt (eq. 7) and int sum (qd_i u_i)^2 dt (eq. 8)."""


def integrands(motion: Motion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (strictly increasing) and the integrands sum u_i^2 and sum (qd_i u_i)^2."""
    keep = np.concatenate([[True], np.diff(motion.t) > 0])
    t, qd, u = motion.t[keep], motion.x[keep, 3:6], motion.u[keep]
    return t, np.sum(u**2, axis=1), np.sum((qd * u) ** 2, axis=1)


def required_umax(energy: float, tf: float, joints: int = 3) -> float:
    """u_max with joints * u_max^2 * tf = energy (all controls on their bounds throughout)."""
    if not (energy > 0 and tf > 0):
        raise ValueError(f"energy and tf must be positive, got {energy!r} and {tf!r}")
    return float(np.sqrt(energy / (joints * tf)))


def _resampled(motion: Motion, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t, e, p = integrands(motion)
    return np.interp(times, t, e), np.interp(times, t, p)


def integrals_without_end(motion: Motion, delta: float, points: int = 4001) -> dict[str, float]:
    """The part of each integral on [t_f - delta, t_f] (what a quadrature stopping
    ``delta`` short of t_f would miss), by the trapezoidal rule on ``points`` points."""
    if not 0 < delta < motion.tf:
        raise ValueError(f"delta must lie in (0, tf), got {delta!r}")
    times = np.linspace(motion.tf - delta, motion.tf, points)
    return {key: float(np.trapezoid(v, times)) for key, v in zip(KEYS, _resampled(motion, times))}


def trapezoid_integrals(motion: Motion, points: int) -> dict[str, float]:
    """Both integrals by the trapezoidal rule on ``points`` equidistant points of [0, t_f]."""
    if points < 2:
        raise ValueError(f"need at least 2 points, got {points}")
    times = np.linspace(0.0, motion.tf, points)
    return {key: float(np.trapezoid(v, times)) for key, v in zip(KEYS, _resampled(motion, times))}


def _accumulate(increments: np.ndarray, chop: bool) -> float:
    """sum of float32 increments in float32, each partial sum rounded to nearest or chopped."""
    s = np.float32(0.0)
    for inc in increments.astype(np.float32):
        exact = float(s) + float(inc)
        s = np.float32(exact)
        if chop and abs(float(s)) > abs(exact):
            s = np.nextafter(s, np.float32(0.0))
    return float(s)


def accumulated_integrals(motion: Motion, steps: int, chop: bool) -> dict[str, float]:
    """Both integrals as x7 of eqs. 7-8 would accumulate them in single precision:
    trapezoid increments on ``steps`` equidistant steps, summed in float32 with
    each partial sum rounded to nearest (``chop=False``) or truncated towards zero."""
    if steps < 1:
        raise ValueError(f"need at least one step, got {steps}")
    times = np.linspace(0.0, motion.tf, steps + 1)
    out = {}
    for key, v in zip(KEYS, _resampled(motion, times)):
        out[key] = _accumulate(np.diff(times) * (v[:-1] + v[1:]) / 2, chop)
    return out


def largest_control_jump(motion: Motion) -> float:
    """The largest change of any u_i between neighbouring output points [V] (repeated
    junction times included, where the dense output carries both one-sided values)."""
    return float(np.abs(np.diff(motion.u, axis=0)).max())


def relative(value: float, reference: float) -> float:
    """value / reference - 1."""
    return float(value / reference - 1.0)


def shortfalls(motions, printed: dict, names, steps=(500, 1000, 2000), grid: int = 81) -> list[dict]:
    """Per cross integral (motion name, key): the paper's value relative to ours, and what
    the trapezoid rule on ``grid`` points and float32 accumulation on ``steps`` steps
    (rounded to nearest: 'nearest', chopped: 'chopped') give relative to the exact
    integral.  ``printed`` maps a name to the paper's (tf, energy, power)."""
    out = []
    for name in names:
        motion = motions[name]
        trap = trapezoid_integrals(motion, grid)
        for k, key in enumerate(KEYS):
            if key == motion.problem.objective:
                continue  # the row's optimum, not a cross integral
            exact = motion.integrals[key]
            row = {"name": name, "key": key, "paper": relative(printed[name][1 + k], exact),
                   "trapezoid": relative(trap[key], exact)}
            for n in steps:
                base = trapezoid_integrals(motion, n + 1)[key]  # the same rule in double precision
                row[f"nearest {n}"] = relative(accumulated_integrals(motion, n, chop=False)[key], base)
                row[f"chopped {n}"] = relative(accumulated_integrals(motion, n, chop=True)[key], base)
            out.append(row)
    return out
