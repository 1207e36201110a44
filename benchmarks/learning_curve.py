"""Learning curve (issue 7): how the model's test figures move with the number of training simulations.

Trains the default model on seeded subsets of one training split (`TrainConfig.train_samples`;
validation and test splits fixed), scores each on the same test simulations, and fits
1 − AUC ∝ n^−b to say how many simulations the AUC target would need if the trend held.

    python benchmarks/learning_curve.py runs/realistic_6k.h5 --sizes 500,1000,2000,4199 [--test runs/realistic_snr30.h5]

--test: score on another file (whole) instead of the training file's test split.
"""

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from learn.data import Normalizer, read_features, read_table
from learn.metrics import auc_subset
from learn.train import checkpoint_inputs, load_model, load_train_config, predict, train

ROOT = Path(__file__).resolve().parents[1]


def score(model_path, test_file=None):
    model, ckpt = load_model(model_path)
    data = test_file or ckpt["dataset_path"]
    t = read_table(data)
    if test_file is None:
        rows = np.load(Path(model_path).parent / "split.npz")["test"]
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("--sizes", default="500,1000,2000,4000")
    ap.add_argument("--test", default=None)
    ap.add_argument("--config", default=str(ROOT / "data" / "configs" / "train_default.toml"))
    args = ap.parse_args()
    base = load_train_config(args.config)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            started = time.perf_counter()
            summary = train(args.data, Path(tmp) / str(n), dataclasses.replace(base, train_samples=n), progress=False)
            m = score(Path(tmp) / str(n) / "model.pt", args.test)
            rows.append((summary["train"], m, time.perf_counter() - started))
            print(f"n_train {summary['train']:6d}: AUC≥10% {m['auc10']:.4f}  AUC≥5% {m['auc5']:.4f}  "
                  f"depth MAE {m['mae']:.2f} points  location≥20% {m['loc20']:.3f}  ({rows[-1][2]:.0f} s)", flush=True)
    n = np.array([r[0] for r in rows], float)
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
