"""Command line: ``python -m r3lib solve ...`` (issue 3).

``export DIR`` and ``check FILE --case NAME`` write the benchmark set and judge
another solver's trajectory against it (issue 14, :mod:`r3lib.benchmark`).

``sweep`` solves many maneuvers on Dask and keeps one row each in ``DIR/results.csv`` (issue 13,
:mod:`r3lib.sweep`).

``solve`` computes one optimal motion of the Manutec r3 and prints a progress
line per grid to stderr, and a one-line summary to stdout; ``--json FILE``
(``-`` for stdout) writes the result instead.  Every result says whether it is
``certified`` (the necessary conditions solved and verified) and, if not, why.
For the minimum power (``--objective power --method hybrid``, never certified) the JSON carries
``cross_check``: J3 by the independent Radau IIA collocation (``value``) and the
``relative_difference`` of the result's J3 to it (about 30 s more; ``--no-cross-check`` skips it).
A certified minimum time carries ``collocation_check`` besides its adjoint-free ``cross_check``:
tf by Radau IIA collocation on meshes holding the certified switching times, its error
``estimate`` and whether it ``agrees`` (within the estimate or to 8 significant digits;
:mod:`r3lib.collocation.aligned`).
Methods are entries of :data:`METHODS`: a function ``(problem, args) -> dict``
whose dict holds at least ``tf``, ``objective`` and ``integrals``.  A new
method (e.g. ``hybrid``) is one more entry there.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

from . import collocation, hybrid
from .benchmark import DEFAULT_SET, CheckInputError, check_file, format_report
from .collocation import InfeasibleProblemError
from .errors import ConvergenceError, StructureError
from .problem import OBJECTIVES, PAPER_Q0, PAPER_QF, Problem

VALUE_OPTIONS = ("--objective", "--tf", "--epsilon", "--q0", "--qf", "--load", "--umax", "--grids", "--method", "--json")
"""Options that take a value; ``--q0 -0.5,-1.0,0.8`` is rewritten to ``--q0=-0.5,-1.0,0.8``."""


def _vector(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers, got {text!r}") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers (one per joint), got {text!r}")
    return values


def _grids(text: str) -> tuple[int, ...]:
    try:
        grids = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not grids or min(grids) < 3:
        raise argparse.ArgumentTypeError(f"every grid needs at least 3 points, got {text!r}")
    return grids


def _progress(stats: collocation.NLPStats) -> None:
    print(
        f"grid {stats.grid:3d}: NY {stats.ny:4d}  NLEQ {stats.nleq:4d}  {stats.iterations:3d} iterations  "
        f"{stats.seconds:7.3f} s  tf = {stats.tf:.8f}  objective = {stats.objective:.8g}",
        file=sys.stderr,
        flush=True,
    )


def stats_dict(stats: collocation.NLPStats) -> dict:
    """One Table 1 row as JSON."""
    keys = ("grid", "ny", "nleq", "iterations", "nzjac", "seconds", "tf", "objective", "status")
    return {k: getattr(stats, k) for k in keys}


def run_collocation(problem: Problem, args: argparse.Namespace) -> dict:
    """The paper's refinement on ``args.grids`` (sec. 3.3, Table 1), warm-started grid to grid."""
    solutions = []
    for grid in args.grids:
        solutions.append(collocation.solve_collocation(problem, grid, guess=solutions[-1] if solutions else None))
        _progress(solutions[-1].stats)
    final = solutions[-1]
    value = f"tf = {final.tf:.10f} s" if problem.objective == "time" else f"{problem.objective} = {final.objective:.10g}"
    return {
        "certified": False,
        "reason": "collocation only: the necessary conditions were not solved (use --method hybrid)",
        "tf": final.tf,
        "objective": final.objective,
        "integrals": final.integrals(),
        "collocation": [stats_dict(s.stats) for s in solutions],
        "summary": f"collocation on {final.stats.grid} points: {value} (not certified by the necessary conditions)",
    }


def run_hybrid(problem: Problem, args: argparse.Namespace) -> dict:
    """Collocation on ``args.grids``, switching structure, multiple shooting (sec. 3.4): always a
    result, ``certified`` or the finest collocation with the ``reason`` (:func:`r3lib.hybrid.solve`)."""
    outcome = hybrid.solve(problem, args.grids)
    for sol in outcome.collocation:
        _progress(sol.stats)
    if outcome.certified:
        shot = outcome.result.shooting
        print(f"shooting: {shot.nodes} nodes, {shot.structure.ns} switching points, {shot.iterations} Newton "
              f"iterations ({shot.jacobians} Jacobians), {shot.seconds:.2f} s, tf = {shot.tf:.10f}", file=sys.stderr, flush=True)
    out = outcome.as_dict()
    out["collocation"] = [stats_dict(s.stats) for s in outcome.collocation]
    out["summary"] = outcome.summary()
    if problem.objective == "power" and not args.no_cross_check:
        from .collocation import radau_events  # here only: it imports scipy.optimize (0.25 s per process)

        out["cross_check"] = radau_events.cross_check(problem, out["objective"])
        print(f"cross-check: {out['cross_check']['method']}: power = {out['cross_check']['value']:.10g} "
              f"({out['cross_check']['seconds']:.1f} s)", file=sys.stderr, flush=True)
        out["summary"] += (f"; Radau cross-check {out['cross_check']['value']:.10g} "
                           f"(relative difference {out['cross_check']['relative_difference']:+.1e})")
    if problem.objective == "time" and outcome.certified and not args.no_cross_check:
        out["collocation_check"] = time_cross_check(problem, outcome.result.shooting)
        out["summary"] += "; " + cross_check_words(out["collocation_check"])
    return out


def time_cross_check(problem: Problem, shooting) -> dict:
    """The certified minimum time checked by Radau IIA collocation on meshes holding its switching
    times (:func:`r3lib.collocation.aligned.aligned_check`), as the JSON's ``collocation_check``
    block (``failure`` where IPOPT did not converge)."""
    from .collocation.aligned import aligned_check  # here only: the Radau NLP is built on first use

    start = time.perf_counter()
    try:
        block = aligned_check(problem, shooting, "radau").as_dict()
    except ConvergenceError as err:
        block = {"method": "Radau IIA collocation on meshes holding the certified switching times", "failure": str(err)}
    block["seconds"] = time.perf_counter() - start
    print(f"cross-check: {block['method']}: " + (f"tf = {block['value']:.10f} ({block['seconds']:.1f} s)"
          if "value" in block else block["failure"]), file=sys.stderr, flush=True)
    return block


def cross_check_words(block: dict) -> str:
    """The minimum time's cross-check in the summary line."""
    if "value" not in block:
        return "Radau cross-check failed (IPOPT did not converge)"
    verdict = (f"agrees within its error estimate {block['estimate']:.1e} s" if block["within_estimate"] else
               "agrees to 8 significant digits" if block["agrees"] else
               f"DISAGREES beyond its error estimate {block['estimate']:.1e} s")
    return f"Radau cross-check tf = {block['value']:.10f} s {verdict}"


METHODS: dict[str, Callable[[Problem, argparse.Namespace], dict]] = {
    "collocation": run_collocation,
    "hybrid": run_hybrid,
}
"""Solution methods of ``solve``: name -> function(problem, args) -> result dict."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m r3lib", description="Optimal motions of the Manutec r3.")
    sub = parser.add_subparsers(dest="command", required=True)
    solve = sub.add_parser("solve", help="compute an optimal point-to-point motion")
    solve.add_argument("--objective", choices=list(OBJECTIVES), default="time",
                       help="J1 time, J2 energy, J3 power, regularized J1 + epsilon J2")
    solve.add_argument("--tf", type=float, default=None, help="prescribed final time [s] (energy, power)")
    solve.add_argument("--epsilon", type=float, default=None, help="weight of J2 in the regularized objective")
    solve.add_argument("--q0", type=_vector, default=PAPER_Q0, help="initial angles a,b,c [rad]")
    solve.add_argument("--qf", type=_vector, default=PAPER_QF, help="final angles a,b,c [rad]")
    solve.add_argument("--load", type=float, default=0.0, help="load [kg], 0 to 15")
    solve.add_argument("--umax", type=float, default=7.5, help="control bound [V]")
    solve.add_argument("--no-velocity-limits", action="store_true", help="drop the bounds of eq. 11")
    solve.add_argument("--no-angle-limits", action="store_true", help="drop the bounds of eq. 10")
    solve.add_argument("--grids", type=_grids, default=collocation.PAPER_GRIDS, help="e.g. 7,13,21,47,81")
    solve.add_argument("--method", choices=list(METHODS), default="collocation")
    solve.add_argument("--json", metavar="FILE", default=None, help="write the result as JSON ('-': stdout)")
    solve.add_argument("--no-cross-check", action="store_true",
                       help="with --method hybrid: skip the Radau collocation cross-check of a certified minimum "
                            "time (5 to 60 s) or of the minimum power (about 30 s)")
    table3 = sub.add_parser("table3", help="the paper's Table 3: the four motions, ours next to the paper's")
    table3.add_argument("--json", metavar="FILE", default=None, help="write the rows as JSON ('-': stdout)")
    add_benchmark_commands(sub)
    add_sweep_command(sub)
    return parser


def _glue_values(argv: list[str]) -> list[str]:
    """Join value options with their value, so that values starting with '-' are not read as flags
    (``--q0 -0.5,1,2``); an option name never counts as a value (``--json --grids 7``)."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in VALUE_OPTIONS and i + 1 < len(argv) and not argv[i + 1].startswith("--"):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def problem_from_args(args: argparse.Namespace) -> Problem:
    """The :class:`Problem` the options describe (raises ValueError for bad input)."""
    return Problem(
        args.q0,
        args.qf,
        objective=args.objective,
        tf=args.tf,
        epsilon=args.epsilon,
        load=args.load,
        umax=args.umax,
        angle_limits=not args.no_angle_limits,
        velocity_limits=not args.no_velocity_limits,
    )


def check_writable(target: str | None) -> None:
    """Raise ValueError (bad input) if the --json target cannot be written, before any solving."""
    if target is None or target == "-":
        return
    path = Path(target)
    if path.is_dir():
        raise ValueError(f"--json {target}: is a directory")
    existed = path.exists()
    try:
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as err:
        raise ValueError(f"--json {target}: cannot be written ({err.strerror})") from None
    if not existed:
        path.unlink()


def _write_json(result: dict, target: str) -> None:
    text = json.dumps(result, indent=2)
    if target == "-":
        print(text)
    else:
        with open(target, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")


def run_table3(args: argparse.Namespace) -> int:
    """``table3``: solve the four motions of Table 3 and print them next to the paper's (issue 5)."""
    check_writable(args.json)
    try:
        from .studies import table3  # imported here: solve needs none of it

        rows = table3.table3(table3.table3_motions())
    except (ConvergenceError, StructureError) as err:  # a solver failed on the paper's own maneuver
        print(f"error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    print(table3.format_table3(rows), file=sys.stderr if args.json == "-" else sys.stdout)
    if args.json is not None:
        _write_json({"table3": [row.as_dict() for row in rows]}, args.json)
    return 0


def add_benchmark_commands(sub) -> None:
    """``export DIR`` and ``check FILE --case NAME`` (issue 14, :mod:`r3lib.benchmark`)."""
    export = sub.add_parser("export", help="write the benchmark set (JSON and CSV per case) into DIR")
    export.add_argument("dir", metavar="DIR")
    export.add_argument("--cases", type=lambda text: text.split(","), default=None,
                        help="comma-separated case names (default: all)")
    check = sub.add_parser("check", help="judge a trajectory (CSV t,u1,u2,u3) against a case of the set")
    check.add_argument("file", metavar="FILE")
    check.add_argument("--case", required=True, help="case name, e.g. paper-energy")
    check.add_argument("--json", metavar="OUT", default=None, help="write the report as JSON ('-': stdout)")
    check.add_argument("--controls", choices=["linear", "constant"], default="linear",
                       help="controls piecewise linear (default) or piecewise constant between rows")
    check.add_argument("--set", metavar="DIR", default=None, help=f"the benchmark set (default: ./{DEFAULT_SET})")


def run_export(args: argparse.Namespace) -> int:
    """``export DIR``: compute the cases and write the set."""
    from .benchmark.export import export  # imported here: it needs the studies, which solve does not

    status = {ConvergenceError: 1, ValueError: 2}  # ConvergenceError first: some are ValueErrors too
    try:
        index = export(args.dir, args.cases, progress=lambda line: print(line, file=sys.stderr, flush=True))
    except tuple(status) as err:
        print(f"error: {err}", file=sys.stderr)
        return next(code for kind, code in status.items() if isinstance(err, kind))
    for case in index["cases"]:
        print(f"{case['name']:26s} {case['objective']:7s} optimum {case['optimum']:.10g}  "
              f"certified {case['certified']}")
    print(f"{len(index['cases'])} cases written to {args.dir}/ ({len(index['refused'])} maneuvers refused)")
    return 0


def run_check(args: argparse.Namespace) -> int:
    """``check FILE --case NAME``: exit 0 (checked; see 'feasible'), 2 for bad input (nothing written)."""
    try:
        report = check_file(args.file, args.case, args.set or DEFAULT_SET, args.controls)
    except CheckInputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(format_report(report), file=sys.stderr if args.json == "-" else sys.stdout)
    if args.json is not None:
        try:
            _write_json(report, args.json)
        except OSError as err:
            print(f"error: cannot write {args.json}: {err.strerror}", file=sys.stderr)
            return 2
    return 0


def add_sweep_command(sub) -> None:
    """``sweep --count N --seed S --out DIR [--objective] [--workers K | --scheduler ADDRESS] [--maneuvers FILE]``."""
    sweep = sub.add_parser("sweep", help="solve many maneuvers on Dask, one row each in DIR/results.csv")
    sweep.add_argument("--count", type=int, default=None, help="number of random maneuvers (or the first N of FILE)")
    sweep.add_argument("--seed", type=int, default=None, help="seed of the random maneuvers")
    sweep.add_argument("--out", required=True, metavar="DIR", help="directory of results.csv (resumed if present)")
    sweep.add_argument("--objective", choices=["time", "energy"], default="time",
                       help="minimum time, or minimum energy at tf = 1.1 t_min")
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="a running Dask scheduler, e.g. tcp://HOST:8786 (workers from 'dask worker')")
    sweep.add_argument("--maneuvers", metavar="FILE", default=None,
                       help="CSV with columns q0_1,q0_2,q0_3,qf_1,qf_2,qf_3,load,umax instead of random ones")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run_sweep_command(args: argparse.Namespace) -> int:
    """``sweep``: exit 0 when every maneuver has a row (certified, uncertified or failed), 2 for bad
    input (options, a bad --maneuvers file, a foreign or corrupt results.csv, no scheduler)."""
    from . import sweep  # imported here: only the sweep needs Dask

    try:
        if args.maneuvers is not None:
            maneuvers = sweep.read_maneuvers(args.maneuvers)[: args.count]
        elif args.count is None or args.seed is None:
            raise ValueError("sweep needs --count N and --seed S (or --maneuvers FILE)")
        else:
            maneuvers = sweep.random_maneuvers(args.count, args.seed)
        sweep.ResultStore(args.out)  # refuses a foreign or corrupt file before a cluster starts
        with sweep.dask_client(args.workers, args.scheduler) as client:
            print(f"sweep: {len(maneuvers)} maneuvers, {args.objective}, Dask scheduler {client.scheduler.address}",
                  file=sys.stderr, flush=True)
            report = sweep.run_sweep(client, maneuvers, args.objective, args.out, progress=not args.no_progress)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(report.summary())
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status: 0 for a result (certified or not), 1 for a solver
    failure that leaves no result, 2 for bad input (a bound violated by the boundary values, a tf
    below the minimum time, an unknown objective, a load outside 0 to 15 kg, an unwritable --json)."""
    parser = build_parser()
    args = parser.parse_args(_glue_values(list(sys.argv[1:] if argv is None else argv)))
    if args.command == "sweep":
        return run_sweep_command(args)
    if args.command in ("export", "check"):
        return run_export(args) if args.command == "export" else run_check(args)
    try:
        if args.command == "table3":
            return run_table3(args)
        check_writable(args.json)
        problem = problem_from_args(args)
        print(f"{args.method}: {problem.describe()}", file=sys.stderr)
        result = METHODS[args.method](problem, args)
    except InfeasibleProblemError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except (ConvergenceError, StructureError) as err:
        print(f"error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    result = {"method": args.method, "problem": problem.describe(), **result}
    if args.json is None:
        print(result["summary"])
    else:
        _write_json(result, args.json)
    return 0
