"""Benchmark of the second criterion's connection on a cruise (r3lib.indirect.cruise.connect).

The connection is an IPOPT problem (direct multiple shooting over CRUISE_INTERVALS mesh
intervals, RK4 on each) that every converged BVP with a cruise solves, once per cruise.  This
prints, for the cruise of maneuver 36 of ``benchmarks/maneuvers.py`` (seed 1, the maneuver of
tests/test_cruise.py), the wall time of ``connect`` with its RK4 as one SX function (r3lib
since 0.2.7) and with CasADi's ``rk`` integrator plugin (before), the median of REPEATS runs
each, their ratio and the largest difference of the two connections.

Run: ``.venv/bin/python benchmarks/cruise_connection.py``.
"""
from __future__ import annotations

import statistics
import time

import casadi as ca
import numpy as np

from r3lib.hybrid import solve
from r3lib.indirect import cruise
from r3lib.problem import Problem

REPEATS = 3
MANEUVER = {"q0": (-0.293, 0.521, -1.376), "qf": (-0.475, -1.351, -1.674), "load": 3.25, "umax": 7.5}


def plugin_steps(self, rk_steps: int) -> ca.Function:
    """The connection's RK4 as r3lib 0.2.6 built it: CasADi's fixed-step ``rk`` integrator."""
    return ca.integrator("cruise_rk", "rk", self.dae, 0.0, 1.0, {"number_of_finite_elements": rk_steps,
                                                                  "expand": True})


def timed(args: tuple) -> tuple[float, cruise.Connection]:
    """Median wall time of connect(*args) over REPEATS runs, and its connection."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        conn = cruise.connect(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times), conn


def main() -> None:
    problem = Problem(objective="time", **MANEUVER)
    outcome = solve(problem, regularize=False)
    if not outcome.certified:
        raise SystemExit(f"the benchmark maneuver is not certified: {outcome.reason}")
    conn = outcome.result.shooting.connections[0]
    slots = cruise.free_slots(cruise.cruise_joints(conn.law)[1])
    args = (problem, conn.law, conn.x[0], conn.x[-1][slots], float(conn.t[-1]))
    sx_seconds, sx = timed(args)
    original = cruise._CruiseOde.steps
    cruise._CruiseOde.steps = plugin_steps
    try:
        plugin_seconds, plugin = timed(args)
    finally:
        cruise._CruiseOde.steps = original
    print(f"cruise of {conn.law} over {conn.t[-1]:.4f} s, {cruise.CRUISE_INTERVALS} mesh intervals, "
          f"{cruise.RK_STEPS[0]} RK4 steps each; median of {REPEATS}")
    print(f"{'RK4 of the connection':<34}{'seconds':>10}")
    print(f"{'one SX function (0.2.7)':<34}{sx_seconds:>10.2f}")
    print(f"{'CasADi rk integrator (0.2.6)':<34}{plugin_seconds:>10.2f}")
    print(f"ratio 0.2.6 / 0.2.7: {plugin_seconds / sx_seconds:.2f}")
    print(f"largest difference of the two connections: states {np.max(np.abs(sx.x - plugin.x)):.1e}, "
          f"controls {np.max(np.abs(sx.u - plugin.u)):.1e}, energy {abs(sx.energy - plugin.energy):.1e}")


if __name__ == "__main__":
    main()
