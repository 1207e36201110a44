"""Learning curve (issue 7): how the model's test figures move with the number of training simulations.

Trains the default model on seeded subsets of one training split (`TrainConfig.train_samples`;
validation and test splits fixed), scores each on the same test simulations, and fits
1 − AUC ∝ n^−b to say how many simulations the AUC target would need if the trend held.

    python benchmarks/learning_curve.py runs/realistic_6k.h5 --sizes 500,1000,2000,4199 [--test runs/realistic_snr30.h5]
    python benchmarks/learning_curve.py runs/union_intact.h5 --sizes 4375,8750,17497 --validation [--keep DIR]

--test: score on another file (whole) instead of the training file's test split.
--validation: score each run on its validation split (the same simulations for every size) with
model_metrics.py's figures — a90/95, depth MAE, location and the POD of shallow cracks at exactly 1%
false alarms — and fit a90/95 and the depth MAE as power laws of n too. --keep: keep the runs there.

Result (docs/classifier.md, "Shallow cracks: a generalisation gap"; `--validation` on the intact
union 25k file, shipped training config, 12 min): a90/95 32.1 / 26.7 / 23.2%, depth MAE 5.00 /
4.50 / 3.78 points, POD of 5–8% cracks 0.13 / 0.15 / 0.23 at 4,375 / 8,750 / 17,497 training
simulations (the last the shipped model's figures to the digit); the power laws put a90/95 ≤ 8% at
≈ 1.6 million training simulations and MAE ≤ 2.5 at ≈ 144,000.
"""

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import learn  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does; simulate/numerics.py)
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # model_metrics, a sibling study

from learn.data import Normalizer, load_split, read_features, read_table
from learn.metrics import auc_subset
from learn.train import checkpoint_inputs, load_model, load_train_config, predict, train

ROOT = Path(__file__).resolve().parents[1]


def score(model_path, test_file=None):
    model, ckpt = load_model(model_path)
    data = test_file or ckpt["dataset_path"]
    t = read_table(data)
    if test_file is None:
        rows = load_split(model_path, ckpt)["test"]
        pos = np.searchsorted(t.index, rows)
    else:
        pos = np.arange(len(t))
    x, r = Normalizer.from_state(ckpt["normalizer"]).apply(
        read_features(data, t.index[pos], **checkpoint_inputs(ckpt, model_path)), t.rpm[pos])
    out = predict(model, x, r)
    c, d, w = t.cracked[pos], t.depth[pos], t.web[pos]
    deep = c & (d >= 0.2)
    return {"auc10": auc_subset(c, d, out["presence"], 0.10), "auc5": auc_subset(c, d, out["presence"], 0.05),
            "mae": 100 * float(np.mean(np.abs(np.maximum(out["depth"][c, 1], 0) - d[c]))),
            "loc20": float(np.mean(out["location"][deep].argmax(1) == w[deep]))}


def validation_figures(model_path) -> dict:
    """model_metrics.py's figures on a run's validation split (and its shallow-crack POD)."""
    from model_metrics import breakdown, model_scores

    s, t, webs = model_scores(model_path, None, "validation")
    return {**s.metrics(t, np.random.default_rng(1), 50), **breakdown(s, t, webs)}  # as model_metrics.py scores


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("--sizes", default="500,1000,2000,4000")
    ap.add_argument("--test", default=None)
    ap.add_argument("--config", default=str(ROOT / "data" / "configs" / "train_default.toml"))
    ap.add_argument("--validation", action="store_true", help="score on the validation split, with a90/95 and shallow POD")
    ap.add_argument("--keep", metavar="DIR", help="keep the runs in DIR/N instead of a temporary folder")
    args = ap.parse_args()
    if args.validation and args.test:
        ap.error("--validation scores the training file's validation split: no --test with it")
    base = load_train_config(args.config)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            started = time.perf_counter()
            run = Path(args.keep or tmp) / str(n)
            summary = train(args.data, run, dataclasses.replace(base, train_samples=n), progress=False)
            if args.validation:
                rows.append((summary["train"], validation_figures(run / "model.pt"), time.perf_counter() - started))
                m = rows[-1][1]
                pods = " / ".join(f"{r['pod']:.2f}" for r in m["pod_at_test_1pct"])
                bands = " / ".join(f"{100 * r['depth'][0]:g}–{100 * r['depth'][1]:g}" for r in m["pod_at_test_1pct"])
                print(f"n_train {summary['train']:6d}: AUC≥10% {m['presence_auc_depth_ge_10pct']:.4f}  a90/95 "
                      f"{m['pod_a90_95_pct']:.1f}%  depth MAE {m['depth_mae_pct']:.2f} points  location≥20% "
                      f"{m['location_top1_depth_ge_20pct']:.3f}  POD at 1% false alarms {pods} (a/h {bands}%)  "
                      f"({rows[-1][2]:.0f} s)", flush=True)
                continue
            m = score(run / "model.pt", args.test)
            rows.append((summary["train"], m, time.perf_counter() - started))
            print(f"n_train {summary['train']:6d}: AUC≥10% {m['auc10']:.4f}  AUC≥5% {m['auc5']:.4f}  "
                  f"depth MAE {m['mae']:.2f} points  location≥20% {m['loc20']:.3f}  ({rows[-1][2]:.0f} s)", flush=True)
    n = np.array([r[0] for r in rows], float)
    if args.validation:
        for key, target, unit in (("pod_a90_95_pct", 8.0, "%"), ("depth_mae_pct", 2.5, " points")):
            y = np.array([r[1][key] for r in rows])
            if len(rows) >= 3 and np.all(np.isfinite(y)):
                b, a = np.polyfit(np.log(n), np.log(y), 1)
                need = np.exp((np.log(target) - a) / b) if b < 0 else np.inf
                print(f"fit: {key} ≈ {np.exp(a):.3g} · n^{b:.3f}; {target:g}{unit} would need ≈ {need:,.0f} training "
                      f"simulations if the trend held")
        return
    gap = np.array([1 - r[1]["auc10"] for r in rows])
    if len(rows) >= 3 and np.all(gap > 0):
        b, a = np.polyfit(np.log(n), np.log(gap), 1)
        print(f"fit: 1 − AUC≥10% ≈ {np.exp(a):.3g} · n^{b:.3f}")
        if b < 0:
            need = np.exp((np.log(0.02) - a) / b)
            print(f"if the trend held, AUC≥10% = 0.98 would need ≈ {need:,.0f} training simulations "
                  f"({need / n[-1]:.1f}× the largest here)")
        else:
            print("the AUC does not improve with n over this range")


if __name__ == "__main__":
    main()
