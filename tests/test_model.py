"""Tests of the DFVLR model 2 (paper eqs. 1-4) against the original routine and physics."""
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from r3lib import Robot
from r3lib import model
from r3lib.model import fit_eq2_coefficients

DATA = Path(__file__).parent / "data" / "r3_dynamics_vectors.csv"
RNG = np.random.default_rng(2026)


def reference_rows() -> np.ndarray:
    return np.loadtxt(DATA, delimiter=",", skiprows=1)


def test_reference_file_is_complete():
    rows = reference_rows()
    assert rows.shape == (200, 13)
    assert set(np.unique(rows[:, 0])) == {0.0, 5.0, 15.0}


def test_qdd_matches_r3m2si_reference():
    """Every row of the reference routine R3M2SI: max abs error <= 1e-10 rad/s^2."""
    robots = {}
    errors = []
    for row in reference_rows():
        rob = robots.setdefault(row[0], Robot(row[0]))
        errors.append(np.abs(rob.qdd(row[1:4], row[4:7], row[7:10]) - row[10:13]).max())
    assert max(errors) <= 1e-10


@pytest.mark.parametrize("load", [0.0, 7.3, 15.0])
def test_mass_matrix_symmetric_positive_definite(load):
    rob = Robot(load)
    for _ in range(50):
        m = rob.mass_matrix(RNG.uniform(-3, 3, 3))
        assert np.allclose(m, m.T, atol=0, rtol=0)
        assert np.linalg.eigvalsh(m).min() > 0.1


def test_qdd_independent_of_q1():
    rob = Robot(5.0)
    q, qd, u = RNG.uniform(-2, 2, 3), RNG.uniform(-3, 3, 3), RNG.uniform(-7.5, 7.5, 3)
    ref = rob.qdd(q, qd, u)
    for q1 in (-2.9, 0.3, 1.7):
        assert np.allclose(rob.qdd([q1, q[1], q[2]], qd, u), ref, atol=1e-13, rtol=0)


def test_upright_pose_is_an_equilibrium():
    """At q = 0 arms 2 and 3 point straight up: gravity alone gives qdd = 0."""
    assert np.allclose(Robot(15).qdd(np.zeros(3), np.zeros(3), np.zeros(3)), 0, atol=1e-14)


def _simulate(rob: Robot, x0, u_of_t, gravity: bool, t_end: float = 0.5):
    def rhs(t, x):
        q, qd = x[:3], x[3:]
        u = u_of_t(t)
        qdd = rob.qdd(q, qd, u)
        if not gravity:
            qdd = qdd - np.linalg.solve(rob.mass_matrix(q), rob.gravity(q))
        return np.concatenate([qd, qdd])

    return solve_ivp(rhs, (0, t_end), x0, rtol=1e-11, atol=1e-12, dense_output=True)


def test_kinetic_energy_conserved_without_gravity_and_controls():
    rob = Robot(3.0)
    x0 = np.array([0.1, -0.7, 0.9, 1.5, -1.0, 2.5])
    sol = _simulate(rob, x0, lambda t: np.zeros(3), gravity=False)
    energies = [rob.kinetic_energy(x[:3], x[3:]) for x in sol.y.T]
    assert np.ptp(energies) < 1e-8 * energies[0]


def test_power_balance():
    """d/dt (T + V) = qd^T D u along a simulated motion with a time-varying control."""
    rob = Robot(10.0)
    d = np.diag(model.drive_matrix())
    u_of_t = lambda t: 7.5 * np.array([np.sin(9 * t), np.cos(5 * t), -np.sin(13 * t + 0.3)])
    x0 = np.array([0.0, -1.5, 0.2, 0.0, 0.5, -0.3])
    sol = _simulate(rob, x0, u_of_t, gravity=True)
    t = np.linspace(0, 0.5, 11)
    energy = [rob.kinetic_energy(x[:3], x[3:]) + rob.potential_energy(x[:3]) for x in sol.sol(t).T]
    work = solve_ivp(lambda s, w: [sol.sol(s)[3:] @ (d * u_of_t(s))], (0, 0.5), [0.0], t_eval=t, rtol=1e-11, atol=1e-12)
    assert np.allclose(np.array(energy) - energy[0], work.y[0], atol=1e-7)


def test_gravity_is_gradient_of_potential():
    rob = Robot(15.0)
    q = np.array([0.3, -1.2, 0.8])
    eps = 1e-6
    grad = [(rob.potential_energy(q + eps * e) - rob.potential_energy(q - eps * e)) / (2 * eps) for e in np.eye(3)]
    assert np.allclose(-np.array(grad), rob.gravity(q), atol=1e-6)


def test_mass_matrix_m11_has_structure_of_eq2():
    """The paper's eq. 2 fits M11 exactly; report its identifiable combinations (body-data.md)."""
    fit = fit_eq2_coefficients(Robot(0.0), RNG.uniform(-3, 3, (40, 3)))
    assert fit.residual < 1e-12
    assert fit.combinations["c1 - c4"] == pytest.approx(7.6704812, abs=5e-7)
    assert fit.combinations["c2"] == pytest.approx(12.1806, abs=5e-7)
    assert fit.combinations["c3 - c5"] == pytest.approx(19.5394125, abs=5e-7)
    assert fit.combinations["c4 + c5 + c6"] == pytest.approx(18.2412712, abs=5e-7)


def test_casadi_right_hand_side_matches_numpy():
    rob = Robot(2.0)
    f = rob.ode("power")
    x = np.array([0.2, -1.0, 0.5, 1.0, -0.5, 2.0, 0.0])
    u = np.array([1.0, -2.0, 3.0])
    xdot = np.array(f(x, u)).ravel()
    assert np.allclose(xdot[:3], x[3:6])
    assert np.allclose(xdot[3:6], rob.qdd(x[:3], x[3:6], u), atol=1e-13)
    assert xdot[6] == pytest.approx(np.sum((x[3:6] * u) ** 2))
    q = ca.SX.sym("q", 3)
    assert ca.jacobian(rob.qdd_expr(q, ca.DM.zeros(3), ca.DM.zeros(3)), q).shape == (3, 3)


def test_tip_at_upright_pose():
    """At q = 0 the load point is straight above joint 2 at height L2 + 0.98 m."""
    assert np.allclose(Robot().tip_position(np.zeros(3)), [0, 0, 1.48])


@pytest.mark.parametrize("load", [-0.1, 15.01, float("nan")])
def test_load_out_of_range(load):
    with pytest.raises(ValueError, match="outside the model's range"):
        Robot(load)


@pytest.mark.parametrize("bad", [[1.0, 2.0], np.zeros((3, 1)), [0, 0, np.inf]])
def test_wrong_shapes_are_rejected(bad):
    with pytest.raises(ValueError, match="q"):
        Robot().qdd(bad, np.zeros(3), np.zeros(3))


def test_unknown_objective():
    with pytest.raises(ValueError, match="unknown objective"):
        Robot().ode("speed")
