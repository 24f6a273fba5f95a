"""Tests of multiple shooting and the hybrid method (paper sec. 3.2, 3.4, Tables 1-2)."""
import json

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import simpson

from r3lib import paper
from r3lib.errors import ConvergenceError, StructureError
from r3lib.hybrid import hybrid
from r3lib.plots.shooting import figure3
from r3lib.problem import Problem
from r3lib.indirect import Arc, NewtonOptions, Structure, make_layout, shoot, solve_switching_times


@pytest.fixture(scope="module")
def paper_result():
    return hybrid(Problem.paper())


def printed_decimals(value: float) -> int:
    return len(repr(value).split(".")[1])


def test_minimum_time_to_eight_digits(paper_result):
    assert abs(paper_result.tf - paper.TABLE1_SHOOTING["tf"]) < 5e-9


def test_table2_final_row_to_its_printed_digits(paper_result):
    ours = paper_result.shooting.switching_times
    assert len(ours) == paper.TABLE1_SHOOTING["NS"]
    for mine, printed in zip(ours, paper.TABLE2_FINAL):
        assert round(mine, printed_decimals(printed)) == pytest.approx(printed, abs=1e-12), (mine, printed)


def test_verification_passes(paper_result):
    v = paper_result.shooting.verification
    assert v["passed"]
    assert v["terminal_error"] <= 1e-10
    assert v["hamiltonian_max_deviation"] <= 1e-8
    assert v["switching_sign_violation"] <= 1e-8
    assert v["eta_min"] >= -1e-10 and v["nu_min"] > 0
    assert v["bound_violation"] <= 1e-9
    assert v["nu_minus_eta_entry"] <= 1e-12


def test_cross_check_agrees(paper_result):
    assert paper_result.cross_check_gap() < 1e-9
    assert paper_result.cross_check.integrals["energy"] == pytest.approx(
        paper_result.shooting.integrals["energy"], rel=1e-9)


def test_integrals_match_the_dense_trajectory(paper_result):
    """Simpson's rule on every shooting segment (the controls jump at the junctions) against the quadrature."""
    traj = paper_result.shooting.trajectory
    n_seg = paper_result.shooting.layout.n_segments
    t = traj.t.reshape(n_seg, -1)
    run = np.sum(traj.u**2, axis=1).reshape(n_seg, -1)
    energy = sum(simpson(r, x=tt) for r, tt in zip(run, t))
    assert energy == pytest.approx(paper_result.shooting.integrals["energy"], rel=1e-8)


def test_shooting_statistics(paper_result):
    s = paper_result.shooting
    assert s.nodes == paper.TABLE1_SHOOTING["NKNOT"]
    assert s.ndeq == 12
    assert 1 <= s.iterations < 15
    residuals = [h.residual for h in s.history]
    assert residuals[-1] < 1e-10 < residuals[0]


def test_hamiltonian_is_minus_one_everywhere(paper_result):
    h = paper_result.shooting.trajectory.H
    assert np.max(np.abs(h + 1)) < 1e-8


def test_as_dict_is_json(paper_result):
    d = json.loads(json.dumps(paper_result.as_dict()))
    assert set(d["shooting"]) >= {"nodes", "ndeq", "switches", "newton_iterations", "seconds",
                                  "switching_times", "hamiltonian_max_deviation"}
    assert d["shooting"]["switches"] == 8
    assert {a["kind"] for a in d["structure"]} == {"control-bound", "velocity-bound"}
    assert abs(d["tf"] - paper.TABLE1_SHOOTING["tf"]) < 5e-9 and set(d["integrals"]) == {"energy", "power"}
    assert d["integrals"]["energy"] > 3 * 7.5**2 * d["tf"] * 0.5  # u on its bounds most of the time


def test_figure3_has_both_solutions(paper_result):
    fig = figure3(paper_result.collocation[-1], paper_result.shooting)
    gids = {line.get_gid() for ax in fig.axes for line in ax.lines}
    assert {"collocation", "shooting", "collocation-bdd"} <= gids
    labels = [line.get_label() for line in fig.axes[6].lines]  # the lambda_1 panel
    assert all("lambda~" not in label for label in labels) and r"$\tilde\lambda$" in labels[0]
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert ylabels[6].endswith(r"[$\mathrm{s/rad}$]") and ylabels[9].endswith(r"[$\mathrm{s^2/rad}$]")
    lo, hi = fig.axes[6].get_ylim()  # lambda_1 is constant: the panel spans 10 % of its value, not the gap
    assert hi - lo >= 0.1 * abs(paper_result.shooting.trajectory.y[0, 6]) * (1 - 1e-12)


@pytest.mark.parametrize(
    "q0, qf, load",
    [
        ((0.0, -1.5, 0.0), (-1.2, -1.0, -0.8), 15.0),  # two velocity arcs of joint 2
        ((0.2, -1.0, 0.4), (-0.9, -1.6, -0.6), 8.0),
    ],
)
def test_other_maneuvers_converge_with_cross_check(q0, qf, load):
    result = hybrid(Problem(q0, qf, load=load))
    assert result.shooting.verification["passed"]
    assert result.cross_check_gap() < 1e-9
    assert 0.0 < result.collocation[-1].tf - result.tf < 3e-4 * result.tf  # 81 points: 0.9e-4 to 1.8e-4 slower


# --------------------------------------------------------------------------
# Error paths
# --------------------------------------------------------------------------

def test_newton_failure_raises_with_diagnostics(paper_result):
    """Two iterations are not enough from the collocation's guess: an error, not a result."""
    with pytest.raises(ConvergenceError, match="did not converge") as err:
        shoot(Problem.paper(), paper_result.estimated, paper_result.collocation[-1], options=NewtonOptions(max_iter=2))
    assert len(err.value.diagnostics["history"]) == 2


def test_bad_guess_and_nodes(paper_result):
    s = paper_result.shooting
    with pytest.raises(ValueError, match="entries"):
        shoot(Problem.paper(), s.structure, s.z[:-1])
    with pytest.raises(ValueError, match="fewer"):
        make_layout(Problem.paper(), s.structure, nodes=5)


def test_angle_bound_arcs_are_refused_outside_minimum_time():
    """Angle-bound arcs between bang arcs are implemented for minimum time (tests/test_angle_arcs.py),
    not for energy and power."""
    arcs = [Arc("control-bound", 1, 0.0, 0.5, 1), Arc("control-bound", 3, 0.0, 0.5, -1),
            Arc("control-bound", 2, 0.0, 0.2, 1), Arc("angle-bound", 2, 0.2, 0.3, -1),
            Arc("control-bound", 2, 0.3, 0.5, 1)]
    with pytest.raises(StructureError, match="angle-bound"):
        make_layout(Problem.paper("energy", tf=0.5), Structure(tuple(arcs), 0.5, "energy"))


def test_cross_check_needs_a_square_system(paper_result):
    one_switch = [Arc("control-bound", j, 0.0, 0.2 + 0.05 * j, -1) for j in (1, 2, 3)]
    one_switch += [Arc("control-bound", j, 0.2 + 0.05 * j, 0.5, 1) for j in (1, 2, 3)]
    with pytest.raises(StructureError, match="do not fix the times"):
        solve_switching_times(Problem.paper(), Structure(tuple(one_switch), 0.5))
    with pytest.raises(ValueError, match="minimum-time"):
        solve_switching_times(Problem.paper("energy", tf=0.53), paper_result.shooting.structure)


def test_structure_for_another_objective_is_refused(paper_result):
    with pytest.raises(StructureError, match="objective"):
        make_layout(Problem.paper("energy", tf=0.53), paper_result.shooting.structure)


def test_wrong_structure_is_not_returned():
    """Load 1 kg: the 81-point solution hides a touch of the angle bound of q2; the structure
    read off it converges, but the solution violates that bound, and the hybrid method refuses it."""
    with pytest.raises(StructureError, match="violates the necessary conditions.*q2 exceeds its bound"):
        hybrid(Problem.paper(load=1.0))


def test_hybrid_input_checks():
    with pytest.raises(ValueError, match="Problem"):
        hybrid("paper")


def test_cli_hybrid(tmp_path):
    """python -m r3lib solve --method hybrid writes the shooting result as JSON (issue 4)."""
    from r3lib.cli import main

    out = tmp_path / "hybrid.json"
    assert main(["solve", "--method", "hybrid", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["certified"] is True and abs(d["tf"] - paper.TABLE1_SHOOTING["tf"]) < 5e-9
    assert d["summary"].startswith("certified: tf = 0.49518903")
    assert d["shooting"]["switches"] == 8 and d["shooting"]["nodes"] == 15 and d["shooting"]["ndeq"] == 12
    assert sorted(d["shooting"]["switching_times"]) == d["shooting"]["switching_times"]
    assert d["shooting"]["hamiltonian_max_deviation"] < 1e-8
    assert len(d["structure"]) == 11 and {a["joint"] for a in d["structure"]} == {1, 2, 3}
    check = d["collocation_check"]  # the certified tf by Radau IIA on meshes holding its switching times
    assert check["agrees"] is True and abs(check["value"] - d["tf"]) < 1e-8 and check["estimate"] > 0
    assert check["method"].startswith("Radau IIA") and "Radau cross-check tf = 0.49518903" in d["summary"]


def test_cli_hybrid_without_the_collocation_check(tmp_path, monkeypatch, paper_result):
    """--no-cross-check: a certified minimum time without the Radau block (the paper's result reused)."""
    from r3lib import cli
    from r3lib.hybrid import Outcome

    monkeypatch.setattr(cli.hybrid, "solve", lambda problem, grids: Outcome(problem, paper_result.collocation,
                                                                           paper_result, []))
    out = tmp_path / "hybrid.json"
    assert cli.main(["solve", "--method", "hybrid", "--no-cross-check", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["certified"] is True and "collocation_check" not in d and "Radau" not in d["summary"]


def test_same_machinery_minimum_energy():
    """Stationary controls (dH/du = 0) with saturated arcs: the minimum energy of Table 3."""
    result = hybrid(Problem.paper("energy", tf=paper.ENERGY_TF))
    assert result.cross_check is None
    assert result.shooting.verification["passed"]
    optimum = paper.TABLE3["minimum energy"][1]
    assert round(result.shooting.integrals["energy"], 6) == pytest.approx(optimum, abs=1e-12)


def test_same_machinery_unconstrained_minimum_time():
    """Only bang-bang arcs: the unconstrained minimum time of Table 3, with the cross-check."""
    result = hybrid(Problem.paper(velocity_limits=False, angle_limits=False))
    assert result.shooting.verification["passed"] and result.cross_check_gap() < 1e-9
    assert round(result.tf, 8) == pytest.approx(paper.TABLE3["unconstrained minimum time"][0], abs=1e-12)
    assert all(a.kind == "control-bound" for a in result.shooting.structure.arcs)


def test_touch_point_junction_conditions_in_the_bvp():
    """A touch point adds its nu to the unknowns and two conditions (qd on the bound, qdd = 0);
    the adjoint-free count includes them too; energy structures with touches are refused."""
    from r3lib.indirect.bvp import build_residual
    from r3lib.indirect.structure import Touch

    problem = Problem.paper()
    arcs = (Arc("control-bound", 1, 0.0, 0.2, 1), Arc("control-bound", 1, 0.2, 0.5, -1),
            Arc("control-bound", 2, 0.0, 0.25, -1), Arc("control-bound", 2, 0.25, 0.5, 1),
            Arc("control-bound", 3, 0.0, 0.3, 1), Arc("control-bound", 3, 0.3, 0.5, -1))
    plain = Structure(arcs, 0.5)
    touched = Structure(arcs, 0.5, touches=(Touch(2, 0.1, -1),))
    a, b = make_layout(problem, plain, nodes=6), make_layout(problem, touched, nodes=6)
    assert len(b.entries) == 1 and b.size == a.size + 2  # one more interval length, and nu
    n_plain = build_residual(problem, a).size1_out(0)
    assert build_residual(problem, b).size1_out(0) == b.size and n_plain == a.size
    with pytest.raises(StructureError, match="touch points"):
        make_layout(Problem.paper("energy", tf=0.5), Structure(arcs, 0.5, "energy", touches=(Touch(2, 0.1, -1),)))


def test_touch_switch_adds_nu_and_two_conditions_that_keep_H_continuous():
    """A touch-switch of qd2 at a switch of u2 adds only nu to the unknowns (its time is the
    switch's) and two conditions: qd2 on its bound, and H(t+) - H(t-) = W_2(t-) (u2+ - u2-) -
    2 nu qd2 qdd2(t+) = 0 across the jump of lambda_qd2 and the switch (checked at random y);
    the adjoint-free count takes it as one state condition."""
    from r3lib.indirect import conditions as cond
    from r3lib.indirect.bvp import _entry_jump, build_residual, touch_switch_conditions
    from r3lib.indirect import symbolic
    from r3lib.indirect.cross_check import _cross_check_residual
    from r3lib.indirect.structure import Touch

    problem = Problem.paper()
    arcs = (Arc("control-bound", 1, 0.0, 0.2, 1), Arc("control-bound", 1, 0.2, 0.5, -1),
            Arc("control-bound", 2, 0.0, 0.25, -1), Arc("control-bound", 2, 0.25, 0.5, 1),
            Arc("control-bound", 3, 0.0, 0.3, 1), Arc("control-bound", 3, 0.3, 0.5, -1))
    plain, touched = Structure(arcs, 0.5), Structure(arcs, 0.5, touches=(Touch(2, 0.25, -1),))
    a, b = make_layout(problem, plain, nodes=6), make_layout(problem, touched, nodes=6)
    assert len(b.entries) == 1 and b.size == a.size + 1 and build_residual(problem, b).size1_out(0) == b.size
    with pytest.raises(StructureError, match="4 interval lengths against 1 entry tangencies [+] 0 touch conditions"):
        _cross_check_residual(problem, touched)  # counted as one state condition (the structure is not square)
    event = touched.events[1]
    laws = touched.interval_laws()
    before, after = cond.arc_functions(problem, laws[1]), cond.arc_functions(problem, laws[2])
    rng = np.random.default_rng(3)
    y_minus = rng.uniform(-1, 1, 12)
    nu = 0.7
    y_plus = np.array(ca.evalf(_entry_jump(event, ca.DM(y_minus), ca.DM([nu])))).ravel()
    y_minus, y_plus = (np.r_[y, 0.0, 0.0] for y in (y_minus, y_plus))  # the two integrals
    _, h_jump = (float(ca.evalf(v)) for v in touch_switch_conditions(problem, event, laws[1], laws[2], y_minus, y_plus))
    w_minus = float(before.switching(y_minus)[0][1])
    du = float(after.controls(y_plus)[0][1] - before.controls(y_minus)[0][1])
    qdd_plus = float(after.rhs(y_plus)[4])
    assert symbolic.touch_switch_formulas()["identity"] == 0  # the formula, by sympy for one joint
    assert du == pytest.approx(2 * problem.umax)
    assert h_jump == pytest.approx(w_minus * du - 2 * nu * y_minus[4] * qdd_plus, rel=1e-12, abs=1e-12)


def test_adjoint_errors_and_the_gradient_of_the_discrete_minimum_time(paper_result):
    """The collocation's lambda~_1(0) is the gradient of its own minimum time with respect to q1(0)."""
    from r3lib.studies import adjoint_error as ae
    from r3lib.collocation import solve_collocation

    colloc, shot = paper_result.collocation[-1], paper_result.shooting
    (err,) = ae.adjoint_errors([colloc], shot)
    assert err["grid"] == 81 and err["tf_error"] == pytest.approx(colloc.tf - shot.tf)
    # lambda_1 is constant and not changed by the conversion to BDD
    assert err["mean"][0] == pytest.approx(colloc.costate[:, 0].mean() - shot.trajectory.y[0, 6], abs=1e-12)
    fd = ae.value_gradient(lambda p: solve_collocation(p, 81, guess=colloc).tf, colloc.problem, 1)
    assert fd == pytest.approx(colloc.costate[0, 0], abs=1e-5)
    assert ae.error_orders([4e-3, 2e-3, 5e-4]) == pytest.approx([1.0, 2.0])
    with pytest.raises(ValueError):
        ae.value_gradient(lambda p: 0.0, colloc.problem, 4)
    with pytest.raises(ValueError):
        ae.error_orders([1e-3])
