"""Detection, sizing and location metrics, with bootstrap intervals over simulations.

Every function takes plain arrays: ``cracked`` (bool), ``depth`` (a/h), ``score`` (higher =
more likely cracked), ``prob`` (calibrated probability), thresholds already chosen on validation
data. Depth figures are in percent of the thickness (a/h × 100), as the issue states them.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import expit
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import f1_score, roc_auc_score

METRIC_KEYS = ("presence_auc", "presence_auc_depth_ge_5pct", "presence_auc_depth_ge_10pct",
               "presence_f1_depth_ge_10pct", "pod_a90_95_pct", "depth_mae_pct",
               "location_top1_depth_ge_20pct", "ece", "depth_interval_coverage_90")


def alarm_threshold(scores_healthy: np.ndarray, false_alarm: float = 0.01) -> float:
    """The score above which a method alarms: the (1 − false_alarm) quantile of healthy (validation) scores."""
    return float(np.quantile(scores_healthy, 1.0 - false_alarm))


def auc_subset(cracked, depth, score, min_depth=0.0):
    """ROC-AUC of healthy samples against cracked samples at least ``min_depth`` deep."""
    keep = ~cracked | (depth >= min_depth)
    y = cracked[keep]
    if y.all() or not y.any():
        return None
    return float(roc_auc_score(y, score[keep]))


def expected_calibration_error(prob, cracked, bins: int = 15):
    """ECE of a probability of presence: Σ_b (n_b/n)·|mean(prob) − mean(label)| over equal-width bins."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(prob, edges[1:-1]), 0, bins - 1)
    total = 0.0
    for b in range(bins):
        m = which == b
        if m.any():
            total += m.mean() * abs(prob[m].mean() - cracked[m].mean())
    return float(total)


def pod_curve(depth_cracked, hit, grid=None):
    """Hit/miss POD(a) = logistic(b0 + b1 ln a) (MIL-HDBK-1823A); returns (grid, pod, a90) or None."""
    if hit.all() or not hit.any() or hit.size < 10:
        return None
    x = np.log(depth_cracked)[:, None]
    model = LogisticRegression(C=1e6).fit(x, hit)
    b0, b1 = float(model.intercept_[0]), float(model.coef_[0, 0])
    grid = np.geomspace(0.01, 0.6, 200) if grid is None else grid
    pod = expit(b0 + b1 * np.log(grid))  # the logistic without exp's overflow warning for a steep fit (plots only)
    # ln a90 = (ln 9 − b0)/b1; a flat fit (b1 → 0⁺) puts a90 beyond any float: report +inf then.
    log_a90 = (math.log(9.0) - b0) / b1 if b1 > 0 else math.inf
    a90 = math.exp(log_a90) if log_a90 < 700.0 else math.inf
    return grid, pod, a90


def a90_95(depth_cracked, hit, rng, resamples: int = 200):
    """a90/95: the 95% upper bound of a90, bootstrapping cracked simulations (percent a/h).

    ``resamples = 0``: the a90 point estimate instead (used inside outer bootstraps)."""
    fit = pod_curve(depth_cracked, hit)
    if fit is None:
        return None
    if resamples == 0:
        return 100.0 * fit[2] if math.isfinite(fit[2]) else None
    values = []
    for _ in range(resamples):
        i = rng.integers(0, hit.size, hit.size)
        f = pod_curve(depth_cracked[i], hit[i])
        values.append(math.inf if f is None else f[2])
    # The 95th-percentile order statistic: fits without a finite a90 count as +inf, which an
    # interpolating quantile would turn into inf − inf.
    upper = float(np.sort(values)[min(len(values), math.ceil(0.95 * len(values))) - 1])
    return 100.0 * upper if math.isfinite(upper) else None


def metric_set(cracked, depth, score, decision, prob=None, depth_pred=None, interval=None,
               location_pred=None, web=None, rng=None, pod_resamples: int = 200) -> dict:
    """All METRIC_KEYS (None where the method has no such output).

    ``decision``: bool detections at the method's 1%-false-alarm threshold (set on validation).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    ge10 = ~cracked | (depth >= 0.10)
    out = {
        "presence_auc": auc_subset(cracked, depth, score),
        "presence_auc_depth_ge_5pct": auc_subset(cracked, depth, score, 0.05),
        "presence_auc_depth_ge_10pct": auc_subset(cracked, depth, score, 0.10),
        "presence_f1_depth_ge_10pct": float(f1_score(cracked[ge10], decision[ge10])) if ge10.any() else None,
        "pod_a90_95_pct": a90_95(depth[cracked], decision[cracked], rng, pod_resamples),
        "depth_mae_pct": None, "location_top1_depth_ge_20pct": None, "ece": None,
        "depth_interval_coverage_90": None,
    }
    if depth_pred is not None and cracked.any():
        out["depth_mae_pct"] = float(100.0 * np.mean(np.abs(depth_pred[cracked] - depth[cracked])))
    if interval is not None and cracked.any():
        lo, hi = interval
        d = depth[cracked]
        out["depth_interval_coverage_90"] = float(np.mean((d >= lo[cracked]) & (d <= hi[cracked])))
    if location_pred is not None:
        deep = cracked & (depth >= 0.20)
        if deep.any():
            out["location_top1_depth_ge_20pct"] = float(np.mean(location_pred[deep] == web[deep]))
    if prob is not None:
        out["ece"] = expected_calibration_error(prob, cracked.astype(float))
    return out


def with_intervals(compute, n: int, rng, resamples: int = 200) -> dict:
    """``compute(rows)`` → metric dict, plus ``ci95`` from bootstrapping simulations (percentiles)."""
    point = compute(np.arange(n), pod_resamples=resamples)
    draws = {k: [] for k in METRIC_KEYS}
    for _ in range(resamples):
        m = compute(rng.integers(0, n, n), pod_resamples=0)  # a90's own spread for pod_a90_95_pct
        for k in METRIC_KEYS:
            if m.get(k) is not None:
                draws[k].append(m[k])
    point["ci95"] = {k: ([float(np.quantile(v, 0.025)), float(np.quantile(v, 0.975))] if len(v) >= 10 and point.get(k) is not None else None)
                     for k, v in draws.items()}
    return point
