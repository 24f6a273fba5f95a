"""Tests of the DIRCOL-style direct collocation (paper sec. 3.3, Table 1, Remarks 1-5)."""
import casadi as ca
import numpy as np
import pytest

from r3lib import collocation as col
from r3lib import codecache
from r3lib.collocation import dircol, solve, transcription
from r3lib import paper
from r3lib.errors import ConvergenceError
from r3lib.problem import Problem


@pytest.fixture(scope="module")
def chain() -> list[col.CollocationSolution]:
    """The paper's refinement 7 -> 13 -> 21 -> 47 -> 81 from the paper's initial guess."""
    return col.refine(Problem.paper("time"))


@pytest.fixture(scope="module")
def energy13() -> col.CollocationSolution:
    return col.solve_collocation(Problem.paper("energy", tf=paper.ENERGY_TF), 13, compiled=False)


# ---------------------------------------------------------------- Table 1
@pytest.mark.parametrize("row", range(1, 5))
def test_table1_tf_rows_13_to_81(chain, row):
    """tf of Table 1 for 13, 21, 47 and 81 grid points, to the 8 printed digits (within 5e-8)."""
    ngrid, *_, tf = paper.TABLE1_COLLOCATION[row]
    sol = chain[row]
    assert sol.stats.grid == ngrid
    assert sol.tf == pytest.approx(tf, abs=5e-8)


@pytest.mark.parametrize("row", range(5))
def test_table1_nlp_dimensions(chain, row):
    """NY = 10 NGRID - 12 free variables and NLEQ = 7 (NGRID - 1) equality constraints, as printed."""
    ngrid, ny, nleq, *_ = paper.TABLE1_COLLOCATION[row]
    stats = chain[row].stats
    assert (stats.grid, stats.ny, stats.nleq) == (ngrid, ny, nleq)
    assert stats.status == "Solve_Succeeded"


@pytest.mark.parametrize("row", range(5))
def test_table1_nzjac_against_the_dense_block_count(chain, row):
    """NZJAC: counting every entry of the 7 x 21 interval blocks reproduces the paper's column to
    within 2.5 % of its value (33.3 -> 32.5 on 7 points, exact from 47 points on); our structural
    count (zeros inside the blocks left out) lies between 70 % and 75 % of that."""
    ngrid, ny, nleq, _, nzjac, *_ = paper.TABLE1_COLLOCATION[row]
    dense = 100 * col.dense_block_nonzeros(ngrid) / (ny * nleq)
    assert dense == pytest.approx(nzjac, rel=0.025)
    assert 0.70 * dense < chain[row].stats.nzjac < 0.75 * dense


def test_seven_point_row_is_a_better_nlp_point_than_the_paper(chain):
    """Our 7-point NLP ends at a smaller tf than Table 1's 0.56901402 (see chapter 3)."""
    assert chain[0].tf < paper.TABLE1_COLLOCATION[0][-1] - 0.05


def test_fixed_tf_has_one_variable_less():
    sol = col.solve_collocation(Problem.paper("energy", tf=0.53), 7, compiled=False)
    assert (sol.stats.ny, sol.stats.nleq) == (10 * 7 - 13, 7 * 6)


def test_solution_arrays_are_consistent(chain):
    sol = chain[-1]
    n = sol.stats.grid
    assert sol.t.shape == (n,) and sol.x.shape == (n, 7) and sol.u.shape == (n, 3)
    assert sol.t[0] == 0 and sol.t[-1] == pytest.approx(sol.tf, rel=1e-15)
    assert sol.objective == pytest.approx(sol.tf, rel=1e-12)
    assert np.allclose(sol.x[0], Problem.paper().x0) and np.allclose(sol.x[-1, :6], Problem.paper().xf)
    assert np.all(np.abs(sol.u) <= 7.5) and np.all(np.abs(sol.x[:, 3:6]) <= np.array([3.0, 1.5, 5.2]))
    assert sol.costate.shape == (n, 7) and sol.costate_mid.shape == (n - 1, 7)
    assert all(sol.bound_multipliers[k].shape == (n, 3) for k in ("q", "qd", "u"))


def test_interpolation_reproduces_grid_values_and_collocation(chain):
    """state() is the C^1 cubic of the scheme: equal at grid points, satisfies the ODE at midpoints."""
    sol = chain[2]
    assert np.allclose(sol.state(sol.t), sol.x, atol=1e-14)
    assert np.allclose(sol.control(sol.t), sol.u, atol=1e-14)
    h = 1e-6
    t = sol.t_mid
    derivative = (sol.state(t + h) - sol.state(t - h)) / (2 * h)
    ode = sol.problem.robot.ode("time")
    f_mid = solve.evaluate_ode(ode, sol.state(t), sol.control(t))
    assert np.abs(derivative - f_mid).max() < 1e-5  # the collocation condition, up to the difference quotient


def test_interpolation_rejects_times_outside(chain):
    with pytest.raises(ValueError, match="times must lie"):
        chain[0].state([chain[0].tf + 0.1])
    with pytest.raises(ValueError, match="times must lie"):
        chain[0].control([-0.1])


# ---------------------------------------------------------------- adjoint estimates
def test_hamiltonian_is_near_minus_one(chain):
    """H = lambda^T f with the multiplier estimates, eq. 25: H = -1 along the minimum-time motion."""
    h = chain[-1].hamiltonian()
    assert np.median(h) == pytest.approx(-1.0, abs=2e-3)
    assert np.abs(h + 1).max() < 0.03  # measured 0.019 at the kinks of the constrained arcs


def test_lambda7_is_one_for_energy(energy13):
    """lambda7 = dJ/dx7 = 1 (eq. 23): checks the sign and scaling of the estimates."""
    assert np.allclose(energy13.costate[:, 6], 1.0, atol=1e-8)
    assert np.allclose(energy13.costate_mid[:, 6], 1.0, atol=1e-8)


def test_switching_functions_give_bang_bang_signs(chain):
    """u_j = -u_max sign(W_j) (eq. 24 with B = M^-1 D) wherever u_j is at its bound and no qd bound is active."""
    sol = chain[-1]
    w = sol.switching_functions()
    qd_free = np.abs(sol.bound_multipliers["qd"]) < 1e-8
    at_bound = np.abs(sol.u) > 7.5 - 1e-6
    mask = at_bound & qd_free
    assert mask.sum() > 50
    assert np.all(w[mask] * sol.u[mask] < 0)


def test_bound_multiplier_signs(chain):
    """IPOPT's lam_x is positive on an active upper bound and negative on an active lower bound."""
    sol = chain[-1]
    for name, values, bound in (("u", sol.u, 7.5), ("qd", sol.x[:, 3:6], np.array([3.0, 1.5, 5.2]))):
        lam = sol.bound_multipliers[name]
        active = np.abs(lam) > 1e-6
        assert np.all(np.sign(lam[active]) == np.sign(values[active]))
        assert np.allclose(np.abs(values[active]), np.broadcast_to(bound, values.shape)[active], atol=1e-6)


# ---------------------------------------------------------------- the scheme on a problem with a known solution
def lq_errors(n: int) -> dict[str, float]:
    """min int x^2 + u^2, x' = u, x(0) = 1, x(1) = 0: x = sinh(1-t)/sinh 1, lambda = 2 cosh(1-t)/sinh 1, J = coth 1."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    ode = ca.Function("lq", [x, u], [ca.vertcat(u, x[0] ** 2 + u**2)])
    tau = np.linspace(0, 1, n)
    tr = transcription.transcribe(ode, tau, free_tf=False, fixed_start=(0, 1), fixed_end=(0,), mayer_state=1)
    inf = np.full(tr.nz, np.inf)
    raw = solve.solve_transcription(tr, np.zeros((n, 2)), np.zeros((n, 1)), 1.0, -inf, inf, [1, 0], [0, 0])
    lam, lam_mid = solve.costate_estimates(raw.defect_multipliers)
    tm = (tau[:-1] + tau[1:]) / 2
    return {
        "J": abs(raw.objective - 1 / np.tanh(1)),
        "x": np.abs(raw.x[:, 0] - np.sinh(1 - tau) / np.sinh(1)).max(),
        "u": np.abs(raw.u[:, 0] + np.cosh(1 - tau) / np.sinh(1)).max(),
        "lambda": np.abs(lam[:, 0] - 2 * np.cosh(1 - tau) / np.sinh(1)).max(),
        "lambda_mid": np.abs(lam_mid[:, 0] - 2 * np.cosh(1 - tm) / np.sinh(1)).max(),
        "lambda2": np.abs(lam[:, 1] - 1).max(),
    }


def test_convergence_order_on_known_solution():
    """Measured orders: objective and states 4 (Hermite-Simpson), controls and adjoint estimates 2."""
    coarse, fine = lq_errors(9), lq_errors(17)
    order = {k: np.log2(coarse[k] / fine[k]) for k in ("J", "x", "u", "lambda", "lambda_mid")}
    assert order["J"] == pytest.approx(4.0, abs=0.1)
    assert order["x"] == pytest.approx(4.0, abs=0.2)
    for k in ("u", "lambda", "lambda_mid"):
        assert order[k] == pytest.approx(2.0, abs=0.15)
    assert fine["lambda2"] < 1e-9


def test_compiled_and_virtual_machine_agree():
    """The C code and CasADi's virtual machine evaluate the same NLP."""
    p = Problem.paper("time")
    a = col.solve_collocation(p, 13, compiled=True)
    b = col.solve_collocation(p, 13, compiled=False)
    assert a.tf == pytest.approx(b.tf, abs=1e-11)
    assert a.stats.iterations == b.stats.iterations


def test_other_maneuver_and_load_reuse_the_nlp():
    """Boundary values and the load are NLP parameters: a second maneuver solves without rebuilding."""
    p = Problem((0.0, -1.5, 0.0), (0.5, -1.7, 0.5), load=10.0)
    first = col.solve_collocation(p, 13, compiled=False)
    again = col.solve_collocation(p.with_(load=0.0), 13, compiled=False)
    assert again.stats.build_seconds == 0.0
    assert first.tf > again.tf  # a heavier load makes the motion slower
    assert np.allclose(first.x[-1, :3], (0.5, -1.7, 0.5))


# ---------------------------------------------------------------- errors
def test_unknown_objective():
    with pytest.raises(ValueError, match="unknown objective"):
        Problem.paper("speed")


def test_boundary_value_outside_bounds():
    with pytest.raises(ValueError, match="angle bound"):
        Problem((0.0, -2.5, 0.0), (1.0, -1.95, 1.0))


def test_infeasible_prescribed_tf():
    """tf = 0.3 s is far below the minimum time 0.495 s: reported, not returned."""
    with pytest.raises(col.InfeasibleProblemError, match="infeasible") as info:
        col.solve_collocation(Problem.paper("energy", tf=0.3), 13, compiled=False)
    assert isinstance(info.value, ValueError) and isinstance(info.value, ConvergenceError)
    assert info.value.diagnostics["status"] == "Infeasible_Problem_Detected"


def test_non_convergence_raises_with_status():
    with pytest.raises(ConvergenceError, match="Maximum_Iterations_Exceeded") as info:
        col.solve_collocation(Problem.paper("time"), 13, max_iter=3, compiled=False)
    assert info.value.diagnostics["iterations"] == 3
    assert info.value.diagnostics["max_defect"] > 1e-3


@pytest.mark.parametrize("grid", [2, [0.0, 1.0], [0.0, 0.6, 0.4, 1.0], [0.1, 0.5, 1.0], [0.0, 0.5, 0.9]])
def test_bad_grids(grid):
    with pytest.raises(ValueError, match="grid"):
        col.solve_collocation(Problem.paper("time"), grid)


def test_bad_arguments():
    with pytest.raises(ValueError, match="Problem"):
        col.solve_collocation("time", 7)
    with pytest.raises(ValueError, match="guess"):
        col.solve_collocation(Problem.paper("time"), 7, guess=np.zeros(3))
    with pytest.raises(ValueError, match="tol"):
        col.solve_collocation(Problem.paper("time"), 7, tol=-1)
    with pytest.raises(ValueError, match="at least one grid"):
        col.refine(Problem.paper("time"), grids=())


def test_nonuniform_grid_and_paper_guess():
    tau = np.array([0.0, 0.1, 0.3, 0.6, 0.8, 1.0])
    x, u = dircol.paper_guess(Problem.paper("time"), tau)
    assert np.allclose(x[:, :3], np.outer(1 - tau, (0, -1.5, 0)) + np.outer(tau, (1, -1.95, 1)))
    assert np.all(x[:, 3:] == 0) and np.all(u == 0)
    sol = col.solve_collocation(Problem.paper("time"), tau, compiled=False)
    assert np.allclose(sol.t / sol.tf, tau)


# ---------------------------------------------------------------- compiled code, figures, Remark 4
def test_without_a_compiler_the_functions_are_kept(monkeypatch):
    funs = list(transcription.interval_functions(dircol.robot_ode("time")))
    monkeypatch.setattr(codecache.shutil, "which", lambda name: None)
    assert codecache.compile_functions(funs) == funs


def test_controls_oscillate_on_constrained_arcs(chain):
    """Remark 4: on the velocity-bounded arcs of joints 2 and 3 the controls jump by volts between grid points."""
    rows = {r["joint"]: r for r in col.control_oscillation(chain[-1])}
    assert all(rows[j]["points on arc"] > 10 for j in (1, 2, 3))
    for j in (2, 3):
        assert rows[j]["mean |du| on arc"] > 2 * rows[j]["mean |du| elsewhere"]


def test_figures(chain):
    from r3lib.plots import collocation as plots

    sol = chain[-1]
    fig = plots.solution_figure(sol)
    gids = {line.get_gid() for ax in fig.axes for line in ax.lines}
    assert {"qd1", "u2", "lambda1", "lambda6", "bound"} <= gids
    assert any(p.get_gid() == "arc" for ax in fig.axes for p in ax.patches)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[3] == r"$u_{1}$ [V]" and labels[6] == r"$\tilde\lambda_{1}$ [$\mathrm{s/rad}$]"
    assert labels[11] == r"$\tilde\lambda_{6}$ [$\mathrm{s^2/rad}$]"
    h_fig = plots.hamiltonian_figure(sol)
    assert {"H", "W1", "W2", "W3", "minus_one"} <= {line.get_gid() for ax in h_fig.axes for line in ax.lines}
    assert len(plots.angles_figure(sol).axes) == 3


def test_sqp_reaches_the_same_points_in_few_iterations():
    """An active-set SQP method (like the paper's NPSOL) ends where IPOPT does, 7 points included."""
    p = Problem.paper("time")
    sqp7 = col.solve_collocation(p, 7, nlp_solver="sqp", compiled=False)
    ipopt7 = col.solve_collocation(p, 7, compiled=False)
    assert sqp7.tf == pytest.approx(ipopt7.tf, abs=1e-9)
    sqp13 = col.solve_collocation(p, 13, guess=sqp7, nlp_solver="sqp", compiled=False)
    assert sqp13.tf == pytest.approx(paper.TABLE1_COLLOCATION[1][-1], abs=5e-8)
    assert sqp13.stats.iterations < 10
    with pytest.raises(ValueError, match="unknown NLP solver"):
        col.solve_collocation(p, 7, nlp_solver="npsol")


# ---------------------------------------------------------------- the total variation term (smoothing)
def two_carts(n: int, smoothing: float | None):
    """Two double integrators, |u_1| <= 1 moving 1 and |u_2| <= 1 moving 1/4, rest to rest in least
    time: cart 1 fixes tf = 2 (bang-bang), cart 2 has slack, so minimum time does not fix u_2."""
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    ode = ca.Function("carts", [x, u], [ca.vertcat(x[2], x[3], u[0], u[1])])
    tau = np.linspace(0, 1, n)
    tr = transcription.transcribe(ode, tau, free_tf=True, smoothing=smoothing)
    hi = tr.pack(np.full((n, 4), np.inf), np.ones((n, 2)), np.inf)
    lo = -hi
    lo[-1] = 0.0
    guess = np.column_stack([np.outer(tau, [1.0, 0.25]), np.zeros((n, 2))])
    return solve.solve_transcription(tr, guess, np.zeros((n, 2)), 2.5, lo, hi, [0, 0, 0, 0], [1, 0.25, 0, 0])


def test_smoothing_gives_the_least_variation_control_of_a_free_joint():
    """With rho sum |u_{k+1} - u_k| the free cart's control is the one of least variation that still
    arrives at tf = 2: +a then -a with a = 4 d / tf^2 = 1/4 (its variation 2a is the least range
    max u - min u of a rest-to-rest move of d in tf).  Cart 1's variation is fixed by its bang-bang
    control, so the term costs no time: tf is the plain collocation's (2 + O(h^2), the switch
    spread over one interval by the piecewise linear control), which leaves u_2 a ramp."""
    rho, n = 1e-4, 41
    raw, plain = two_carts(n, rho), two_carts(n, None)
    assert raw.tf == pytest.approx(plain.tf, abs=1e-9)
    assert abs(raw.tf - 2.0) < 1e-3
    assert raw.objective == pytest.approx(raw.tf)  # the reported objective is tf, without the term
    away = np.abs(np.arange(n) - (n - 1) / 2) > 1  # all but the points next to the switch at tf/2
    t = np.linspace(0, 1, n)
    assert np.allclose(raw.u[away, 1], np.where(t[away] < 0.5, 0.25, -0.25), atol=1e-3)
    assert np.allclose(raw.u[away, 0], np.where(t[away] < 0.5, 1.0, -1.0), atol=1e-6)
    assert np.all(np.abs(np.diff(raw.u[:, 1], 2))[away[1:-1]] < 1e-3)  # no alternation between grid points


def test_smoothing_keeps_the_adjoint_estimates_and_refuses_a_bad_weight():
    """The defect multipliers (adjoint estimates) come back with the defects' shape; rho <= 0 is refused."""
    plain, smooth = two_carts(21, None), two_carts(21, 1e-6)
    assert smooth.defect_multipliers.shape == plain.defect_multipliers.shape
    # cart 1's adjoints (of x1, v1) fix tf and are the same; cart 2's are those of a different control
    assert np.allclose(smooth.defect_multipliers[:, [0, 2]], plain.defect_multipliers[:, [0, 2]], atol=1e-5)
    with pytest.raises(ValueError, match="smoothing weight"):
        two_carts(5, 0.0)


def test_smoothing_removes_remark_4s_oscillation(chain):
    """On the paper's 81 points the controls of joints 2 and 3 alternate on their arcs by 9 to 10 V
    per interval (Remark 4); with rho = 1e-6 s/V times the total variation they are smooth, at a
    cost in tf well below the plain collocation's error (4.4e-5 s); the figure draws both."""
    from r3lib.plots.collocation import smoothing_figure
    sol = chain[-1]
    smooth = col.solve_collocation(sol.problem, sol.t / sol.tf, guess=sol, smoothing=1e-6)
    plain, smoothed = col.control_oscillation(sol), col.control_oscillation(smooth)
    for j in (1, 2):
        assert plain[j]["mean |du| on arc"] > 5.0 and smoothed[j]["mean |du| on arc"] < 0.5
    assert 0.0 < smooth.tf - sol.tf < 2e-5
    assert smooth.stats.smoothing == 1e-6 and sol.stats.smoothing is None
    fig = smoothing_figure(sol, smooth)
    gids = {line.get_gid() for ax in fig.axes for line in ax.get_lines()}
    assert {f"{v}{j}-{k}" for v in ("u", "qd") for j in (1, 2, 3) for k in ("plain", "smoothed")} <= gids
    with pytest.raises(ValueError, match="normalized grid"):
        smoothing_figure(chain[-2], smooth)
