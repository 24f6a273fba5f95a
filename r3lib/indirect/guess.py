"""The initial estimate of the BVP unknowns from a collocation solution (paper sec. 3.4, Remark 5).

The collocation's adjoint estimates belong to the direct-adjoining form; on
velocity-bound arcs they are converted to the BDD adjoints of the BVP
(:func:`bdd_from_direct`), with eta estimated from the
bound multipliers of qd.
"""
from __future__ import annotations

import numpy as np

from ..problem import Problem
from . import conditions as cond
from .bvp import Layout, cruise_entries
from .cruise import cruise_slots
from .integrators import segment_integrator
from .structure import Structure


def constraint_gradient_x(kind: str, joint: int, x: np.ndarray) -> np.ndarray:
    """grad_x of S^(k-1): of S_{3+i} = qd_i^2 - qd_max^2 (velocity, k=1) or of
    S_i^(1) = 2 q_i qd_i (angle, k=2); ``joint`` is 0-based."""
    g = np.zeros(cond.NX)
    if kind == "velocity":
        g[3 + joint] = 2 * x[3 + joint]
    elif kind == "angle":
        g[joint] = 2 * x[3 + joint]
        g[3 + joint] = 2 * x[joint]
    else:
        raise ValueError(f"constraint kind must be 'velocity' or 'angle', got {kind!r}")
    return g


def bdd_from_direct(lam_tilde: np.ndarray, x: np.ndarray, eta: np.ndarray, kinds, eta_rate=None) -> np.ndarray:
    """lambda_BDD = lambda~ - sum_i eta_i grad_x S_i^(k-1) (Remark 5), pointwise; on an angle arc
    (second order) also + eta_i' grad_x S_i (``eta_rate``: (N, 3), eta'): lambda~ = lambda +
    eta grad_x S^(1) - eta' grad_x S makes lambda~' = -H~_x with the direct multiplier mu = eta''
    of S (substitute into lambda' = -H_x: (eta' + kappa) grad S^(1) + (kappa' + mu) grad S = 0).

    Checked numerically for velocity arcs (first order) on the paper's maneuver and on the
    Bryson-Denham boundary arc (tests/test_angle_arcs.py).

    ``lam_tilde``, ``x``: (N, 6); ``eta``: (N, 3) BDD multipliers (zero off the
    arcs); ``kinds``: per joint 'velocity', 'angle' or None.
    """
    lam_tilde, x, eta = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (lam_tilde, x, eta))
    if lam_tilde.shape[1] < cond.NX or x.shape[1] < cond.NX or eta.shape[1] != 3 or len({len(lam_tilde), len(x), len(eta)}) != 1:
        raise ValueError("lam_tilde and x need N rows of at least 6 columns, eta N rows of 3")
    out = lam_tilde[:, :cond.NX].copy()
    for j, kind in enumerate(kinds):
        if kind is None:
            continue
        for k in range(len(out)):
            if eta[k, j] != 0.0:
                out[k] -= eta[k, j] * constraint_gradient_x(kind, j, x[k])
            if kind == "angle" and eta_rate is not None:
                out[k, j] += 2 * eta_rate[k, j] * x[k, j]
    return out


def angle_arc_multipliers(t: np.ndarray, q: np.ndarray, lam_q: np.ndarray, start: int, end: int):
    """eta_i, eta_i' at grid points start..end of an angle-bound arc, and the entry multipliers
    (nu1, nu2), from the collocation's bound multipliers of q_i.

    Direct adjoining puts a measure mu >= 0 on S_i; on a second order arc mu = eta'' with
    eta(t2) = 0, so eta(t) = int_t^{t2} (s - t) dmu(s) (the atom of mu at the exit included),
    eta' = -int_t^{t2} dmu; at the entry nu2 = eta(t1+) and nu1 = int_{t1}^{t2} dmu (the entry's
    atom zeta1 = nu1 + eta'(t1+)).  The weight of mu at t_k is lam_x(q_i, k) / (2 q_i(t_k))."""
    if not (0 <= start < end < len(t)):
        raise ValueError(f"arc indices must satisfy 0 <= start < end < {len(t)}, got {start}, {end}")
    eta, rate = np.zeros(len(t)), np.zeros(len(t))
    weights = lam_q[start : end + 1] / (2 * q[start : end + 1])
    times = t[start : end + 1]
    for n in range(len(times)):
        later = slice(n + 1, None)
        eta[start + n] = np.sum((times[later] - times[n]) * weights[later])
        rate[start + n] = -np.sum(weights[later])
    return eta, rate, (float(np.sum(weights)), float(eta[start]))


def eta_from_bound_multipliers(t: np.ndarray, qd: np.ndarray, lam_qd: np.ndarray, start: int, end: int) -> np.ndarray:
    """BDD multiplier eta_i(t_k) of a velocity-bound arc on grid points start..end (inclusive).

    Direct adjoining puts a multiplier eta~ on S_{3+i} itself; on a first order
    arc eta_BDD(t) = int_t^{t_exit} eta~ ds, and the collocation's bound
    multiplier of qd_i at t_k approximates 2 qd_i eta~(t_k) times a weight.  So
    eta(t_k) = sum_{k' >= k, interior of the arc} lam_x(qd_i, k') / (2 qd_i(t_k')).
    The first and last grid points of the arc are excluded (they carry the junctions).
    """
    if not (0 <= start < end < len(t)):
        raise ValueError(f"arc indices must satisfy 0 <= start < end < {len(t)}, got {start}, {end}")
    eta = np.zeros(len(t))
    terms = np.zeros(len(t))
    inner = slice(start + 1, end)
    terms[inner] = lam_qd[inner] / (2 * qd[inner])
    tail = np.cumsum(terms[::-1])[::-1]
    eta[start : end + 1] = tail[start : end + 1]
    return eta


def collocation_eta(sol, structure: Structure) -> np.ndarray:
    """BDD multipliers eta (N, 3) on the velocity-bound (and held) arcs, estimated from the
    collocation's bound multipliers of qd (see :func:`eta_from_bound_multipliers`)."""
    t = np.asarray(sol.t)
    eta = np.zeros((len(t), 3))
    for arc in structure.arcs:
        if arc.kind not in ("velocity-bound", "held"):
            continue
        j = arc.joint - 1
        a = int(np.argmin(np.abs(t - arc.start)))
        b = max(a + 1, int(np.argmin(np.abs(t - arc.end))) - 1)
        eta[:, j] += eta_from_bound_multipliers(t, sol.x[:, 3 + j], sol.bound_multipliers["qd"][:, j], a, b)
    return eta


def _angle_arcs(sol, structure: Structure):
    """(arc, eta, eta', (nu1, nu2)) of every angle-bound arc (:func:`angle_arc_multipliers`)."""
    t = np.asarray(sol.t)
    out = []
    for arc in structure.arcs:
        if arc.kind == "angle-bound":
            j = arc.joint - 1
            a, b = (int(np.argmin(np.abs(t - v))) for v in (arc.start, arc.end))
            out.append((arc, *angle_arc_multipliers(t, sol.x[:, j], sol.bound_multipliers["q"][:, j], a, max(b, a + 1))))
    return out


def collocation_adjoints(sol, structure: Structure) -> tuple[np.ndarray, np.ndarray]:
    """The collocation's adjoint estimates converted to BDD adjoints (Remark 5), and eta, at the grid points."""
    eta_v = collocation_eta(sol, structure)
    eta_a, rate = np.zeros_like(eta_v), np.zeros_like(eta_v)
    for arc, eta_arc, rate_arc, _ in _angle_arcs(sol, structure):
        eta_a[:, arc.joint - 1] += eta_arc
        rate[:, arc.joint - 1] += rate_arc
    x = sol.x[:, : cond.NX]
    lam = sol.costate[:, : cond.NX]
    for kind, eta in (("velocity", eta_v), ("angle", eta_a)):  # a joint may have arcs of both kinds
        arcs = (f"{kind}-bound",) + (("held",) if kind == "velocity" else ())
        kinds = [kind if any(a.kind in arcs for a in structure.joint_arcs(j)) else None for j in (1, 2, 3)]
        lam = bdd_from_direct(lam, x, eta, kinds, rate)
    return lam, eta_v + eta_a


def initial_guess(problem: Problem, layout: Layout, sol) -> np.ndarray:
    """z from a collocation solution: states by its Hermite interpolant, adjoints
    converted to BDD and interpolated linearly, times from the structure, nu = eta(t_e)."""
    structure = layout.structure
    lam, eta = collocation_adjoints(sol, structure)
    lengths = np.diff([0.0] + structure.switching_times + [structure.tf])
    times = layout.node_times(lengths)
    z = np.zeros(layout.size)
    z[:6] = lam[0]
    for s in range(1, layout.n_segments):
        x = sol.state([times[s]])[0, : cond.NX]
        lam_s = [np.interp(times[s], sol.t, lam[:, i]) for i in range(cond.NX)]
        z[layout.node(s)] = np.r_[x, lam_s]
    z[layout.lengths] = lengths
    events = structure.events
    arc_nus = {arc.start: nus for arc, _, _, nus in _angle_arcs(sol, structure)}
    for n, i in enumerate(layout.entries):
        k = int(np.argmin(np.abs(sol.t - events[i].time)))
        j = events[i].joint - 1
        if events[i].kind == "entry" and events[i].after.kind == "angle-bound":  # nu1, then nu2
            z[layout.nus][n] = arc_nus[events[i].after.start][layout.entries[:n].count(i)]
        else:
            z[layout.nus][n] = eta[k, j] if events[i].kind == "entry" else touch_nu(sol, events[i].kind, j, k)
    for i in layout.cruises:
        cruise_guess(problem, layout, sol, (lam, eta), z, i, times)
    return z


def cruise_guess(problem: Problem, layout: Layout, sol, adjoints: tuple, z: np.ndarray, i: int,
                  times: np.ndarray) -> None:
    """x_F(t2+) of the cruise that event i ends from the collocation (the estimated eta where a
    free joint goes on its velocity bound there, :func:`~r3lib.indirect.bvp.cruise_entries`), and the
    node values inside the cruise integrated from y(t1+) (x and the BDD adjoints of the collocation,
    lambda_F = 0) with the BVP's cruise law (:func:`~r3lib.indirect.cruise.cruise_expressions`)."""
    lam, eta = adjoints
    events = layout.structure.events
    t1, t2 = events[i - 1].time, events[i].time  # a cruise is one interval: no event inside
    laws = layout.structure.interval_laws()
    law = laws[i]
    slots = cruise_slots(law)
    end = sol.state([t2])[0, slots]
    after = min(int(np.searchsorted(sol.t, t2)) + 1, len(sol.t) - 1)
    for k in cruise_entries(laws[i + 1], slots):
        end[k] = eta[after, slots[k] - 3]
    z[layout.cruise_end(i)] = end
    y1 = np.r_[sol.state([t1])[0, : cond.NX], [np.interp(t1, sol.t, lam[:, k]) for k in range(cond.NX)]]
    y1[[cond.NX + k for k in slots]] = 0.0
    for s, seg in enumerate(layout.segments):
        if s > 0 and seg.interval == i:  # the first node of the cruise holds y(t1+) itself
            fraction = (times[s] - t1) / (t2 - t1)
            z[layout.node(s)] = y1 if fraction < 1e-9 else \
                np.array(segment_integrator(problem, law, fraction)(x0=y1, p=t2 - t1)["xf"]).ravel()


def touch_nu(sol, kind: str, joint: int, k: int) -> float:
    """nu of a touch point at grid point k from the collocation's bound multipliers (the direct
    adjoining multiplier of S on the grid is lam_x / dS/dx there): of qd_i, lam_x / (2 qd_i) at k
    ('touch', 'touch-switch'); of q_i, summed over k - 1..k + 1, lam_x / (2 q_i) ('angle-touch', the mesh may
    spread the touch over neighbouring points).  Joint 0-based."""
    if kind != "angle-touch":  # 'touch' or 'touch-switch'
        return float(sol.bound_multipliers["qd"][k, joint] / (2 * sol.x[k, 3 + joint]))
    near = slice(max(k - 1, 0), k + 2)
    return float(np.sum(sol.bound_multipliers["q"][near, joint] / (2 * sol.x[near, joint])))
