"""Small numerical helpers: weighted median, fixed sample, row-wise products."""

import numpy as np
import pytest

from conformap._numeric import cross_rows, dot_rows, fixed_sample, weighted_median


def test_weighted_median():
    assert weighted_median(np.array([3.0, 1.0, 2.0])) == 2.0
    assert weighted_median(np.array([3.0, 1.0, 2.0]), np.array([10.0, 1.0, 1.0])) == 3.0
    assert weighted_median(np.array([1.0, np.inf]), np.array([1.0, 3.0])) == np.inf  # inf allowed


def test_fixed_sample_is_reproducible_and_sorted():
    a, b = fixed_sample(1000, 50), fixed_sample(1000, 50)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.diff(a) > 0) and a.min() >= 0 and a.max() < 1000


def test_row_products_match_numpy():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    np.testing.assert_allclose(cross_rows(a, b), np.cross(a, b), atol=1e-14)
    np.testing.assert_allclose(dot_rows(a, b), np.einsum("ij,ij->i", a, b), atol=1e-14)
    assert cross_rows(a, b).shape == (7, 3) and dot_rows(a, b).shape == (7,)
    with pytest.raises(ValueError):
        cross_rows(a, b[:3])
