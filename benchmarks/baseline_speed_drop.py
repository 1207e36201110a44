"""Speed extrapolation of every method, not only the network (issue 7, held-out set (b)).

`crankcrack evaluate` on the training file scores a run's own test split and fits the baselines
on that run's own training split, so evaluating the random-split run and the speed-split run
(trained ≤ rpm_max_train, tested above) gives every method on both splits:

    crankcrack evaluate --model RANDOM/model.pt --data TRAIN.h5 --out EVAL_RANDOM
    crankcrack evaluate --model SPEED/model.pt --data TRAIN.h5 --out EVAL_SPEED
    python benchmarks/baseline_speed_drop.py EVAL_RANDOM EVAL_SPEED [--rpm-max-train 2400] [--bootstrap 200]

Prints, per method, the presence AUC (a/h ≥ 10%) on the random split's whole test set, on its
test samples above the limit, and on the speed split's test set, the two drops (as
benchmarks/speed_extrapolation.py defines them for the network), and each split's depth MAE and
location top-1 from metrics.json. ``--bootstrap N``: 95% intervals of the drops, resampling the
simulations of each test set independently.

Result (2026-12-18, fifteenth session; the shipped runs on the union 25k file, ~20 min per
evaluate on one thread): network / gradient boosting / logistic / R_c threshold drop 0.040 /
0.027 / 0.015 / −0.009 against the whole random test set and 0.036 / 0.034 / 0.019 / −0.013 at
the same speeds; depth MAE goes 3.9 → 10.4 points (gradient boosting 5.7 → 11.4) and location
top-1 92 → 31% (90 → 41%; logistic 76 → 20%) — above the trained speeds no method sizes or
places a crack (docs/classifier.md, "Every method past the trained speeds").
"""

import argparse
import csv
import json
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from learn.metrics import auc_subset

METHODS = {"model": "model_probability", "gradient_boosting": "gradient_boosting_score",
           "logistic": "logistic_score", "threshold": "threshold_score"}


def read_predictions(eval_dir: Path) -> dict[str, np.ndarray]:
    with open(eval_dir / "predictions.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"baseline_speed_drop: {eval_dir}/predictions.csv has no rows")
    cols = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
    return {"cracked": cols["crack_present"] > 0, "depth": cols["depth_ratio"], "rpm": cols["rpm_measured"],
            **{m: cols[c] for m, c in METHODS.items()}}


def auc10(p: dict, method: str, rows: np.ndarray) -> float:
    return auc_subset(p["cracked"][rows], p["depth"][rows], p[method][rows], 0.10)


def fmt(value, scale: float, unit: str = "") -> str:
    return "—" if value is None else f"{value * scale:.1f}{unit}"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("eval_random", type=Path)
    parser.add_argument("eval_speed", type=Path)
    parser.add_argument("--rpm-max-train", type=float, default=2400.0)
    parser.add_argument("--bootstrap", type=int, default=0, metavar="N")
    args = parser.parse_args()
    rnd, spd = read_predictions(args.eval_random), read_predictions(args.eval_speed)
    if spd["rpm"].min() <= args.rpm_max_train:
        raise SystemExit(f"baseline_speed_drop: {args.eval_speed} holds test samples at or below "
                         f"{args.rpm_max_train:.0f} rpm: not a speed-split run's own test split")
    if rnd["rpm"].min() > args.rpm_max_train:
        raise SystemExit(f"baseline_speed_drop: {args.eval_random} holds no test sample at or below "
                         f"{args.rpm_max_train:.0f} rpm: not a random-split run's own test split")
    metrics = [json.loads((d / "metrics.json").read_text()) for d in (args.eval_random, args.eval_speed)]
    all_r, high_r = np.arange(rnd["rpm"].size), np.flatnonzero(rnd["rpm"] > args.rpm_max_train)
    all_s = np.arange(spd["rpm"].size)
    rng = np.random.default_rng(0)
    print(f"{'method':<18} {'random all':>10} {'random >':>9} {'speed':>7} {'drop':>7} {'same speeds':>11}"
          f"   depth MAE random → speed   location top-1 random → speed")
    for m in METHODS:
        a, h, s = auc10(rnd, m, all_r), auc10(rnd, m, high_r), auc10(spd, m, all_s)
        line = f"{m:<18} {a:10.4f} {h:9.4f} {s:7.4f} {a - s:+7.3f} {h - s:+11.3f}"
        if args.bootstrap:
            d1, d2 = [], []
            for _ in range(args.bootstrap):
                i, j = rng.choice(all_r, all_r.size), rng.choice(all_s, all_s.size)
                k = rng.choice(high_r, high_r.size)
                e = auc10(spd, m, j)
                d1.append(auc10(rnd, m, i) - e)
                d2.append(auc10(rnd, m, k) - e)
            (l1, u1), (l2, u2) = np.quantile(d1, [0.025, 0.975]), np.quantile(d2, [0.025, 0.975])
            line += f" [{l1:+.3f}, {u1:+.3f}] [{l2:+.3f}, {u2:+.3f}]"
        mr, ms = (mt["model"] if m == "model" else mt["baselines"][m] for mt in metrics)
        line += (f"   {fmt(mr['depth_mae_pct'], 1)} → {fmt(ms['depth_mae_pct'], 1)}"
                 f"   {fmt(mr['location_top1_depth_ge_20pct'], 100, '%')} → {fmt(ms['location_top1_depth_ge_20pct'], 100, '%')}")
        print(line)
    print(f"(AUC for a/h ≥ 10% against healthy engines; 'random >': the random split's test samples above "
          f"{args.rpm_max_train:.0f} rpm; drop = random − speed; target for the model ≤ 0.02)")


if __name__ == "__main__":
    main()
