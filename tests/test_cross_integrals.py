"""Tests of r3lib.studies.cross_integrals (the hypotheses for the paper's Table 3 cross integrals)."""
import numpy as np
import pytest

from r3lib.studies import cross_integrals as ci
from r3lib.studies import table3 as ob


def bang_bang(tf: float = 0.45, n: int = 201) -> ob.Motion:
    """All three controls on +-7.5 V, one switch at tf/2 (repeated time), qd a triangle."""
    t = np.concatenate([np.linspace(0.0, tf / 2, n), np.linspace(tf / 2, tf, n)])
    u = np.where(np.arange(2 * n)[:, None] < n, 7.5, -7.5) * np.ones((1, 3))
    qd = np.minimum(t, tf - t)[:, None] * np.array([1.0, 2.0, 3.0])
    x = np.column_stack([np.zeros((2 * n, 3)), qd])
    power = float(np.trapezoid(np.sum((qd * u) ** 2, axis=1), t))
    return ob.Motion("test", ob.row_problem(ob.ROWS[1]), "hybrid", tf,
                     {"energy": 168.75 * tf, "power": power}, t, x, u)


def test_required_umax_inverts_the_bang_bang_identity():
    assert ci.required_umax(168.75 * 0.45, 0.45) == pytest.approx(7.5, rel=1e-15)
    with pytest.raises(ValueError, match="positive"):
        ci.required_umax(-1.0, 0.45)


def test_quadratures_of_a_bang_bang_motion():
    m = bang_bang()
    assert ci.trapezoid_integrals(m, 15)["energy"] == pytest.approx(168.75 * m.tf, rel=1e-14)  # constant integrand
    end = ci.integrals_without_end(m, 1e-3)
    assert end["energy"] == pytest.approx(168.75 * 1e-3, rel=1e-9)
    assert end["power"] < 1e-6 * m.integrals["power"]  # qd vanishes at tf
    assert ci.largest_control_jump(m) == pytest.approx(15.0)
    with pytest.raises(ValueError):
        ci.integrals_without_end(m, m.tf)
    with pytest.raises(ValueError):
        ci.trapezoid_integrals(m, 1)


def test_chopped_single_precision_falls_short_and_nearest_does_not_bias():
    m = bang_bang()
    exact = ci.trapezoid_integrals(m, 1001)
    chopped = ci.accumulated_integrals(m, 1000, chop=True)
    nearest = ci.accumulated_integrals(m, 1000, chop=False)
    for key in ci.KEYS:
        assert chopped[key] < nearest[key]
        assert -1e-4 < chopped[key] / exact[key] - 1 < -1e-6  # chopping loses about half an ulp per step
        assert abs(nearest[key] / exact[key] - 1) < 2e-5
    with pytest.raises(ValueError):
        ci.accumulated_integrals(m, 0, chop=True)


def test_shortfalls_skip_the_objective_of_the_row():
    m = bang_bang()
    rows = ci.shortfalls({"a": m}, {"a": (m.tf, m.integrals["energy"] * (1 - 2e-5), m.integrals["power"])}, ["a"],
                         steps=(100,))
    assert [r["key"] for r in rows] == ["energy", "power"]  # both are cross integrals of a minimum-time row
    assert rows[0]["paper"] == pytest.approx(-2e-5) and rows[1]["paper"] == pytest.approx(0.0, abs=1e-15)
    assert rows[0]["trapezoid"] == pytest.approx(0.0, abs=1e-14)
