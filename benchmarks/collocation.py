"""Benchmark of the DIRCOL-style collocation: Table 1's refinement 7 -> 81 (issue 3).

Prints, per grid, IPOPT iterations and seconds next to the paper's NPSOL
iterations and SPARC station 2 CPU seconds, the whole chain, and where the
time goes: building the NLP, the NLP functions (Hessian of the Lagrangian,
constraint Jacobian, constraints) and the rest (IPOPT's linear algebra with
MUMPS and its own bookkeeping).  Compiled C interval functions are compared
with CasADi's virtual machine.  Best of ``REPEATS`` chains; the first chain
also builds the NLPs (and compiles, if the disk cache is cold).

Run: ``.venv/bin/python benchmarks/collocation.py``.
"""
from __future__ import annotations

import time

from r3lib import collocation as col
from r3lib.collocation import dircol, transcription
from r3lib import paper
from r3lib.problem import Problem

REPEATS = 5
FUNCTIONS = ("hess_l", "jac_g", "g", "f", "grad_f")


def chain(compiled: bool) -> tuple[float, list[col.CollocationSolution]]:
    t0 = time.perf_counter()
    sols = col.refine(Problem.paper("time"), compiled=compiled)
    return time.perf_counter() - t0, sols


def best_chain(compiled: bool) -> tuple[float, float, list[col.CollocationSolution]]:
    """(first chain incl. building, best chain, its solutions)."""
    first, _ = chain(compiled)
    runs = [chain(compiled) for _ in range(REPEATS)]
    best = min(runs, key=lambda r: r[0])
    return first, best[0], best[1]


def table(sols: list[col.CollocationSolution]) -> None:
    print(f"{'NGRID':>5} {'NY':>4} {'NLEQ':>4} {'iter':>5} {'paper':>5} {'solve s':>8} {'paper s':>8} "
          + " ".join(f"{k:>8}" for k in FUNCTIONS) + f" {'rest':>8} {'tf':>11}")
    for sol, row in zip(sols, paper.TABLE1_COLLOCATION):
        s = sol.stats
        t = {k: s.timings.get(f"nlp_{k}", 0.0) for k in FUNCTIONS}
        rest = s.seconds - sum(t.values())
        print(f"{s.grid:5d} {s.ny:4d} {s.nleq:4d} {s.iterations:5d} {row[3]:5d} {s.seconds:8.4f} {row[5]:8d} "
              + " ".join(f"{t[k]:8.4f}" for k in FUNCTIONS) + f" {rest:8.4f} {s.tf:11.8f}")


def build_times(compiled: bool) -> list[float]:
    dircol.robot_transcription.cache_clear()
    return [dircol.robot_transcription("time", tuple(transcription.normalized_grid(n)), 1e-10, 3000, compiled).build_seconds
            for n in col.PAPER_GRIDS]


def main() -> None:
    t0 = time.perf_counter()
    dircol.robot_interval_functions("time", True)
    print(f"compiled interval functions ready (from the disk cache or gcc) in {time.perf_counter() - t0:.2f} s")
    for compiled in (True, False):
        first, best, sols = best_chain(compiled)
        label = "compiled C" if compiled else "CasADi virtual machine"
        print(f"\n== {label}: Table 1 refinement, best of {REPEATS} (NLP functions: IPOPT's wall times) ==")
        table(sols)
        solve = sum(s.stats.seconds for s in sols)
        builds = build_times(compiled)
        print(f"whole chain 7 -> 81: {best:.3f} s (IPOPT {solve:.3f} s); first chain incl. building {first:.3f} s; "
              f"paper {sum(r[5] for r in paper.TABLE1_COLLOCATION)} s")
        print("building the NLPs [s]: " + ", ".join(f"{n}: {b:.3f}" for n, b in zip(col.PAPER_GRIDS, builds)))
    print("\ntargets: 81-point NLP <= 0.2 s, chain <= 0.5 s")


if __name__ == "__main__":
    main()
