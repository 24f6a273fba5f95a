"""How far the continuation of the regularized minimum time gets (issue 12, book chapter 5).

The maneuver of issue 12 (-1.873, -0.785, 0.227) -> (-1.525, -0.228, 0.163) with a 10 kg load:
the hybrid method certifies J = tf + epsilon int sum u^2 at epsilon = 1e-3; then
:func:`r3lib.indirect.regularization.continuation` lowers epsilon, every step certified, until
``--seconds`` have passed.  Prints one row per certified step (epsilon, tf, the energy, the
bracket of t_min of eq. (*) in :mod:`r3lib.indirect.regularization` and its width, switching
points, Newton iterations, seconds) and why it stopped.

Run: ``.venv/bin/python benchmarks/regularization.py [--seconds 600] [--epsilon-min 1e-9]``.
"""
from __future__ import annotations

import argparse
import time

from tabulate import tabulate

from r3lib.hybrid import solve
from r3lib.indirect import regularization as rg
from r3lib.problem import Problem

MANEUVER = Problem((-1.873, -0.785, 0.227), (-1.525, -0.228, 0.163), load=10.0)


def main(seconds: float, epsilon_min: float) -> None:
    start = time.perf_counter()
    first = solve(rg.regularized(MANEUVER, 1e-3))
    if not first.certified:
        print(f"epsilon = 1e-3 not certified: {first.reason}")
        return
    print(f"epsilon = 1e-3 certified in {time.perf_counter() - start:.1f} s")
    steps = rg.continuation(first.result.shooting, epsilon_min=epsilon_min, seconds=seconds)
    rows = [(f"{eps:.3e}", f"{tf:.10f}", f"{e:.5f}", f"{lo:.8f}", f"{hi - lo:.2e}", s.structure.ns, s.iterations,
             f"{s.seconds:.1f}") for (eps, tf, e, lo, hi), s in zip(steps.rows(), steps.solutions)]
    print(tabulate(rows, ["epsilon", "tf [s]", "E", "t_min >=", "bracket width [s]", "switching points",
                          "Newton iterations", "seconds (last solve)"], disable_numparse=True))
    print(f"{len(steps.solutions)} certified steps in {time.perf_counter() - start:.0f} s; {steps.stopped}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--epsilon-min", type=float, default=1e-9)
    args = parser.parse_args()
    main(args.seconds, args.epsilon_min)
