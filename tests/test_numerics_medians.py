"""The one-selection medians of meshsmooth.numerics.medians against np.median."""

from __future__ import annotations

import numpy as np
import pytest

from meshsmooth.numerics.medians import median, median_of_decreasing


@pytest.mark.parametrize("n", [1, 2, 3, 10, 11, 4096, 4097])
def test_median_is_numpys_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for x in (rng.standard_normal(n), rng.integers(-3, 4, n).astype(float),  # many ties
              np.exp(rng.standard_normal(n) * 30)):                           # wide range
        before = x.copy()
        assert median(x) == np.median(x)
        np.testing.assert_array_equal(x, before)        # the copy was partitioned
        y = x.copy()
        assert median(y, overwrite=True) == np.median(x)
        np.testing.assert_array_equal(np.sort(y), np.sort(x))   # a permutation of x


def test_median_of_an_even_count_is_the_mean_of_the_two_middle_values():
    assert median(np.array([10.0, -1.0, 2.0, 7.0])) == 4.5
    assert median(np.array([3.0, 3.0, 1.0, 5.0])) == 3.0


@pytest.mark.parametrize("n", [1, 2, 7, 8, 1000, 1001])
def test_median_of_decreasing_is_numpys_median_of_the_values(n):
    rng = np.random.default_rng(10 + n)
    k = rng.integers(1, 12, n)
    for f in (lambda d: 1.0 + 1.0 / d, lambda d: -np.sqrt(d)):
        assert median_of_decreasing(k, f) == np.median(f(k))


def test_median_of_decreasing_of_equal_values_and_of_a_gap():
    f = lambda d: 1.0 + 1.0 / d
    assert median_of_decreasing(np.array([6, 6, 6]), f) == 1.0 + 1.0 / 6
    # sorted f: 1+1/9, 1+1/3 -> their mean (the middle of an even count across a gap)
    assert median_of_decreasing(np.array([3, 9]), f) == ((1.0 + 1.0 / 9) + (1.0 + 1.0 / 3)) / 2


@pytest.mark.parametrize("fn", [median, lambda x: median_of_decreasing(x, np.negative)])
def test_the_median_of_nothing_is_refused(fn):
    with pytest.raises(ValueError, match="non-empty 1-d array, got shape \\(0,\\)"):
        fn(np.array([], dtype=int))
