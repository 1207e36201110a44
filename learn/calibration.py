"""Post-hoc calibration of a trained network's outputs, fitted on the validation split only.

- presence: a temperature T for sigmoid(logit / T) (Guo et al. 2017, "On calibration of modern
  neural networks");
- the 90% depth interval: the split-conformal margin that widens [q05, q95] (conformalized
  quantile regression, Romano et al. 2019).

(A line per predicted web mapping the depth quantiles, fitted on validation, was tried and does
not lower the depth error: docs/classifier.md, "Depth: a line per web, a head per web";
benchmarks/depth_calibration.py.)
"""

from __future__ import annotations

import math

import numpy as np


def fit_temperature(logits: np.ndarray, labels: np.ndarray) -> float:
    """The T minimising the validation NLL of sigmoid(logit / T) (1-D, bounded search)."""
    from scipy.optimize import minimize_scalar

    z, y = logits.astype(np.float64), labels.astype(np.float64)

    def nll(log_t):
        s = z / math.exp(log_t)
        return float(np.mean(np.logaddexp(0.0, s) - y * s))

    return float(math.exp(minimize_scalar(nll, bounds=(-3.0, 3.0), method="bounded").x))


def conformal_margin(q_low: np.ndarray, q_high: np.ndarray, y: np.ndarray, coverage: float = 0.9) -> float:
    """CQR margin: the ⌈(n+1)·coverage⌉-th smallest max(q_low − y, y − q_high)."""
    scores = np.sort(np.maximum(q_low - y, y - q_high))
    n = scores.size
    if n == 0:
        return 0.0
    k = min(n, math.ceil((n + 1) * coverage)) - 1
    return float(scores[k])


def depth_estimates(quantiles: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What a model reports for depth: the median a/h and the 90% interval (low, high) from the
    network's quantiles (n, 3): the conformal margin either side, and nothing below zero."""
    return np.maximum(quantiles[:, 1], 0.0), np.maximum(quantiles[:, 0] - margin, 0.0), quantiles[:, 2] + margin
