"""Tests of the eq. 2 helpers of r3lib.model.derivation and r3lib.model.robot (exact combinations, remainder, the check of chapter 1)."""
import numpy as np
import pytest
import sympy as sp

from r3lib import model
from r3lib.model import derivation


def test_exact_combinations_rebuild_m11_and_a_wrong_structure_leaves_a_remainder():
    m11 = derivation.mass_matrix_symbolic()[0, 0].subs(derivation.symbols().load, 0)
    assert derivation.eq2_remainder(m11) == 0
    q1, q2 = derivation.symbols().q[0], derivation.symbols().q[1]
    # a term eq. 2 does not have (it depends on q1) is left over
    assert derivation.eq2_remainder(m11 + sp.cos(q1)) != 0
    exact = derivation.eq2_exact(m11)
    assert set(exact) == {"c1 - c4", "c2", "c3 - c5", "c4 + c5 + c6"}
    # c4 + c5 + c6 = M11 at q = 0
    assert float(exact["c4 + c5 + c6"]) == pytest.approx(model.Robot(0.0).mass_matrix(np.zeros(3))[0, 0], rel=1e-14)
    assert float(derivation.eq2_exact(m11 + 3 * sp.cos(2 * q2))["c3 - c5"]) == pytest.approx(float(exact["c3 - c5"]) - 6)


@pytest.mark.parametrize("load", [0.0, 15.0])
def test_eq2_check_fit_equals_exact(load):
    poses = np.random.default_rng(0).uniform(-2, 2, (30, 3))
    check = model.eq2_check(load, poses)
    assert check.remainder == 0
    assert check.largest_gap < 1e-10
    assert check.fit.residual < 1e-10
    # the load moves c2 (the load sits on arm 3), not c4 + c5 + c6
    assert check.exact["c4 + c5 + c6"] == pytest.approx(model.eq2_check(5.0, poses).exact["c4 + c5 + c6"])
