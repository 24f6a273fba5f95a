"""``python -m r3lib check FILE --case NAME``: judge a trajectory that another solver produced.

The controls of FILE (:mod:`r3lib.benchmark.submission`) are integrated from
the case's q0 with the model (:mod:`r3lib.benchmark.simulate`, CVODES at
rtol = atol = 1e-12, states sampled inside every row interval).  The report
gives the largest violation of each bound (eqs. 9-11) along the whole motion,
the terminal error max |x(t_f) - x_f| over q and qd, the objective of the case
(t_f for J1, int sum u^2 for J2, int sum (qd u)^2 for J3, eqs. 6-8, as the
integrals of the model run), the case's optimum, the relative gap
(objective - optimum) / optimum, and whether the motion is feasible within
:data:`TOLERANCES`.  A negative gap of an infeasible motion means nothing: a
motion that violates a bound or misses x_f can beat the optimum.
"""
from __future__ import annotations

import numpy as np

from .simulate import ATOL, RTOL, SAMPLES, Simulation, simulate
from .submission import STATE_COLUMNS, Submission, check_times, load_case, read_submission

TOLERANCES = {"terminal_error": 1e-5, "bound_relative": 1e-5}
"""Feasible: terminal error max |x(t_f) - x_f| <= 1e-5 (rad, rad/s) and every bound exceeded by at
most 1e-5 of its value (the export runs the checker on every case's own CSV and records the
figures as ``self_check``)."""

BOUND_NAMES = {"u": "control |u_i| <= umax [V] (eq. 9)", "q": "angle |q_i| <= q_max,i [rad] (eq. 10)",
               "qd": "velocity |qd_i| <= qd_max,i [rad/s] (eq. 11)"}


def _excess(values: np.ndarray, t: np.ndarray, bound) -> dict | None:
    """Largest excess of |values| (M, 3) over ``bound`` (3,), absolute and relative, and where."""
    if bound is None:
        return None
    bound = np.asarray(bound, dtype=float)
    rel = np.abs(values) / bound - 1.0
    k, j = np.unravel_index(np.argmax(rel), rel.shape)
    worst = max(0.0, float(rel[k, j]))
    return {"relative": worst, "absolute": worst * float(bound[j]), "joint": int(j) + 1, "t": float(t[k]),
            "max_ratio": float(rel[k, j] + 1.0)}


def bound_violations(case: dict, sub: Submission, sim: Simulation) -> dict:
    """Per bound family (u at the rows, q and qd at the rows and the samples in between): the
    largest excess; None for bounds the case does not impose."""
    bounds = case["problem"]["bounds"]
    return {"u": _excess(sub.u, sub.t, bounds["u"]),
            "q": _excess(sim.x[:, :3], sim.t, bounds["q"]),
            "qd": _excess(sim.x[:, 3:], sim.t, bounds["qd"])}


def state_difference(sub: Submission, sim: Simulation) -> dict | None:
    """max |solver's state - integrated state| over the rows, per optional state column given."""
    if not sub.states:
        return None
    out = {}
    for name, values in sub.states.items():
        diff = np.abs(values - sim.row_x[:, STATE_COLUMNS.index(name)])
        k = int(np.argmax(diff))
        out[name] = {"max_abs": float(diff[k]), "row": k + 1}
    return out


def objective_values(sub: Submission, sim: Simulation) -> dict:
    """t_f (eq. 6) and the integrals of eqs. 7 and 8 along the model run."""
    return {"tf": float(sub.t[-1]), "energy": sim.energy, "power": sim.power}


def assess(case: dict, sub: Submission, sim: Simulation, controls: str) -> dict:
    """The checker's report on ``sub`` as a JSON-able dict."""
    problem = case["problem"]
    key = "tf" if problem["objective"] == "time" else problem["objective"]
    values = objective_values(sub, sim)
    xf = np.r_[problem["qf"], problem["qdf"]]
    final_error = sim.final_state - xf
    terminal = float(np.max(np.abs(final_error)))
    bounds = bound_violations(case, sub, sim)
    worst_bound = max((b["relative"] for b in bounds.values() if b is not None), default=0.0)
    optimum = float(case["optimum"])
    return {
        "case": case["name"],
        "file": sub.path,
        "controls": controls,
        "rows": len(sub.t),
        "objective_name": key,
        "objective": values[key],
        "optimum": optimum,
        "optimum_certified": bool(case["certified"]),
        "gap": (values[key] - optimum) / optimum,
        "values": values,
        "terminal_error": terminal,
        "final_state_error": final_error.tolist(),
        "max_bound_violation": bounds,
        "feasible": bool(terminal <= TOLERANCES["terminal_error"] and worst_bound <= TOLERANCES["bound_relative"]),
        "tolerances": dict(TOLERANCES),
        "state_difference": state_difference(sub, sim),
        "ignored_columns": list(sub.ignored),
        "integration": {"method": "CVODES (CasADi), interval by interval", "rtol": RTOL, "atol": ATOL,
                        "samples_per_interval": SAMPLES},
    }


def check_file(path, case_name: str, set_dir, controls: str = "linear") -> dict:
    """Read the case and the file, validate them (CheckInputError), integrate, and report."""
    return check_against(load_case(set_dir, case_name), path, controls)


def check_against(case: dict, path, controls: str = "linear") -> dict:
    """:func:`check_file` for a case given as its JSON dict."""
    sub = read_submission(path)
    check_times(sub, case)
    problem = case["problem"]
    sim = simulate(problem["load"], np.r_[problem["q0"], problem["qd0"]], sub.t, sub.u, controls)
    return assess(case, sub, sim, controls)


def _bound_line(name: str, b: dict | None) -> str:
    if b is None:
        return f"  {name:3s} not imposed in this case"
    where = f" (joint {b['joint']}, t = {b['t']:.6f} s)" if b["relative"] > 0 else ""
    return f"  {name:3s} max excess {b['absolute']:.3e} abs, {b['relative']:.3e} rel{where}"


def format_report(report: dict) -> str:
    """The human-readable summary of a report."""
    label = {"tf": "t_f [s]", "energy": "J2 = int sum u^2 [V^2 s]", "power": "J3 = int sum (qd u)^2 [V^2 rad^2/s]"}
    tol = report["tolerances"]
    lines = [
        f"case {report['case']}: {report['file']} ({report['rows']} rows, controls {report['controls']})",
        f"objective {label[report['objective_name']]}: {report['objective']:.10g}",
        f"optimum   {report['optimum']:.10g} ({'certified' if report['optimum_certified'] else 'NOT certified'})",
        f"gap (objective - optimum) / optimum: {report['gap']:+.3e}",
        f"terminal error max |x(t_f) - x_f| over q, qd: {report['terminal_error']:.3e}",
        "bound violations along the motion:",
        *(_bound_line(name, report["max_bound_violation"][name]) for name in ("u", "q", "qd")),
    ]
    if report["state_difference"]:
        worst = max(report["state_difference"].items(), key=lambda kv: kv[1]["max_abs"])
        lines.append(f"solver's states vs integration: max |difference| {worst[1]['max_abs']:.3e} "
                     f"({worst[0]}, row {worst[1]['row']})")
    lines.append(f"feasible: {'yes' if report['feasible'] else 'NO'} (terminal error <= {tol['terminal_error']:g}, "
                 f"bound excess <= {tol['bound_relative']:g} relative)")
    return "\n".join(lines)
