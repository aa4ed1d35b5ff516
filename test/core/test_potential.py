"""The sigma-norm and the potential of Section VI."""
import math

import numpy as np
from platoon_ros.core.potential import (equilibrium_gap, potential, potential_constant_for_gap,
                                        potential_derivative, potential_gradient, sigma_norm)
import pytest


def test_sigma_norm_values():
    assert sigma_norm(0.0, 1.0) == 0.0
    assert sigma_norm(math.sqrt(3.0), 1.0) == pytest.approx(1.0)
    assert sigma_norm(math.sqrt(3.0), 0.5) == pytest.approx(2.0)
    assert sigma_norm(-2.0, 1.0) == sigma_norm(2.0, 1.0)


def test_potential_values_and_minimum():
    assert potential(1.0, 100.0) == pytest.approx(100.0)
    assert potential(10.0, 100.0) == pytest.approx(math.log(100.0) + 1.0)
    s = np.linspace(1.0, 30.0, 2901)
    assert s[np.argmin(potential(s, 100.0))] == pytest.approx(10.0)
    assert potential_derivative(10.0, 100.0) == pytest.approx(0.0)


@pytest.mark.parametrize('z', [0.5, 2.0, 5.0, 10.954, 20.0, 80.0])
@pytest.mark.parametrize('sigma,c', [(1.0, 100.0), (0.5, 30.0)])
def test_gradient_matches_finite_differences(z, sigma, c):
    """grad_{y_k} V with z = y_{k-1} - y_k: moving y_k by +h changes z by -h."""
    h = 1e-6
    y_prev, y = z + 3.0, 3.0
    v_plus = potential(sigma_norm(y_prev - (y + h), sigma), c)
    v_minus = potential(sigma_norm(y_prev - (y - h), sigma), c)
    assert potential_gradient(z, sigma, c) == pytest.approx((v_plus - v_minus) / (2 * h), rel=1e-6,
                                                            abs=1e-7)


def test_gradient_sign_pulls_toward_the_minimum():
    # The law subtracts the gradient: a gap above the minimum must make the follower accelerate.
    assert -potential_gradient(15.0, 1.0, 100.0) > 0.0
    assert -potential_gradient(5.0, 1.0, 100.0) < 0.0
    assert potential_gradient(math.sqrt(120.0), 1.0, 100.0) == pytest.approx(0.0, abs=1e-12)


def test_equilibrium_gap_and_inverse():
    assert equilibrium_gap(100.0, 1.0) == pytest.approx(math.sqrt(120.0))
    assert equilibrium_gap(100.0, 1.0) == pytest.approx(10.954, abs=5e-4)
    for gap, sigma in [(10.954, 1.0), (5.0, 0.3), (25.0, 2.0)]:
        assert equilibrium_gap(potential_constant_for_gap(gap, sigma), sigma) == pytest.approx(gap)
    with pytest.raises(ValueError, match='gap_m'):
        potential_constant_for_gap(0.0, 1.0)
