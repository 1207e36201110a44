"""Depth recalibrated per predicted web on validation: does it lower the depth error? (issue 7:
depth MAE ≤ 2.5 points; a study, nothing shipped uses it.)

The shipped network sizes the end webs' deep cracks too shallow on average (web 5, a/h ≥ 20%: bias
−4.5 points on the 30 dB set). If that were a systematic shrinkage, a monotone map per predicted
web from the network's median depth to the true depth, fitted on the validation split, would
remove it. This fits three such maps to a run's validation cracks, grouped by the web the network
places them at (a map per web; a web with fewer than 30 cracks keeps the identity):

- ``linear``: a + b·q by least absolute deviations (the conditional median, what minimises an MAE);
- ``hinge``: the same with hinges at q = 0.2 and 0.35 (a piecewise-linear map);
- ``isotonic``: scikit-learn's isotonic regression (least squares, monotone);

and prints the depth MAE, per a/h band and per web (a/h ≥ 20%), without and with each map, on the
validation split *out of fold* (its cracks split at random in two halves, each mapped by the maps
fitted on the other half) and, with a test file, on that file (maps fitted on the whole split).
Every map maps the three quantiles; the 90% interval's margin is recomputed on the mapped
out-of-fold validation quantiles.

    python benchmarks/depth_calibration.py RUN_DIR/model.pt [TEST.h5]

For a run trained with a head per web (`depth_per_web = true`), it also prints the network's sets
weighted by its location probabilities and, as an oracle, the true web's set.

Result (docs/classifier.md, "Depth: a line per web, a head per web"): no map lowers the MAE on
validation.
"""

import argparse
import sys
from pathlib import Path

import learn  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from sklearn.isotonic import IsotonicRegression
from sklearn.linear_model import QuantileRegressor

from learn.calibration import conformal_margin, depth_estimates
from learn.train import predict

sys.path.insert(0, str(Path(__file__).parent))
from model_metrics import run_inputs  # noqa: E402  (a sibling study script: one run's inputs)

BANDS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.30, 0.40, 0.50)
KINDS = ("linear", "hinge", "isotonic")
MIN_WEB_SAMPLES = 30


def basis(q: np.ndarray, kind: str) -> np.ndarray:
    q = np.asarray(q, np.float64)
    if kind == "linear":
        return q[:, None]
    return np.stack([q, np.maximum(q - 0.2, 0.0), np.maximum(q - 0.35, 0.0)], 1)


def fit_maps(median, web, depth, webs, kind) -> dict:
    maps = {}
    for w in range(webs):
        m = web == w
        if m.sum() < MIN_WEB_SAMPLES:
            continue
        if kind == "isotonic":
            maps[w] = IsotonicRegression(out_of_bounds="clip").fit(median[m], depth[m])
        else:
            maps[w] = QuantileRegressor(quantile=0.5, alpha=0.0, solver="highs").fit(basis(median[m], kind), depth[m])
    return maps


def apply_maps(maps, q, web, kind) -> np.ndarray:
    out = q.astype(np.float64)
    for w, f in maps.items():
        m = web == w
        for j in range(q.shape[1]):
            out[m, j] = f.predict(q[m, j]) if kind == "isotonic" else f.predict(basis(q[m, j], kind))
    return np.sort(out, axis=1)  # a map that is not monotone could cross the quantiles


def show(name, q, margin, depth, web_true, elements):
    median, low, high = depth_estimates(q, margin)
    err = 100.0 * (median - depth)
    bands = [np.abs(err[(depth >= a) & (depth < b)]).mean() for a, b in zip(BANDS[:-1], BANDS[1:])]
    webs = [np.abs(err[(web_true == i) & (depth >= 0.2)]).mean() for i in range(len(elements))]
    print(f"  {name:30s} MAE {np.abs(err).mean():.2f} (bias {err.mean():+.2f}), coverage "
          f"{100 * np.mean((depth >= low) & (depth <= high)):.1f}% | bands " + " ".join(f"{b:.2f}" for b in bands)
          + " | webs " + " ".join(f"{v:.2f}" for v in webs), flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", help="RUN_DIR/model.pt")
    ap.add_argument("data", nargs="?", help="a held-out file to score (default: the validation split only)")
    args = ap.parse_args()
    r = run_inputs(args.model, args.data)
    train, va, elements = r["train"], r["va"], r["train"].web_elements
    webs = len(elements)
    pv = predict(r["model"], r["xv"], r["rv"])
    c = train.cracked[va]
    qv, wv, yv = pv["depth"][c], pv["location"][c].argmax(1), train.depth[va][c]
    true_v = np.maximum(train.web[va][c], 0)
    print(f"a/h bands {', '.join(f'{100 * a:.0f}–{100 * b:.0f}' for a, b in zip(BANDS[:-1], BANDS[1:]))}%; "
          f"webs {', '.join(map(str, elements))} (a/h ≥ 20%)")
    print(f"{args.model}: validation split, {int(c.sum())} cracked simulations")
    raw_margin = conformal_margin(qv[:, 0], qv[:, 2], yv)
    show("raw", qv, raw_margin, yv, true_v, elements)
    err = 100.0 * (np.maximum(qv[:, 1], 0.0) - yv)
    print("  error percentiles 5/25/50/75/95 (points), a/h ≥ 20%, and the share beyond 10 points:")
    for i, e in enumerate(elements):
        m = (true_v == i) & (yv >= 0.2)
        print(f"    web {e:2d}: " + " / ".join(f"{v:+.1f}" for v in np.percentile(err[m], [5, 25, 50, 75, 95]))
              + f", {100 * np.mean(np.abs(err[m]) > 10):.0f}%")
    if "depth_per_web" in pv:  # a run with a head per web (depth_per_web): its sets read two other ways
        from scipy.special import softmax

        sets = pv["depth_per_web"][c]
        blend = np.einsum("nw,nwq->nq", softmax(pv["location"][c], axis=1), sets)
        show("sets weighted by location", blend, conformal_margin(blend[:, 0], blend[:, 2], yv), yv, true_v, elements)
        oracle = sets[np.arange(yv.size), true_v]
        show("true web's set (an oracle)", oracle, conformal_margin(oracle[:, 0], oracle[:, 2], yv), yv, true_v,
             elements)
    half = np.random.default_rng(0).permutation(yv.size) % 2 == 0
    margins = {}
    for kind in KINDS:
        mapped = np.empty(qv.shape)
        for fit_on in (half, ~half):
            maps = fit_maps(qv[fit_on, 1], wv[fit_on], yv[fit_on], webs, kind)
            mapped[~fit_on] = apply_maps(maps, qv[~fit_on], wv[~fit_on], kind)
        margins[kind] = conformal_margin(mapped[:, 0], mapped[:, 2], yv)
        show(f"{kind}, out of fold", mapped, margins[kind], yv, true_v, elements)
    if args.data:
        test, rows = r["test"], r["rows"]
        pt = predict(r["model"], r["xt"], r["rt"])
        ct = test.cracked[rows]
        qt, wt, yt = pt["depth"][ct], pt["location"][ct].argmax(1), test.depth[rows][ct]
        true_t = np.maximum(test.web[rows][ct], 0)
        print(f"{args.data}: {int(ct.sum())} cracked simulations")
        show("raw", qt, raw_margin, yt, true_t, elements)
        for kind in KINDS:
            show(kind, apply_maps(fit_maps(qv[:, 1], wv, yv, webs, kind), qt, wt, kind), margins[kind], yt, true_t,
                 elements)


if __name__ == "__main__":
    main()
