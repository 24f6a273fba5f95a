"""The certificate of a shooting solution: the necessary conditions checked along the dense output (sec. 3.2).

:func:`verify` checks the terminal conditions, H = -1 (minimum time, eq. 25) or
H constant (prescribed tf), the signs of the switching functions on bang arcs
(eq. 24), eta >= 0 on constrained arcs, nu >= 0 at entries and touch points
(reported apart for the touch points of angle bounds), the bounds between
the nodes (eqs. 9-11; the excess over the angle bounds reported apart), for energy and power dH/du = 0 on free controls and
the continuity of u at the junctions, and on singular arcs W~_j = 0 and the
generalized Legendre-Clebsch condition.  A solution that fails any check is never
returned as certified.
"""
from __future__ import annotations

import numpy as np

from ..problem import Problem
from . import conditions as cond
from .bvp import Layout, cruise_jumps
from .trajectory import Trajectory, control_jumps


VERIFICATION_TOLERANCES = {
    "terminal_error": 1e-10,
    "hamiltonian_max_deviation": 1e-8,
    "hamiltonian_relative_deviation": 1e-8,
    "switching_sign_violation": 1e-8,
    "eta_min": -1e-10,
    "nu_min": 0.0,
    "bound_violation": 1e-9,
    "stationarity": 1e-8,
    "control_jump": 1e-8,
    "singular_switching": 1e-8,
    "legendre_clebsch_min": 0.0,
    "cruise_connection_error": 1e-9,
}
"""Pass criteria of :func:`verify` (max of the first, second, third and sixth; min of eta and nu;
H constant: for minimum time max |H + 1| (eq. 25), for a prescribed tf (energy, power)
max |H - mean H| / max(1, |mean H|), since there H takes an arbitrary value (large close to
the minimum time) and the integration error of H scales with it;
for energy and power also max |dH/du_j| on the free controls and the largest relative jump of u
at a junction, both zero for a regular Hamiltonian)."""

_MAX_CHECKS = ("terminal_error", "switching_sign_violation", "bound_violation",
               "stationarity", "control_jump", "singular_switching", "cruise_connection_error")


SATURATED_RTOL = (1e-12, 1e-6)
"""On a clipped arc u_j counts as saturated where |u_j| >= u_max (1 - 1e-12) and as free where
|u_j| < u_max (1 - 1e-6); the few points in between (a junction) are not checked."""


def control_modes(problem: Problem, traj: Trajectory, laws: list) -> tuple[np.ndarray, np.ndarray]:
    """Per dense point and joint the kind of control ('bang', 'stationary', 'velocity', 'angle',
    or '' at a clipped junction) and its side: a clipped control is 'bang' where it is on
    its bound and 'stationary' where it is inside; a held joint's saturated control is 'bang' (its
    switching function's sign is checked) and its holder's is 'holding'."""
    kinds = np.array([[cond.law_kind(laws[k][j]) for j in range(3)] for k in traj.interval], dtype=object)
    sides = np.array([[cond.law_side(laws[k][j]) for j in range(3)] for k in traj.interval], dtype=float)
    clip = kinds == "clip"
    on_bound = np.abs(traj.u) >= problem.umax * (1 - SATURATED_RTOL[0])
    inside = np.abs(traj.u) < problem.umax * (1 - SATURATED_RTOL[1])
    kinds[clip] = ""
    kinds[clip & on_bound] = "bang"
    kinds[clip & inside] = "stationary"
    sides[clip] = np.sign(traj.u[clip])
    kinds[kinds == "held"] = "bang"
    return kinds, sides


def _stationarity(traj: Trajectory, kinds: np.ndarray) -> float:
    """max |dH/du_j| = |W~_j| over the stationary controls (eq. 26); 0 if there are none."""
    free = kinds == "stationary"
    return float(np.max(np.abs(traj.W_tilde[free]))) if free.any() else 0.0


def relative_switching(traj: Trajectory, j: int) -> np.ndarray:
    """W~_j / max |W~_j| along the dense trajectory (joint j 0-based; W~_j itself where it vanishes)."""
    return traj.W_tilde[:, j] / (np.max(np.abs(traj.W_tilde[:, j])) or 1.0)


def _sign_violation(traj: Trajectory, kinds: np.ndarray, sides: np.ndarray) -> float:
    """max over bang controls of W~_j u_j / max|W~_j| (<= 0 when eq. 24 holds)."""
    worst = -np.inf
    for j in range(3):
        bang = kinds[:, j] == "bang"
        if not bang.any():
            continue
        worst = max(worst, float(np.max(relative_switching(traj, j)[bang] * sides[bang, j])))
    return worst if np.isfinite(worst) else 0.0


def singular_checks(problem: Problem, traj: Trajectory, laws: list) -> dict:
    """On the singular arcs (minimum time): max |W~_j| / max |W~_j| (zero on the arc) and the
    smallest eigenvalue of -d(phi2)/du_s, the generalized Legendre-Clebsch (Kelley) matrix of
    :func:`~r3lib.indirect.conditions.singular_derivatives` (> 0 for a regular singular arc)."""
    switching, kelley = 0.0, np.inf
    for k in np.unique(traj.interval):
        joints = cond.singular_joints(laws[k])
        if not joints:
            continue
        rows = np.flatnonzero(traj.interval == k)
        fun = cond.singular_functions(problem, laws[k])
        for j in joints:
            switching = max(switching, float(np.max(np.abs(relative_switching(traj, j)[rows]))))
        gains = np.array(fun.map(len(rows))(traj.y[rows].T)[2]).reshape(len(joints), len(rows), len(joints))
        for gain in gains.transpose(1, 0, 2):
            kelley = min(kelley, float(np.min(np.linalg.eigvalsh(-0.5 * (gain + gain.T)))))
    return {} if not np.isfinite(kelley) else {"singular_switching": switching, "legendre_clebsch_min": kelley}


def relative_excesses(problem: Problem, traj: Trajectory) -> dict[str, np.ndarray]:
    """|u| / u_max - 1, |qd| / qd_max - 1 and |q| / q_max - 1 (eqs. 9-11, those the problem bounds)
    along the dense trajectory, each (points, 3), by name 'u', 'qd', 'q'."""
    x = traj.y[:, : cond.NX]
    parts = {"u": np.abs(traj.u) / problem.umax - 1}
    if problem.qd_max is not None:
        parts["qd"] = np.abs(x[:, 3:]) / problem.qd_max - 1
    if problem.q_max is not None:
        parts["q"] = np.abs(x[:, :3]) / problem.q_max - 1
    return parts


def bound_excess(problem: Problem, traj: Trajectory) -> tuple[float, str]:
    """Largest relative excess over the bounds of u, qd, q (eqs. 9-11) along the dense
    trajectory, and where it occurs."""
    name, excess = max(relative_excesses(problem, traj).items(), key=lambda p: np.max(p[1]))
    k, j = np.unravel_index(np.argmax(excess), excess.shape)
    value = float(max(0.0, excess[k, j]))
    return value, f"{name}{j + 1} exceeds its bound by {value:.2e} (relative) at t = {traj.t[k]:.4g}"


def angle_excess(problem: Problem, traj: Trajectory) -> float:
    """Largest relative excess of |q_i| over q_i,max (eq. 10) along the dense trajectory, between
    the shooting nodes too (negative: the largest |q_i| / q_i,max - 1); 0 without angle bounds."""
    if problem.q_max is None:
        return 0.0
    return float(np.max(np.abs(traj.y[:, :3]) / problem.q_max - 1))


def jump_nus(layout: Layout, nus: np.ndarray, kind: str) -> np.ndarray:
    """The nu's of the events of ``kind`` ('entry', 'touch' or 'angle-touch')."""
    events = layout.structure.events
    return np.array([nu for nu, i in zip(nus, layout.entries) if events[i].kind == kind])


def failed_checks(problem: Problem, ver: dict, traj: Trajectory) -> list[str]:
    """The checks of :func:`verify` that fail, in words."""
    tol = VERIFICATION_TOLERANCES
    out = [f"{k} = {ver[k]:.3g} > {tol[k]:g}" for k in ("hamiltonian_relative_deviation",) + _MAX_CHECKS
           if k != "bound_violation" and k in ver and ver[k] > tol[k]]
    if ver["eta_min"] < tol["eta_min"]:
        out.append(f"eta < 0 on a constrained arc (min {ver['eta_min']:.3g})")
    if ver["nu_min"] < tol["nu_min"]:
        out.append(f"a jump parameter nu < 0 ({ver['nu_min']:.3g})")
    if ver.get("angle_arc_atom_min", 0.0) < tol["nu_min"]:
        out.append(f"an atom of the direct multiplier at an angle-bound junction < 0 ({ver['angle_arc_atom_min']:.3g})")
    if ver.get("legendre_clebsch_min", 1.0) <= tol["legendre_clebsch_min"]:
        out.append(f"the generalized Legendre-Clebsch condition fails on a singular arc "
                   f"(min eigenvalue {ver['legendre_clebsch_min']:.3g})")
    if ver["bound_violation"] > tol["bound_violation"]:
        out.append(bound_excess(problem, traj)[1])
    return out


def verify(problem: Problem, layout: Layout, z: np.ndarray, traj: Trajectory,
           connection_mismatch: float | None = None) -> dict:
    """The certificate of a shooting solution (issue 4): terminal conditions, H = -1
    (minimum time; H constant for the prescribed tf of energy and power), signs of the
    switching functions (eq. 24), eta >= 0, nu >= 0 (entries, touch points of velocity and
    angle bounds), bounds between the nodes (the angle bounds of eq. 10 in ``angle_excess``
    too: it must not exceed ``bound_violation``'s tolerance); for energy
    and power also dH/du = 0 on the free controls and the continuity of u at the junctions; on cruises
    (``connection_mismatch``, :func:`~r3lib.indirect.trajectory.with_cruise_connections`) that the
    free joints' motion joins the BVP's states at both ends and between its mesh intervals."""
    laws = layout.structure.interval_laws()
    kinds, sides = control_modes(problem, traj, laws)
    x_end = traj.y[-1, : cond.NX]
    h_ref = -1.0 if problem.free_tf else float(np.mean(traj.H))
    constrained = np.array([[cond.constraint_kind(laws[k][j]) is not None for j in range(3)] for k in traj.interval])
    nus = z[layout.nus]
    jumps = np.r_[nus, cruise_jumps(layout, z)]  # every entry's nu, the cruise exits' too
    out = {
        "terminal_error": float(np.max(np.abs(x_end - problem.xf[: cond.NX]))),
        "hamiltonian_max_deviation": float(np.max(np.abs(traj.H - h_ref))),
        "switching_sign_violation": _sign_violation(traj, kinds, sides),
        "eta_min": float(np.min(traj.eta[constrained])) if constrained.any() else 0.0,
        "nu_min": float(np.min(jumps)) if len(jumps) else 0.0,
        "bound_violation": bound_excess(problem, traj)[0],
        "angle_excess": angle_excess(problem, traj),
        "nu_minus_eta_entry": _nu_eta_gap(layout, nus, traj),
    }
    angle_nus = jump_nus(layout, nus, "angle-touch")
    if len(angle_nus):  # nu >= 0 at every angle touch: part of nu_min, reported apart
        out["angle_touch_nu_min"] = float(np.min(angle_nus))
    atoms = angle_arc_atoms(layout, nus, traj)
    if atoms:  # nu1, nu2 of every angle-bound entry are part of nu_min; the atoms of mu reported apart
        out["angle_arc_nu_min"] = float(min(min(a["nu1"], a["nu2"]) for a in atoms))
        out["angle_arc_atom_min"] = float(min(min(a["zeta1"], a["zeta2"]) for a in atoms))
    out["hamiltonian_value"] = float(np.mean(traj.H))
    out["hamiltonian_relative_deviation"] = out["hamiltonian_max_deviation"] / max(1.0, abs(h_ref))
    if cond.regular_hamiltonian(problem.objective):
        jumps = control_jumps(problem, traj)
        out["stationarity"] = _stationarity(traj, kinds)
        out["control_jump"] = float(np.max(jumps, initial=0.0))
    out.update(singular_checks(problem, traj, laws))
    if connection_mismatch is not None:
        out["cruise_connection_error"] = float(connection_mismatch)
    tol = VERIFICATION_TOLERANCES
    out["passed"] = bool(
        all(out[k] <= tol[k] for k in ("hamiltonian_relative_deviation",) + _MAX_CHECKS if k in out)
        and out["eta_min"] >= tol["eta_min"] and out["nu_min"] >= tol["nu_min"]
        and out.get("angle_arc_atom_min", 0.0) >= tol["nu_min"]
        and out.get("legendre_clebsch_min", 1.0) > tol["legendre_clebsch_min"]
    )
    return out


def _eta_rate(traj: Trajectory, interval: int, joint: int, end: bool) -> float:
    """eta_joint' at the start (or ``end``) of an interval of the dense output, one-sided."""
    idx = np.flatnonzero(traj.interval == interval)
    a, b = (idx[-2], idx[-1]) if end else (idx[0], idx[1])
    return float((traj.eta[b, joint] - traj.eta[a, joint]) / (traj.t[b] - traj.t[a]))


def angle_arc_atoms(layout: Layout, nus: np.ndarray, traj: Trajectory) -> list[dict]:
    """Per angle-bound arc: nu1, nu2 and the atoms of the direct multiplier mu >= 0 of S_i at its
    junctions, zeta1 = nu1 + eta_i'(t1+) at the entry and zeta2 = -eta_i'(t2-) at the exit.

    Direct adjoining (Jacobson, Lele, Speyer 1971; Hartl, Sethi, Vickson 1995, sec. 4) jumps
    lambda~ by -zeta grad_x S with zeta >= 0; with lambda~ = lambda + eta grad_x S^(1) - eta'
    grad_x S (:func:`~r3lib.indirect.guess.bdd_from_direct`) and nu2 = eta(t1+), the BDD jump
    -nu1 grad S - nu2 grad S^(1) at the entry and lambda continuous with eta(t2-) = 0 at the
    exit give these zeta.  eta' from the dense output (one-sided difference)."""
    events = layout.structure.events
    out = []
    for n, i in enumerate(layout.entries):
        e = events[i]
        if e.kind != "entry" or e.after.kind != "angle-bound" or layout.entries[:n].count(i):
            continue
        exit_index = next(k for k, x in enumerate(events) if x.kind == "exit" and x.before == e.after)
        j = e.joint - 1
        rate_in = _eta_rate(traj, i + 1, j, end=False)
        out.append({"nu1": float(nus[n]), "nu2": float(nus[n + 1]), "zeta1": float(nus[n]) + rate_in,
                    "zeta2": -_eta_rate(traj, exit_index, j, end=True)})
    return out


def _nu_eta_gap(layout: Layout, nus: np.ndarray, traj: Trajectory) -> float:
    """max |nu - eta_i(t_e+)| over the entries (zero in theory, see conditions; at an angle-bound
    entry its second multiplier nu2)."""
    gaps = [0.0]
    events = layout.structure.events
    for n, i in enumerate(layout.entries):
        if events[i].kind != "entry" or (events[i].after.kind == "angle-bound" and not layout.entries[:n].count(i)):
            continue
        first = np.flatnonzero(traj.interval == i + 1)[0]
        gaps.append(abs(nus[n] - traj.eta[first, events[i].joint - 1]))
    return float(max(gaps))
