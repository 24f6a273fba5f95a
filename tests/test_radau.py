"""Radau IIA collocation (r3lib.collocation.radau, radau_events; issue 17): the scheme's order, J2 against
the certified indirect solution, the meshes, and the CLI's cross-check of J3."""
from __future__ import annotations

import json

import numpy as np
import pytest

from r3lib import cli, hybrid, paper
from r3lib.collocation import radau_events, refine
from r3lib.collocation.radau import RadauMesh, SmoothControl, lagrange_basis, radau_coefficients, solve_radau
from r3lib.collocation.radau_events import Event, event_mesh, solve_fitted
from r3lib.problem import Problem

TF = 0.53


def _radau_step(lam: complex, h: float, d: int) -> complex:
    """One step of (R1) for x' = lam x from x_0 = 1: solve sum_r D_rj x_r = h lam x_j for x_1..x_d."""
    _, dmat, _ = radau_coefficients(d)
    a = dmat[1:].T - h * lam * np.eye(d)
    return np.linalg.solve(a, -dmat[0] * 1.0)[-1]


@pytest.mark.parametrize("d", [2, 3, 4])
def test_the_scheme_has_order_2d_minus_1_on_x_prime_equals_lambda_x(d):
    """Closed form exp(lam t): the error at t = 1 after n steps falls like n^-(2d - 1)."""
    lam = -1.0 + 2.0j
    errors = []
    for n in (4, 8, 16):
        x = 1.0
        for _ in range(n):
            x *= _radau_step(lam, 1.0 / n, d)
        errors.append(abs(x - np.exp(lam)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - (2 * d - 1)) < 0.3), orders


def test_radau_points_weights_and_differentiation():
    c, dmat, b = radau_coefficients(3)
    assert c[0] == 0.0 and c[-1] == pytest.approx(1.0, abs=1e-15)
    assert b.sum() == pytest.approx(1.0, abs=1e-14)
    for k in range(5):  # the quadrature (R2) is exact up to degree 2d - 2 = 4
        assert b @ c[1:] ** k == pytest.approx(1.0 / (k + 1), abs=1e-14)
    assert b @ c[1:] ** 5 != pytest.approx(1.0 / 6, abs=1e-6)
    # D differentiates polynomials of degree <= d exactly
    assert np.allclose(c**3 @ dmat, 3 * c[1:] ** 2, atol=1e-12)
    assert np.allclose(lagrange_basis(c, c), np.eye(4))


def test_event_mesh_puts_boundaries_at_events_and_bisects():
    mesh = event_mesh([Event("junction", 0, 0.1), Event("zero", 2, 0.3)], TF, base=10, grading=3)
    assert np.any(np.isclose(mesh.tau * TF, 0.1, rtol=0, atol=1e-15))
    assert np.any(np.isclose(mesh.tau * TF, 0.3, rtol=0, atol=1e-15))
    h = np.diff(mesh.tau)
    assert h.min() == pytest.approx(h.max() / 8, rel=0.5)  # three halvings towards the events
    finer = mesh.bisected()
    assert finer.elements == 2 * mesh.elements and np.all(np.isin(mesh.tau, finer.tau))
    window = event_mesh([Event("singular", 2, 0.5)], TF, base=40).smooth
    assert window == (SmoothControl(2, (0.5 - 0.5 * TF / 40) / TF, (0.5 + 0.5 * TF / 40) / TF, 6),)
    with pytest.raises(ValueError):
        RadauMesh(np.array([0.0, 0.5, 0.4, 1.0]))


@pytest.fixture(scope="module")
def certified_energy():
    """J2 at the paper's maneuver by the hybrid method (certified by the necessary conditions)."""
    out = hybrid.solve(Problem.paper("energy", tf=TF))
    assert out.certified
    return out.result.shooting


def test_j2_converges_to_the_certified_value_with_order_about_5(certified_energy):
    """An independent check of the transcription: the certified J2 = 20.4042467... by multiple shooting."""
    problem = Problem.paper("energy", tf=TF)
    coarse = solve_fitted(problem, 20, 0)
    fine = solve_fitted(problem, 20, 1, guess=coarse.solution, events=coarse.events)
    e0, e1 = (abs(f.solution.objective - certified_energy.objective) for f in (coarse, fine))
    assert np.log2(e0 / e1) > 4.0  # measured: 4.9
    assert e1 < 2e-10 * certified_energy.objective  # measured: 8e-11 on 92 elements
    junctions = [e.t for e in fine.events if e.kind == "junction"]
    assert np.allclose(junctions, certified_energy.switching_times, rtol=0, atol=1e-7)
    assert np.isclose(fine.solution.integral("energy"), fine.solution.objective, rtol=1e-13)


def test_cli_power_hybrid_carries_the_radau_cross_check(tmp_path, monkeypatch):
    """The block is there, with the Radau J3 and the relative difference of the result's J3 to it
    (for speed the hybrid method is replaced by one uncertified 21-point collocation, and the fitted
    Radau solve by one on 40 equal elements)."""
    monkeypatch.setattr(radau_events, "solve_fitted", lambda problem, base, level: radau_events.FittedSolution(
        solve_radau(problem, 40), [], 0.0, 1))
    monkeypatch.setattr(cli.hybrid, "solve", lambda problem, grids: hybrid.Outcome(
        problem, refine(problem, (7, 21)), None, ["test: no structure hypothesis tried"]))
    out = tmp_path / "power.json"
    args = ["solve", "--objective", "power", "--tf", "0.53", "--method", "hybrid", "--json", str(out)]
    assert cli.main(args) == 0
    result = json.loads(out.read_text())
    block = result["cross_check"]
    assert result["certified"] is False
    assert abs(block["value"] / paper.TABLE3["minimum power"][2] - 1) < 1e-4  # the paper's J3 is 7.7e-5 high
    assert block["relative_difference"] == pytest.approx(result["objective"] / block["value"] - 1, rel=1e-12)
    assert abs(block["relative_difference"]) > 1e-5  # 21 points are far from converged
    assert cli.main(args[:-2] + ["--no-cross-check", "--json", str(out)]) == 0
    assert "cross_check" not in json.loads(out.read_text())


def test_radau_mesh_figure_draws_the_elements_and_one_line_per_event():
    from r3lib.plots.objectives import radau_mesh_figure

    mesh = event_mesh([Event("junction", 0, 0.1), Event("singular", 2, 0.4)], TF, base=10, grading=2)
    fig = radau_mesh_figure(mesh.tau * TF, [{"kind": "junction", "t": 0.1}, {"kind": "singular", "t": 0.4}])
    ax = fig.axes[0]
    (elements,) = [line for line in ax.lines if line.get_gid() == "elements"]
    assert len(elements.get_xdata()) == mesh.elements
    assert len(ax.lines) == 3 and ax.get_yscale() == "log"
