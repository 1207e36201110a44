"""What a speed-extrapolation model does above the speeds it was trained at (issue 7, held-out set (b)).

    python benchmarks/speed_drift.py RUN_DIR/model.pt [RUN_DIR2/model.pt ...] [--bin-rpm 100]

For a model trained with ``rpm_max_train`` (train_speed_extrapolation*.toml), on its test split
(every simulation above that speed): per speed bin the presence AUC (a/h ≥ 10%) and the median
presence logit of the healthy engines and of the a/h ≥ 10% cracks. Then which inputs carry the
drift: for the healthy engines above ``rpm_max_train`` + 400 rpm, each group of input rows
(log lines, relative lines, healthy-table residual, fixed-Hz view) is replaced by the same rows of
healthy engines from the 400 rpm below ``rpm_max_train`` (pair by pair, in file order), and the
median logit printed; a group whose swap brings the logit down to the trained speeds' level is
the one the network reads the speed from.
"""

import argparse

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from sklearn.metrics import roc_auc_score

from learn.data import Normalizer, input_groups, read_features, read_table
from learn.train import checkpoint_inputs, load_model, predict


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("models", nargs="+")
    parser.add_argument("--bin-rpm", type=float, default=100.0)
    parser.add_argument("--pairs", type=int, default=400, help="healthy engines swapped, at most")
    args = parser.parse_args()
    for path in args.models:
        model, ckpt = load_model(path)
        limit = ckpt["train_config"].get("rpm_max_train")
        if limit is None:
            raise SystemExit(f"{path}: not a speed-extrapolation model (no rpm_max_train)")
        data = ckpt["dataset_path"]
        t = read_table(data)
        norm = Normalizer.from_state(ckpt["normalizer"])
        inputs = checkpoint_inputs(ckpt, path)

        def scored(pos):
            x, r = norm.apply(read_features(data, t.index[pos], **inputs), t.rpm[pos])
            return x, r, predict(model, x, r)["presence"]

        test = np.flatnonzero(t.rpm > limit)
        _, _, s = scored(test)
        rpm, cracked, depth = t.rpm[test], t.cracked[test], t.depth[test]
        print(f"{path} (trained ≤ {limit:.0f} rpm), its test split: {test.size} simulations")
        print("  rpm bin        n    AUC a/h≥10%   median logit: healthy   a/h ≥ 10%")
        for lo in np.arange(limit, rpm.max(), args.bin_rpm):
            m = (rpm > lo) & (rpm <= lo + args.bin_rpm)
            keep = m & (~cracked | (depth >= 0.1))
            if cracked[keep].any() and (~cracked[keep]).any():
                print(f"  {lo:5.0f}–{lo + args.bin_rpm:<5.0f} {m.sum():5d}    {roc_auc_score(cracked[keep], s[keep]):.3f}"
                      f"         {np.median(s[m & ~cracked]):+6.2f}         {np.median(s[m & cracked & (depth >= 0.1)]):+6.2f}")
        high = np.flatnonzero(~t.cracked & (t.rpm > limit + 400))[:args.pairs]
        low = np.flatnonzero(~t.cracked & (t.rpm > limit - 400) & (t.rpm <= limit))[:high.size]
        high = high[:low.size]
        x_high, r_high, s_high = scored(high)
        x_low, _, s_low = scored(low)
        print(f"  healthy engines above {limit + 400:.0f} rpm ({high.size}): median logit {np.median(s_high):+.2f}; "
              f"{limit - 400:.0f}–{limit:.0f} rpm: {np.median(s_low):+.2f}")
        for name, rows in input_groups(len(t.channels), **inputs).items():
            swapped = x_high.copy()
            swapped[:, rows] = x_low[:, rows]
            print(f"    {name:24s} swapped for the slower engines': median logit "
                  f"{np.median(predict(model, swapped, r_high)['presence']):+.2f}")


if __name__ == "__main__":
    main()
