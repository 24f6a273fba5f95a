"""Body data of the Manutec r3, DFVLR model 2, first three joints (paper sec. 2, Fig. 1).

All numbers are the round physical data behind the routine R3M2SI of Otter and
Tuerk (DFVLR-Mitt. 88-13, 1988), as collected in ``reference/body-data.md``.
SI units throughout: kg, m, kg m^2, rad, rad/s, V.

Frames (paper Fig. 1): frame 1 is the base frame rotated by q1 about z0,
frame 2 is frame 1 rotated by q2 about x1, frame 3 is frame 2 rotated by q3
about x2 with its origin at (0, 0, L2) in frame 2.  The load is a point mass at
(0, 0, LOAD_OFFSET) in frame 3.  At q = 0 arms 2 and 3 point straight up.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81
"""Gravitational acceleration along -z0 [m/s^2]."""

L2 = 0.5
"""Distance from joint 2 to joint 3 along z2 [m]."""

LOAD_OFFSET = 0.98
"""Position of the load (tool tip) along z3 [m]."""

LOAD_RANGE = (0.0, 15.0)
"""Admissible load mass [kg]."""


@dataclass(frozen=True)
class Body:
    """A rigid arm: mass [kg], centre of mass in its own frame [m] and the
    inertia tensor about the centre of mass, in its own frame [kg m^2]."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]

    def inertia_matrix(self) -> np.ndarray:
        return np.array(self.inertia, dtype=float)


def _tensor(ixx: float, iyy: float, izz: float, ixz: float) -> tuple:
    """Inertia tensor with the products of inertia as tensor elements
    (Ixz = -integral x z dm), Ixy = Iyz = 0."""
    return ((ixx, 0.0, ixz), (0.0, iyy, 0.0), (ixz, 0.0, izz))


ARM1_INERTIA_Z = 1.16
"""Moment of inertia of arm 1 about the vertical axis z0 [kg m^2]."""

ARM2 = Body(mass=56.5, com=(0.172, 0.0, 0.205), inertia=_tensor(2.58, 2.73, 0.64, -0.46))
ARM3 = Body(mass=60.3, com=(0.028, 0.0, 0.202), inertia=_tensor(5.41, 5.6, 0.39, 0.33))

ROTOR_INERTIA = 1.3e-3
"""Axial inertia Jm of each motor rotor [kg m^2]."""

GEAR_RATIO = (-105.0, 210.0, 60.0)
"""Gear ratios r_i: the rotor angle relative to its carrier is r_i q_i."""

MOTOR_CONSTANT = 1.2
"""Motor torque per volt at the motor shaft [Nm/V]."""

DRIVE_SCALING = tuple(MOTOR_CONSTANT * r for r in GEAR_RATIO)
"""Diagonal of D in eq. 1: torque at the gear output per volt, (-126, 252, 72) Nm/V."""

U_MAX = 7.5
"""Control bound |u_i| <= U_MAX, eq. 9 [V]."""

Q_MAX = (2.97, 2.01, 2.86)
"""Angle bounds |q_i| <= Q_MAX[i], eq. 10 [rad]."""

QD_MAX = (3.0, 1.5, 5.2)
"""Angular velocity bounds |qd_i| <= QD_MAX[i], eq. 11 [rad/s]."""


def check_load(load: float) -> float:
    """Return ``load`` as a float, or raise ValueError if it lies outside 0 to 15 kg."""
    value = float(load)
    lo, hi = LOAD_RANGE
    if not (lo <= value <= hi) or not np.isfinite(value):
        raise ValueError(
            f"load = {load!r} kg is outside the model's range {lo:g} to {hi:g} kg "
            "(the DFVLR model 2 is specified for loads of 0 to 15 kg)"
        )
    return value


def drive_matrix() -> np.ndarray:
    """D = diag(d1, d2, d3) of eq. 1 [Nm/V]."""
    return np.diag(DRIVE_SCALING)
