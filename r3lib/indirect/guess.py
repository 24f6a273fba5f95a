"""The initial estimate of the BVP unknowns from a collocation solution (paper sec. 3.4, Remark 5).

The collocation's adjoint estimates belong to the direct-adjoining form; on
velocity-bound arcs they are converted to the BDD adjoints of the BVP
(:func:`~r3lib.indirect.conditions.bdd_from_direct`), with eta estimated from the
bound multipliers of qd.
"""
from __future__ import annotations

import numpy as np

from ..problem import Problem
from . import conditions as cond
from .bvp import Layout
from .structure import Structure


def collocation_eta(sol, structure: Structure) -> np.ndarray:
    """BDD multipliers eta (N, 3) on the velocity-bound arcs, estimated from the
    collocation's bound multipliers of qd (see :func:`conditions.eta_from_bound_multipliers`)."""
    t = np.asarray(sol.t)
    eta = np.zeros((len(t), 3))
    for arc in structure.arcs:
        if arc.kind != "velocity-bound":
            continue
        j = arc.joint - 1
        a = int(np.argmin(np.abs(t - arc.start)))
        b = max(a + 1, int(np.argmin(np.abs(t - arc.end))) - 1)
        eta[:, j] += cond.eta_from_bound_multipliers(t, sol.x[:, 3 + j], sol.bound_multipliers["qd"][:, j], a, b)
    return eta


def collocation_adjoints(sol, structure: Structure) -> tuple[np.ndarray, np.ndarray]:
    """The collocation's adjoint estimates converted to BDD adjoints (Remark 5), and eta, at the grid points."""
    eta = collocation_eta(sol, structure)
    kinds = ["velocity" if any(a.kind == "velocity-bound" for a in structure.joint_arcs(j)) else None
             for j in (1, 2, 3)]
    lam = cond.bdd_from_direct(sol.costate[:, : cond.NX], sol.x[:, : cond.NX], eta, kinds)
    return lam, eta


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
    for n, i in enumerate(layout.entries):
        k = int(np.argmin(np.abs(sol.t - events[i].time)))
        j = events[i].joint - 1
        z[layout.nus][n] = (eta[k, j] if events[i].kind == "entry"  # a touch: the bound multiplier of its grid point
                            else sol.bound_multipliers["qd"][k, j] / (2 * sol.x[k, 3 + j]))
    return z
