"""Detection metrics (learn/metrics.py) against closed forms."""

import math

import numpy as np
import pytest

from learn.metrics import a90_95, expected_calibration_error, pod_curve


def test_pod_curve_recovers_a_known_logistic_pod_and_its_a90():
    # Hits drawn from POD(a) = logistic(b0 + b1 ln a): a90 = exp((ln 9 − b0)/b1) (MIL-HDBK-1823A).
    rng = np.random.default_rng(0)
    b0, b1 = 6.0, 3.0
    depth = rng.uniform(0.02, 0.5, 20000)
    hit = rng.random(depth.size) < 1 / (1 + np.exp(-(b0 + b1 * np.log(depth))))
    _, _, a90 = pod_curve(depth, hit)
    assert a90 == pytest.approx(math.exp((math.log(9.0) - b0) / b1), rel=0.03)
    upper = a90_95(depth, hit, np.random.default_rng(1), resamples=50)
    assert 100 * a90 < upper < 100 * a90 * 1.05  # the 95% bound sits just above the estimate


def test_pod_curve_of_a_flat_detector_is_infinite_not_an_overflow():
    rng = np.random.default_rng(2)
    depth = rng.uniform(0.02, 0.5, 60)
    hit = rng.random(60) < 0.3  # detection independent of depth: b1 ≈ 0
    _, _, a90 = pod_curve(depth, hit)
    assert a90 > 1.0  # beyond any crack (or +inf)
    value = a90_95(depth, hit, np.random.default_rng(3), resamples=30)
    assert value is None or value > 100.0


def test_ece_of_a_calibrated_and_of_a_constant_forecast():
    rng = np.random.default_rng(4)
    prob = rng.random(200000)
    label = (rng.random(prob.size) < prob).astype(float)
    assert expected_calibration_error(prob, label) < 0.01
    assert expected_calibration_error(np.full(1000, 0.9), np.r_[np.ones(500), np.zeros(500)]) == pytest.approx(0.4)
