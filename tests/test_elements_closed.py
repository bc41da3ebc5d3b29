"""Elastic elements against their formulas written out (kills the mutants of model/elements.py that the
solve tests do not reach: docs/testing.md)."""

import numpy as np
import pytest

from springocp.model.elements import BasisSeriesSpring, LinearParallelSpring
from springocp.model.springs import make_spring_basis


@pytest.mark.parametrize("stiffness, rest", [(3.0, 0.0), (2.5, -0.4), (0.0, 1.0)])
def test_linear_parallel_spring_is_minus_k_times_the_offset(stiffness, rest):
    q = np.linspace(-2.0, 2.0, 9)
    np.testing.assert_allclose(LinearParallelSpring(stiffness, rest).torque(q), -stiffness * (q - rest))
    assert LinearParallelSpring(4.0).torque(1.5) == pytest.approx(-6.0)  # rest defaults to 0


@pytest.mark.parametrize("kind, size", [("hermite", {"intervals": 4}), ("polynomial", {"order": 3}),
                                        ("nodal", {"intervals": 5})])
def test_basis_series_spring_starts_as_the_linear_spring(kind, size):
    basis = make_spring_basis(kind, -0.2, 0.3, **size)
    el = BasisSeriesSpring(basis, stiffness_guess=7.0, stiffness_min=1.0, stiffness_max=20.0)
    p = el.initial_parameters()
    assert p.shape == (basis.n_params,)
    phi = np.linspace(-0.2, 0.3, 13)
    np.testing.assert_allclose(basis.evaluate(phi) @ p, 7.0 * phi, atol=1e-10)
    np.testing.assert_allclose(basis.evaluate(phi, 1) @ p, 7.0, atol=1e-8)
