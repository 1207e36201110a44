"""Training time on this machine (issue 7: ≤ 10 minutes on 2 cores to the acceptance figures),
with the held-out presence AUC it reached, against the gradient-boosting baseline's fit time on
the same training split.

    python benchmarks/bench_train.py runs/realistic.h5 [--config data/configs/train_default.toml]
"""

import argparse
import tempfile
import time
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from sklearn.metrics import roc_auc_score

from learn.data import Normalizer, load_split, read_features, read_table
from learn.train import checkpoint_inputs, load_model, load_train_config, predict, train

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("data")
    parser.add_argument("--config", default=str(ROOT / "data" / "configs" / "train_default.toml"))
    args = parser.parse_args()
    cfg = load_train_config(args.config)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = train(args.data, tmp, cfg, progress=False)
        t_train = time.perf_counter() - t0
        model, ckpt = load_model(Path(tmp) / "model.pt")
        split = load_split(Path(tmp) / "model.pt", ckpt)
        table = read_table(args.data)
        norm = Normalizer.from_state(ckpt["normalizer"])
        inputs = checkpoint_inputs(ckpt)
        pos_tr = np.searchsorted(table.index, split["train"])
        pos_te = np.searchsorted(table.index, split["test"])
        x_te, r_te = norm.apply(read_features(args.data, split["test"], **inputs), table.rpm[pos_te])
        keep = ~table.cracked[pos_te] | (table.depth[pos_te] >= 0.1)
        auc = roc_auc_score(table.cracked[pos_te][keep], predict(model, x_te, r_te)["presence"][keep])
        from sklearn.ensemble import HistGradientBoostingClassifier

        from learn.baselines import GRADIENT_BOOSTING

        x_tr, r_tr = norm.apply(read_features(args.data, split["train"], **inputs), table.rpm[pos_tr])
        t0 = time.perf_counter()
        HistGradientBoostingClassifier(**GRADIENT_BOOSTING["presence"]).fit(  # evaluate's own settings
            np.concatenate([x_tr.reshape(len(x_tr), -1), r_tr[:, None]], 1), table.cracked[pos_tr])
        t_gb = time.perf_counter() - t0
    print(f"{args.data}: {summary['train']} training simulations, {summary['epochs_run']} epochs "
          f"(best {summary['best_epoch']}): {t_train:.0f} s ({t_train / 60:.1f} min; target ≤ 10 min)")
    print(f"held-out presence AUC (a/h ≥ 10%): {auc:.3f}; gradient-boosting presence fit on the same "
          f"split: {t_gb:.0f} s (ratio {t_train / t_gb:.1f})")


if __name__ == "__main__":
    main()
