"""Post-hoc calibration (learn/calibration.py) against closed forms."""

import numpy as np
import pytest

from learn.calibration import conformal_margin, depth_estimates, fit_temperature


def test_temperature_and_conformal_margin_against_closed_forms():
    rng = np.random.default_rng(0)
    z = rng.standard_normal(20000) * 3.0
    y = (rng.uniform(size=z.size) < 1 / (1 + np.exp(-z / 2.0))).astype(float)  # true temperature 2
    assert fit_temperature(z, y) == pytest.approx(2.0, rel=0.05)
    lo, hi, truth = np.zeros(999), np.zeros(999), np.arange(1, 1000) / 1000.0
    # scores = truth: the ⌈(n+1)·0.9⌉-th smallest of 0.001..0.999 is 0.900
    assert conformal_margin(lo, hi, truth, 0.9) == pytest.approx(0.9)


def test_conformal_margin_covers_90_percent_of_fresh_samples_of_the_same_law():
    # Quantiles too narrow for the noise: the margin widens them to 90% coverage of new draws.
    rng = np.random.default_rng(4)

    def draw(n):
        y = rng.uniform(0.02, 0.5, n)
        median = y + rng.normal(0, 0.02, n)
        return np.stack([median - 0.01, median, median + 0.01], 1), y

    q, y = draw(3000)
    margin = conformal_margin(q[:, 0], q[:, 2], y)
    assert margin == pytest.approx(1.645 * 0.02 - 0.01, abs=0.004)  # the normal law's 90% half-width, less 0.01
    q2, y2 = draw(20000)
    _, low, high = depth_estimates(q2, margin)
    assert 0.88 <= np.mean((y2 >= low) & (y2 <= high)) <= 0.92


def test_depth_estimates_clip_below_zero_and_widen_by_the_margin():
    q = np.array([[-0.05, -0.01, 0.02], [0.1, 0.2, 0.3]])
    median, low, high = depth_estimates(q, 0.03)
    np.testing.assert_allclose(median, [0.0, 0.2])
    np.testing.assert_allclose(low, [0.0, 0.07])
    np.testing.assert_allclose(high, [0.05, 0.33])
