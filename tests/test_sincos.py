"""mubot.numerics.sincos, the sin and cos both kernels use (the C lane kernel's vector version
computes the same operations: tests/test_lanes.py checks the two agree to the bit), against
the C library's correctly rounded sin and cos."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mubot.numerics import SINCOS_MAX, sincos


@nb.njit(cache=False)
def _both(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = sincos(x[i])


def _ulps(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    return np.abs(got - want) / np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))


def test_within_one_ulp_of_the_c_library_over_the_range_the_body_turns_through():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-4.0, 4.0, 20000), rng.uniform(-1e3, 1e3, 20000), rng.uniform(-SINCOS_MAX, SINCOS_MAX, 20000),
                        # next to multiples of π/2, where the reduction cancels: fdlibm's second iteration
                        np.arange(-4000, 4000) * (np.pi / 2) + rng.uniform(-1e-7, 1e-7, 8000),
                        [0.0, -0.0, 1e-300, 5e-324, np.pi / 4, -np.pi / 4, 3 * np.pi / 4]])
    s, c = np.empty_like(x), np.empty_like(x)
    _both(x, s, c)
    # glibc's sin and cos are correctly rounded to within half an ulp here; ours within one of them
    assert _ulps(s, np.sin(x)).max() <= 1.0 and _ulps(c, np.cos(x)).max() <= 1.0
    assert np.mean(s == np.sin(x)) > 0.8 and np.mean(c == np.cos(x)) > 0.8  # most are exactly the rounded value
    assert s[-7] == 0.0 and math.copysign(1.0, s[-6]) == -1.0 and c[-7] == 1.0  # sin(±0) = ±0, cos 0 = 1


def test_past_its_range_and_for_inf_and_nan_it_is_the_c_librarys():
    x = np.array([SINCOS_MAX * 1.5, -1e300, np.inf, -np.inf, np.nan])
    s, c = np.empty_like(x), np.empty_like(x)
    _both(x, s, c)
    np.testing.assert_array_equal(s[:2], np.sin(x[:2]))
    np.testing.assert_array_equal(c[:2], np.cos(x[:2]))
    assert np.all(np.isnan(s[2:])) and np.all(np.isnan(c[2:]))
