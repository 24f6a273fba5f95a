"""Multiple shooting (paper sec. 3.2): the BVP solved by damped Newton, dense output, verification.

:func:`shoot` is the one entry to the indirect method for every objective:
layout (:mod:`~r3lib.indirect.bvp`), initial estimate
(:mod:`~r3lib.indirect.guess`), damped Newton (:mod:`~r3lib.indirect.newton`),
dense output (:mod:`~r3lib.indirect.trajectory`) and the certificate
(:mod:`~r3lib.indirect.verification`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError, EmptyArcError, StructureError
from ..quiet import quiet_c_stdout
from ..problem import Problem
from . import conditions as cond
from .bvp import Layout, build_residual, make_layout
from .cruise import CRUISE_CRITERION, cruise_joints
from .guess import initial_guess
from .integrators import NXL, CvodesOptions
from .newton import NewtonOptions, NewtonRecord, damped_newton, positive_lengths
from .singular_estimates import segment_start, singular_guess_notes
from .structure import Structure
from .trajectory import Trajectory, dense_trajectory, with_cruise_connections
from .verification import failed_checks, verify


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

    cvodes: CvodesOptions = CvodesOptions()
    connections: list = field(default_factory=list)  # the second criterion's motion on each cruise (r3lib.indirect.cruise)

    @property
    def certified(self) -> bool:
        """True when the solution passed every check of :func:`~r3lib.indirect.verification.verify`."""
        return bool(self.verification["passed"])

    @property
    def t(self) -> np.ndarray:
        """Times of the dense output (both one-sided values at every junction)."""
        return self.trajectory.t

    @property
    def x(self) -> np.ndarray:
        """States (q, qd) along the dense output, (K, 6)."""
        return self.trajectory.y[:, : cond.NX]

    @property
    def costate(self) -> np.ndarray:
        """BDD adjoints along the dense output, (K, 6)."""
        return self.trajectory.y[:, cond.NX : NXL]

    @property
    def u(self) -> np.ndarray:
        """Controls along the dense output, (K, 3)."""
        return self.trajectory.u

    @property
    def objective(self) -> float:
        """The optimal value: tf (J1), x7(tf) = the integral of eq. 7 or 8 (J2, J3), or
        tf + epsilon x7(tf) (regularized)."""
        if self.problem.objective == "regularized":
            return self.tf + self.problem.epsilon * float(self.integrals["energy"])
        return self.tf if self.problem.objective == "time" else float(self.integrals[self.problem.objective])

    def state(self, t) -> np.ndarray:
        """States at times t, linear interpolation of the dense output (for plots)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.column_stack([np.interp(t, self.t, self.x[:, j]) for j in range(cond.NX)])

    def control(self, t) -> np.ndarray:
        """Controls at times t, linear interpolation of the dense output (for plots)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.column_stack([np.interp(t, self.t, self.u[:, j]) for j in range(3)])

    @property
    def iterations(self) -> int:
        """Newton iterations (steps taken)."""
        return len(self.history) - 1

    @property
    def jacobians(self) -> int:
        """Newton steps with a new Jacobian (the others used a rank-1 update)."""
        return sum(not r.updated for r in self.history[:-1])

    @property
    def nodes(self) -> int:
        return self.layout.nodes

    @property
    def ndeq(self) -> int:
        """Differential equations of the BVP: 6 states and 6 adjoints."""
        return NXL

    def jumps(self) -> list[dict]:
        """The events with a jump parameter nu (entries, touch points of velocity and angle
        bounds): kind, joint, final time and nu, in time order; an angle-bound entry twice, with
        "multiplier" 1 (nu1 of grad S) and 2 (nu2 of grad S^(1))."""
        events, entries = self.structure.events, self.layout.entries
        return [{"kind": events[i].kind, "joint": events[i].joint, "time": float(events[i].time), "nu": float(nu)}
                | ({"multiplier": 1 + entries[:n].count(i)} if entries.count(i) == 2 else {})
                for n, (i, nu) in enumerate(zip(entries, self.nus))]

    def as_dict(self) -> dict:
        """The JSON-able summary of issue 4 (``shooting`` entry of the CLI)."""
        return {
            "nodes": self.nodes,
            "ndeq": self.ndeq,
            "switches": self.structure.ns,
            "newton_iterations": self.iterations,
            "jacobians": self.jacobians,
            "seconds": self.seconds,
            "switching_times": [float(v) for v in self.switching_times],
            "hamiltonian_max_deviation": self.verification["hamiltonian_max_deviation"],
            "tf": self.tf,
            "nu": [float(v) for v in self.nus],
            "jumps": self.jumps(),
            "verification": {k: (bool(v) if k == "passed" else float(v)) for k, v in self.verification.items()},
            **({"second_criterion": self.second_criterion()} if self.connections else {}),
        }

    def second_criterion(self) -> list[dict]:
        """Per cruise: the riding joint, the joints chosen by the second criterion, the interval,
        the criterion and its value (:mod:`r3lib.indirect.cruise`)."""
        out = []
        for conn, i in zip(self.connections, self.layout.cruises):
            riding, free = cruise_joints(conn.law)
            out.append({"riding_joints": [c + 1 for c in riding], "joints": [j + 1 for j in free],
                        "interval": [float(self.switching_times[i - 1]), float(self.switching_times[i])],
                        "criterion": CRUISE_CRITERION, "energy": conn.energy})
        return out


def shoot(problem: Problem, structure: Structure, guess, nodes: int = 15,
          options: NewtonOptions = NewtonOptions(), check: bool = True,
          cvodes: CvodesOptions = CvodesOptions(), node_times=None) -> ShootingSolution:
    """Solve the multipoint BVP of ``structure`` by multiple shooting (sec. 3.2).

    ``guess`` is a collocation solution (states and adjoint estimates) or an
    array z from a previous solve with the same layout; the structure's
    switching times are the initial estimates.  ``nodes`` (a count) or
    ``node_times`` place the shooting nodes (:func:`~r3lib.indirect.bvp.make_layout`).
    Raises ConvergenceError when Newton fails and StructureError when the
    converged solution violates the necessary conditions (``check``; with
    ``check=False`` it is returned with ``certified`` False).
    """
    start = time.perf_counter()
    layout = make_layout(problem, structure, nodes, node_times)
    residual = build_residual(problem, layout, cvodes)
    z0 = np.asarray(guess, dtype=float) if isinstance(guess, np.ndarray) else initial_guess(problem, layout, guess)
    if z0.shape != (layout.size,):
        raise ValueError(f"guess z must have {layout.size} entries for this layout, got {z0.shape}")
    check_singular_order(problem, layout, z0)
    try:
        z, history = damped_newton(residual, z0, layout.floors(), options, positive_lengths(layout.lengths))
    except ConvergenceError as err:
        notes = singular_guess_notes(problem, layout, z0)
        raise (ConvergenceError(f"{err}, and {' and '.join(notes)}", err.diagnostics) if notes else err) from err
    seconds = time.perf_counter() - start
    return _finish(problem, layout, z, history, seconds, check, cvodes)


def last_iterate(problem: Problem, structure: Structure, err: ConvergenceError, nodes: int = 15,
                 cvodes: CvodesOptions = CvodesOptions()) -> ShootingSolution | None:
    """The dense trajectory at the last iterate of a damped Newton that did not converge (``err``,
    from :func:`shoot` with ``nodes``), never certified (``verification['newton_converged']`` False):
    what :func:`~r3lib.indirect.structure_update.verified` reads a structure from where the BVP of a
    hypothesis does not converge.  None where there is no iterate or it cannot be integrated (or
    connected on a cruise)."""
    z = err.diagnostics.get("z")
    layout = make_layout(problem, structure, nodes)
    if z is None or len(z) != layout.size:
        return None
    try:
        with quiet_c_stdout(stderr=True):  # CVODES and the connection's IPOPT may complain along a poor iterate
            sol = _finish(problem, layout, np.asarray(z, dtype=float), list(err.diagnostics.get("history", [])),
                          0.0, False, cvodes)
    except (StructureError, ConvergenceError, RuntimeError):  # a length <= 0, a connection or integration fails
        return None
    sol.verification.update(passed=False, newton_converged=False)
    return sol


SINGULAR_GAIN_FLOOR = 1e-12
"""|d(phi2)/du_j| below this at the start of a singular segment: u_j does not appear in
d^2 W~_j/dt^2 there (it is 1e-2 on the order 1 arcs met, 1e-17 where it cancels)."""


def check_singular_order(problem: Problem, layout: Layout, z: np.ndarray) -> None:
    """Refuse a singular arc whose control does not appear in the second derivative of its
    switching function at the start of a segment (a singular arc of higher order, or W~_j zero
    for another reason), naming it: its control cannot be computed from phi2 = 0."""
    for s, seg in enumerate(layout.segments):
        joints = cond.singular_joints(seg.law)
        if not joints:
            continue
        y = segment_start(problem, layout, z, s)
        gain = np.atleast_2d(np.array(cond.singular_functions(problem, seg.law)(y)[2]))
        smallest = float(np.min(np.abs(np.linalg.eigvals(gain))))
        if not smallest >= SINGULAR_GAIN_FLOOR:
            names = ", ".join(f"u{j + 1}" for j in joints)
            others = [e for i, e in enumerate(seg.law) if i not in joints]
            why = ("the other joints are on their velocity bounds, so minimum time may leave it undetermined "
                   "there (a joint that does not fix tf)" if all(cond.law_kind(e) == "velocity" for e in others)
                   else "a singular arc of higher order, or a control that minimum time does not determine there")
            raise StructureError(f"on the singular arc of {names} under {seg.law} the control does not appear in "
                                 f"d2W~/dt2 (|d(phi2)/du| = {smallest:.1e}): {why}; not implemented")


def _finish(problem: Problem, layout: Layout, z: np.ndarray, history: list[NewtonRecord], seconds: float,
            check: bool, cvodes: CvodesOptions) -> ShootingSolution:
    """Dense output and verification of a converged z; raise StructureError if it fails (``check``)."""
    lengths = z[layout.lengths]
    if np.any(lengths <= 0):
        raise StructureError(f"an interval has non-positive length after Newton: {lengths}",)
    times = list(np.cumsum(lengths)[:-1])
    tf = float(np.sum(lengths))
    if np.any(np.diff(np.r_[0.0, times, tf]) <= 0):  # a length at rounding level: two junctions coincide
        raise EmptyArcError(f"an interval shrank to zero length after Newton: {lengths}",
                            layout.structure.without_empty_arcs(times, tf))
    traj = dense_trajectory(problem, layout, z, cvodes=cvodes)
    connections, mismatch = [], None
    if layout.cruises:  # the second criterion's motion of the free joints on the cruises
        traj, connections, mismatch = with_cruise_connections(problem, layout, traj)
    ver = verify(problem, layout, z, traj, mismatch)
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
        cvodes=cvodes,
        connections=connections,
    )
