"""Evaluation: the model and three baselines on the same held-out simulations, with intervals.

``evaluate(model.pt, TEST.h5, EVAL_DIR)``: when TEST.h5 is the training file, only the run's test
split is scored (``RUN_DIR/split.npz``); any other file is scored whole. The baselines are fitted
on the training split of the model's own training file, their thresholds and the model's set on
its validation split — never on the test data:

- ``threshold``: the crack index R_c (§7) of the channel with the best validation AUC, alarm
  above the 99th percentile of the healthy validation samples (1% false alarms);
- ``gradient_boosting``: scikit-learn histogram gradient boosting on log half-order amplitudes
  and rpm (presence classifier, depth regressor, location classifier);
- ``logistic``: logistic regression on the same standardised inputs (presence, location).

``metrics.json``: ``{"model": M, "baselines": {...}, "comparison": ..., "per_speed_bin": ...}``,
each M with the keys of :data:`learn.metrics.METRIC_KEYS` and ``ci95`` from bootstrapping the
test simulations. ``predictions.csv``: one row per test simulation (its row in the test file, the
labels, and every method's score and the model's full output), so a report can find and plot the
worst failures without re-running anything.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from simulate.atomic import output_folder, written_whole
from simulate.errors import InputError

from .baselines import cached_baselines
from .calibration import depth_estimates
from .data import Normalizer, dataset_hash, load_split, read_features, read_table
from .ensemble import load_predictor
from .metrics import METRIC_KEYS, alarm_threshold, auc_subset, metric_set, pod_curve, with_intervals
from .train import predict

IN_BAND = 40
SPEED_BINS = 6
DEPTH_BANDS = ((0.02, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.5))


def crack_index_features(log_x: np.ndarray) -> np.ndarray:
    """R_c of every channel from log10 spectra (n, c, K): lines 41..K over lines 1..40."""
    a2 = 10.0 ** (2.0 * log_x.astype(np.float64))  # lines outside a sample's band (NaN) add nothing
    return np.sqrt(np.nansum(a2[:, :, IN_BAND:], axis=2) / a2[:, :, :IN_BAND].sum(axis=2))


def _flat(x: np.ndarray, rpm: np.ndarray) -> np.ndarray:
    return np.concatenate([x.reshape(x.shape[0], -1), rpm[:, None]], axis=1)


class Scored:
    """One method's outputs on the test samples."""

    def __init__(self, score, decision, prob=None, depth=None, interval=None, location=None):
        self.score, self.decision, self.prob = score, decision, prob
        self.depth, self.interval, self.location = depth, interval, location

    def metrics(self, t, rng, resamples):
        def compute(rows, pod_resamples=resamples):
            pick = (lambda a: None if a is None else a[rows])
            return metric_set(t["cracked"][rows], t["depth"][rows], self.score[rows], self.decision[rows],
                              pick(self.prob), pick(self.depth),
                              None if self.interval is None else (self.interval[0][rows], self.interval[1][rows]),
                              pick(self.location), t["web"][rows], rng, pod_resamples)
        return with_intervals(compute, t["cracked"].size, rng, resamples)


# Checkpoint keys added after the first checkpoints were written, and what an older one means.
CHECKPOINT_DEFAULTS = {"band_min_lines": 0}


def model_scored(model, ckpt: dict, x_val, rpm_val, healthy_val, x_test, rpm_test) -> Scored:
    """The model's test outputs as every metric reads them (inputs already normalised)."""
    return outputs_scored(predict(model, x_val, rpm_val), predict(model, x_test, rpm_test), healthy_val,
                          ckpt["temperature"], ckpt["depth_interval_margin"])


def outputs_scored(out_val: dict, out_test: dict, healthy_val, temperature: float, margin: float) -> Scored:
    """Network outputs (presence logit, depth quantiles, location scores) as every metric reads them:
    alarm when the presence logit exceeds the 1%-false-alarm level of the healthy validation samples,
    probability with the ``temperature``, depth = the median quantile, the 90% interval widened by
    the split-conformal ``margin`` (learn.calibration.depth_estimates), location = the top-1 web."""
    from scipy.special import expit

    thr = alarm_threshold(out_val["presence"][healthy_val])
    z = out_test["presence"]
    median, low, high = depth_estimates(out_test["depth"], margin)
    return Scored(z, z > thr, expit(z / temperature), median, (low, high), out_test["location"].argmax(1))


def evaluate(model_path: str | Path, data_path: str | Path, out_dir: str | Path, resamples: int = 200,
             progress: bool = True, figures: bool = True, baseline_cache: str | Path | None = None) -> dict:
    """Score the model and the baselines on the held-out simulations of ``data_path``; write
    ``metrics.json`` (and the figures) into ``out_dir``. ``baseline_cache``: a folder that keeps
    the fitted baselines for the next evaluation on the same training simulations (learn.baselines;
    None: fit them every time). Returns the metrics."""
    started = time.perf_counter()
    def say(msg):
        if progress:
            print(f"[{time.perf_counter() - started:5.0f} s] {msg}", file=sys.stderr, flush=True)

    model_path, out_dir = Path(model_path), Path(out_dir)
    predictor = load_predictor(model_path)  # one run, or an ensemble of runs on one split (learn.ensemble)
    ckpt = predictor.ckpt
    train_path = Path(ckpt["dataset_path"])
    split = load_split(model_path, ckpt)
    if not train_path.is_file() or dataset_hash(train_path) != ckpt["dataset_sha256"]:
        raise InputError(f"{train_path}: the model's training data is missing or changed since training "
                         "(the baselines are fitted on it)")
    test_table = read_table(data_path)
    for key, value in (("channels", list(test_table.channels)), ("half_orders", test_table.half_orders),
                       ("web_elements", list(test_table.web_elements)), ("band_max_hz", test_table.band_max_hz),
                       ("band_min_lines", test_table.band_min_lines)):
        if ckpt.get(key, CHECKPOINT_DEFAULTS.get(key)) != value:
            raise InputError(f"--data {data_path}: its {key} ({value}) differ from the model's ({ckpt.get(key)})")
    out_dir = output_folder(out_dir)
    train_table = read_table(train_path)
    pos_of = {row: i for i, row in enumerate(train_table.index)}
    tr = np.array([pos_of[r] for r in split["train"]])
    va = np.array([pos_of[r] for r in split["validation"]])
    # The training file was just hashed; hash the test file only when it is another file.
    same_file = (Path(data_path).resolve() == train_path.resolve()
                 or dataset_hash(data_path) == ckpt["dataset_sha256"])
    if same_file:
        test_pos = np.array([pos_of[r] for r in split["test"]])
        if test_pos.size == 0:
            raise InputError(f"--data {data_path}: the training file's test split is empty (speed split "
                             "without samples above rpm_max_train?)")
    else:
        test_pos = np.arange(len(test_table))
    say(f"evaluate: {test_pos.size} test simulations ({'the run’s test split' if same_file else 'whole file'}); "
        f"baselines on {tr.size} training simulations")
    n_ch = len(test_table.channels)
    # The baselines see the log lines (and rpm): the model's first rows, or, for a model that does
    # not take them (absolute_levels = false) or an ensemble whose members read different inputs,
    # read again and standardised on the training split.
    features_val, features_test = {}, {}
    if predictor.absolute_lines:
        first = predictor.members[0]
        x_train_all = read_features(train_path, train_table.index, **first.inputs)
        x_test = read_features(data_path, test_table.index[test_pos], **first.inputs)
        features_val[first.input_key()], features_test[first.input_key()] = x_train_all[va], x_test
        norm = first.normalizer
        lines_train_all, lines_test = x_train_all[:, :n_ch], x_test[:, :n_ch]
        lines_norm = Normalizer(norm.mean[:n_ch], norm.std[:n_ch], norm.rpm_mean, norm.rpm_std)
    else:
        lines_train_all = read_features(train_path, train_table.index)
        lines_test = read_features(data_path, test_table.index[test_pos])
        lines_norm = Normalizer.fit(lines_train_all, train_table.rpm, rows=tr)
    t = {"cracked": test_table.cracked[test_pos], "depth": test_table.depth[test_pos],
         "web": test_table.web[test_pos], "rpm": test_table.rpm[test_pos], "snr_db": test_table.snr_db[test_pos]}
    if t["cracked"].all() or not t["cracked"].any():
        raise InputError(f"--data {data_path}: the test set needs healthy and cracked simulations")
    methods: dict[str, Scored] = {}

    # The model: calibrated probability, alarm at 1% false alarms on healthy validation samples.
    if len(predictor.members) > 1:
        say(f"  model: an ensemble of {len(predictor.members)} runs")
    out_val = predictor.outputs_from_file(train_path, train_table.index[va], train_table.rpm[va], features_val)
    out_test = predictor.outputs_from_file(data_path, test_table.index[test_pos], t["rpm"], features_test)
    methods["model"] = outputs_scored(out_val, out_test, ~train_table.cracked[va], ckpt["temperature"],
                                      ckpt["depth_interval_margin"])

    # Baseline 1: R_c threshold on the best validation channel.
    rc_train, rc_test = crack_index_features(lines_train_all), crack_index_features(lines_test)
    aucs = [auc_subset(train_table.cracked[va], train_table.depth[va], rc_train[va, c]) or 0.5
            for c in range(rc_train.shape[1])]
    best = int(np.argmax(aucs))
    thr_rc = alarm_threshold(rc_train[va][~train_table.cracked[va], best])
    methods["threshold"] = Scored(rc_test[:, best], rc_test[:, best] > thr_rc)
    say(f"  threshold baseline: R_c of {test_table.channels[best]} (validation AUC {aucs[best]:.3f})")

    # Baselines 2 and 3 on standardised log amplitudes + rpm (the model's own normalisation).
    # The baselines see the log half-order amplitudes and rpm, as the issue defines them (not the
    # model's extra relative-level rows, which would double their fitting time).
    (ltr, rtr_n), (lva, rva), (lte, rte) = (lines_norm.apply(lines, rpm) for lines, rpm in (
        (lines_train_all[tr], train_table.rpm[tr]), (lines_train_all[va], train_table.rpm[va]), (lines_test, t["rpm"])))
    f_tr, f_va, f_te = _flat(ltr, rtr_n), _flat(lva, rva), _flat(lte, rte)
    c_tr = train_table.cracked[tr]
    d_tr, w_tr = train_table.depth[tr], train_table.web[tr]
    fitted = cached_baselines(f_tr, c_tr, d_tr, w_tr, baseline_cache, say)
    gb = fitted.gradient_boosting
    s_va, s_te = gb.predict_proba(f_va)[:, 1], gb.predict_proba(f_te)[:, 1]
    methods["gradient_boosting"] = Scored(s_te, s_te > alarm_threshold(s_va[~train_table.cracked[va]]), s_te,
                                          fitted.gradient_boosting_depth.predict(f_te), None,
                                          fitted.gradient_boosting_location.predict(f_te))
    lr = fitted.logistic
    s_va, s_te = lr.predict_proba(f_va)[:, 1], lr.predict_proba(f_te)[:, 1]
    methods["logistic"] = Scored(s_te, s_te > alarm_threshold(s_va[~train_table.cracked[va]]), s_te,
                                 None, None, fitted.logistic_location.predict(f_te))

    say(f"  bootstrapping {resamples}× over simulations …")
    results = {name: m.metrics(t, np.random.default_rng(1), resamples) for name, m in methods.items()}
    comparison = _paired_difference(methods["model"], methods["gradient_boosting"], t, np.random.default_rng(2), resamples)
    per_speed = _per_speed(methods, t)
    metrics = {"model": results["model"],
               "baselines": {k: results[k] for k in ("threshold", "gradient_boosting", "logistic")},
               "comparison": {"model_minus_gradient_boosting": comparison},
               "per_speed_bin": per_speed,
               "test": {"file": str(data_path), "simulations": int(test_pos.size),
                        "cracked": int(t["cracked"].sum()), "same_file_test_split": same_file,
                        # a90/95 above this is the POD fit extrapolated past every tested crack
                        "deepest_crack": float(t["depth"][t["cracked"]].max())},
               "threshold_channel": test_table.channels[best],
               # which checkpoint these figures are of (`crankcrack report` refuses another one beside them)
               "scored_model": {"file": str(model_path.resolve()), "sha256": file_sha256(model_path)}}
    # metrics.json last, written whole: its presence says the folder holds one evaluation, all of it
    # (an evaluation killed while writing into an older one's folder leaves no metrics.json).
    final = out_dir / "metrics.json"
    final.unlink(missing_ok=True)
    write_predictions(out_dir / "predictions.csv", test_table.index[test_pos], t, test_table.web_elements, methods)
    if figures:
        from .figures import write_figures

        write_figures(out_dir, methods, t, per_speed, test_table.web_elements)
    with written_whole(final) as partial:
        partial.write_text(json.dumps(_finite(metrics), indent=1))
    say(f"evaluate: done in {time.perf_counter() - started:.0f} s → {out_dir / 'metrics.json'}")
    return metrics


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes (a checkpoint: a few MB)."""
    import hashlib

    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


PREDICTION_COLUMNS = ("row", "crack_present", "depth_ratio", "web_element", "rpm_measured", "snr_db",
                      "model_probability", "model_alarm", "model_depth", "model_depth_low", "model_depth_high",
                      "model_web_element", "threshold_score", "gradient_boosting_score", "logistic_score")


def write_predictions(path: Path, rows: np.ndarray, t: dict, web_elements, methods: dict) -> None:
    """predictions.csv: per test simulation, labels and outputs (web as its element number, 0 healthy)."""
    m = methods["model"]
    webs = np.asarray((0,) + tuple(web_elements))
    cols = {"row": rows, "crack_present": t["cracked"].astype(int), "depth_ratio": t["depth"],
            "web_element": webs[t["web"] + 1], "rpm_measured": t["rpm"], "snr_db": t["snr_db"],
            "model_probability": m.prob, "model_alarm": m.decision.astype(int), "model_depth": m.depth,
            "model_depth_low": m.interval[0], "model_depth_high": m.interval[1],
            "model_web_element": webs[m.location + 1], "threshold_score": methods["threshold"].score,
            "gradient_boosting_score": methods["gradient_boosting"].score, "logistic_score": methods["logistic"].score}
    table = np.column_stack([np.asarray(cols[k], np.float64) for k in PREDICTION_COLUMNS])
    fmt = ["%d", "%d", "%.6g", "%d", "%.6g", "%.4g", "%.6g", "%d", "%.6g", "%.6g", "%.6g", "%d", "%.6g", "%.6g", "%.6g"]
    with written_whole(path) as partial:
        np.savetxt(partial, table, fmt=fmt, delimiter=",", header=",".join(PREDICTION_COLUMNS), comments="")


def _paired_difference(a: Scored, b: Scored, t, rng, resamples) -> dict:
    """Model − baseline AUC (depth ≥ 10%) on the same bootstrap resamples of simulations."""
    def diff(rows):
        x = auc_subset(t["cracked"][rows], t["depth"][rows], a.score[rows], 0.10)
        y = auc_subset(t["cracked"][rows], t["depth"][rows], b.score[rows], 0.10)
        return None if x is None or y is None else x - y
    n = t["cracked"].size
    point = diff(np.arange(n))
    draws = [d for d in (diff(rng.integers(0, n, n)) for _ in range(resamples)) if d is not None]
    return {"presence_auc_depth_ge_10pct": point,
            "ci95": [float(np.quantile(draws, 0.025)), float(np.quantile(draws, 0.975))] if draws else None}


def _per_speed(methods, t) -> list[dict]:
    edges = np.linspace(t["rpm"].min(), t["rpm"].max() + 1e-9, SPEED_BINS + 1)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (t["rpm"] >= lo) & (t["rpm"] < hi)
        row = {"rpm": [float(lo), float(hi)], "simulations": int(m.sum())}
        for name, s in methods.items():
            row[name] = auc_subset(t["cracked"][m], t["depth"][m], s.score[m], 0.10) if m.sum() > 10 else None
        rows.append(row)
    return rows


def _finite(obj):
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


__all__ = ["evaluate", "METRIC_KEYS", "pod_curve"]
