"""The model alone on a test file, per speed bin, in seconds (no baselines fitted, unlike
`crankcrack evaluate`, whose gradient boosting takes 10–25 minutes on a wide banded file).

    python benchmarks/per_speed_auc.py RUN_DIR/model.pt TEST.h5 [--bin-rpm 400] [--bootstrap 200]

Prints the presence ROC-AUC for a/h ≥ 10% (and ≥ 5%) over the whole file and per speed bin
(healthy engines against cracks of that depth, as metrics.json's presence_auc_depth_ge_10pct),
and with ``--bootstrap N`` the 95% interval of the whole-file AUCs over N resamples of simulations.
"""

import argparse
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from learn.data import Normalizer, read_features, read_table
from learn.metrics import auc_subset
from learn.train import checkpoint_inputs, load_model, predict


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("model")
    parser.add_argument("data")
    parser.add_argument("--bin-rpm", type=float, default=400.0)
    parser.add_argument("--bootstrap", type=int, default=0, metavar="N", help="resamples for a 95%% interval")
    args = parser.parse_args()
    model, ckpt = load_model(Path(args.model))
    table = read_table(args.data)
    x = read_features(args.data, table.index, **checkpoint_inputs(ckpt, args.model))
    xn, rn = Normalizer.from_state(ckpt["normalizer"]).apply(x, table.rpm)
    score = predict(model, xn, rn)["presence"]
    cracked, depth, rpm = table.cracked, table.depth, table.rpm

    def auc(mask, min_depth):  # healthy engines against cracks at least min_depth deep, as metrics.json
        return auc_subset(cracked[mask], depth[mask], score[mask], min_depth)

    everything = np.ones_like(cracked, bool)
    print(f"{args.model} on {args.data} ({len(table.index)} simulations): AUC a/h ≥ 10% "
          f"{auc(everything, 0.10):.3f}, a/h ≥ 5% {auc(everything, 0.05):.3f}")
    if args.bootstrap:
        rng = np.random.default_rng(0)
        draws = [rng.integers(0, cracked.size, cracked.size) for _ in range(args.bootstrap)]
        for min_depth in (0.10, 0.05):
            values = [auc_subset(cracked[i], depth[i], score[i], min_depth) for i in draws]
            lo, hi = np.quantile(values, [0.025, 0.975])
            print(f"  95% bootstrap interval, AUC a/h ≥ {100 * min_depth:.0f}%: [{lo:.3f}, {hi:.3f}] ({args.bootstrap} resamples)")
    edges = np.arange(np.floor(rpm.min() / 100) * 100, rpm.max() + args.bin_rpm, args.bin_rpm)
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (rpm >= lo) & (rpm < hi)
        if m.sum() > 10 and cracked[m].any() and (~cracked[m]).any():
            print(f"  {lo:6.0f}–{hi:<6.0f} rpm: {m.sum():5d} simulations, AUC a/h ≥ 10% {auc(m, 0.10):.3f}")


if __name__ == "__main__":
    main()
