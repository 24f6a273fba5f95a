"""Dense output along a shooting solution: states, adjoints, controls, multipliers, H and W (paper Fig. 3)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem import Problem
from . import conditions as cond
from .bvp import Layout
from .cruise import CONNECTION_TARGET, RK_STEPS, connect, connection_samples, cruise_slots
from .integrators import NXL, CvodesOptions, segment_integrator


@dataclass
class Trajectory:
    """Dense values along the shooting solution: t (n,), y (n, 14) = (x, lambda, int u^2,
    int (qd u)^2), u (n, 3), eta (n, 3), H (n,), W (n, 3), W~ (n, 3), interval index (n,)."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    eta: np.ndarray
    H: np.ndarray
    W: np.ndarray
    W_tilde: np.ndarray
    interval: np.ndarray


def node_values(layout: Layout, z: np.ndarray, problem: Problem) -> list[np.ndarray]:
    y0 = np.r_[problem.x0[: cond.NX], z[:6]]
    return [y0] + [z[layout.node(s)] for s in range(1, layout.n_segments)]


def dense_trajectory(problem: Problem, layout: Layout, z: np.ndarray, per_segment: int = 40,
                     cvodes: CvodesOptions = CvodesOptions()) -> Trajectory:
    """Integrate every segment from its node value with dense output and evaluate
    controls, multipliers, H and the switching functions there."""
    lengths = z[layout.lengths]
    times = layout.node_times(lengths)
    ts, ys, ks = [], [], []
    quad = np.zeros(2)
    for s, (seg, y_start) in enumerate(zip(layout.segments, node_values(layout, z, problem))):
        y_s = np.r_[y_start, quad]
        out = np.array(segment_integrator(problem, seg.law, seg.fraction, cvodes, per_segment)(
            x0=y_s, p=lengths[seg.interval])["xf"]).T
        block = np.vstack([y_s, out])
        ys.append(block)
        ts.append(times[s] + np.linspace(0, 1, per_segment + 1) * (times[s + 1] - times[s]))
        ks.append(np.full(per_segment + 1, seg.interval))
        quad = out[-1, NXL:]
    t, y, k = np.concatenate(ts), np.vstack(ys), np.concatenate(ks)
    n = len(t)
    u, eta, h, w, wt = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3))
    laws = layout.structure.interval_laws()
    for interval in np.unique(k):
        idx = np.flatnonzero(k == interval)
        af = cond.arc_functions(problem, laws[interval])
        yy = y[idx].T
        uu, ee = af.controls.map(len(idx))(yy)
        ww, wwt = af.switching.map(len(idx))(yy)
        u[idx], eta[idx] = np.array(uu).T, np.array(ee).T
        w[idx], wt[idx] = np.array(ww).T, np.array(wwt).T
        h[idx] = np.array(af.hamiltonian.map(len(idx))(yy)).ravel()
    return Trajectory(t, y, u, eta, h, w, wt, k)


def control_jumps(problem: Problem, traj: Trajectory) -> np.ndarray:
    """max_j |u_j(t+) - u_j(t-)| / u_max at every junction between intervals (the dense
    trajectory holds both one-sided values at the same t)."""
    k = np.flatnonzero(np.diff(traj.interval) != 0)
    return np.max(np.abs(traj.u[k + 1] - traj.u[k]), axis=1) / problem.umax if len(k) else np.zeros(0)


def with_cruise_connections(problem: Problem, layout: Layout, traj: Trajectory,
                            per_interval: int = 8) -> tuple[Trajectory, list, float]:
    """The dense trajectory with the second criterion's motion on every cruise
    (:func:`~r3lib.indirect.cruise.connect`): the BVP holds the free joints there, the connection
    moves them from x_F(t1) to the BVP's x_F(t2+).  On the cruise the adjoints are those of the
    BVP (linear in t), eta, H and W follow from them at the connection's states; the integrals
    after a cruise shift by what the connection adds.  Returns the trajectory, the connections
    and the largest mismatch of a connection (its mesh defects and its ends)."""
    laws = layout.structure.interval_laws()
    connections, mismatch = [], 0.0
    for i in layout.cruises:
        rows = np.flatnonzero(traj.interval == i)
        after = np.flatnonzero(traj.interval > i)
        law = laws[i]
        slots = cruise_slots(law)
        t1, t2 = traj.t[rows[0]], traj.t[rows[-1]]
        x2 = traj.y[after[0], slots]
        x1 = traj.y[rows[0], : cond.NX]  # x(t1) as the BVP has it
        for rk_steps in RK_STEPS:  # a finer RK4 in the NLP where CVODES misses its mesh states
            conn = connect(problem, law, x1, x2, t2 - t1, rk_steps=rk_steps)
            tc, xc, uc, qc, gap = connection_samples(problem, conn, per_interval)
            miss = max(gap, float(np.max(np.abs(xc[-1, slots] - x2))), float(np.max(np.abs(xc[0] - x1))))
            if miss <= CONNECTION_TARGET:
                break
        mismatch = max(mismatch, miss)
        t_new = t1 + tc
        lam = np.column_stack([np.interp(t_new, traj.t[rows], traj.y[rows, cond.NX + k]) for k in range(cond.NX)])
        y_new = np.column_stack([xc, lam, traj.y[rows[0], NXL:] + qc])
        shift = y_new[-1, NXL:] - traj.y[rows[-1], NXL:]
        af = cond.arc_functions(problem, law)
        _, eta = af.controls.map(len(t_new))(y_new.T)
        w, wt = af.switching.map(len(t_new))(y_new.T)
        h = np.array(af.hamiltonian.map(len(t_new))(y_new.T)).ravel()
        parts = []
        for name, new in (("t", t_new), ("y", y_new), ("u", uc), ("eta", np.array(eta).T), ("H", h),
                          ("W", np.array(w).T), ("W_tilde", np.array(wt).T), ("interval", np.full(len(t_new), i))):
            old = getattr(traj, name)
            if name == "y":
                old = old.copy()
                old[after, NXL:] += shift
            parts.append(np.concatenate([old[: rows[0]], new, old[rows[-1] + 1 :]]))
        traj = Trajectory(*parts)
        connections.append(conn)
    return traj, connections, mismatch
