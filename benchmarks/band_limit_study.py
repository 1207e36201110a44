"""Does the learned band in Hz decide detection? (issue 7: AUC per speed bin is lowest at low speed.)

The stored band is K half-orders, i.e. K·rpm/120 Hz: 1.2 kHz at 600 rpm, 6 kHz at 3,000 rpm (the
excitation is modelled up to K). Hypothesis: at low speed the crack lines that ring the
1.5–2.5 kHz bending modes are outside what the model sees. Test: train the same model on the same
split with every line above F_MAX Hz blanked (set to the training mean after normalisation, so it
carries no information), i.e. every speed sees what 600 rpm sees when F_MAX = 1200, and compare
the AUC (a/h ≥ 10%) per speed bin with the full-band model on the same test simulations.

    python benchmarks/band_limit_study.py runs/realistic_6k.h5 runs/model6k_w/model.pt --f-max-hz 1200 --out runs/band1200
"""

import argparse
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from sklearn.metrics import roc_auc_score

import learn.data as data
from learn.train import TrainConfig, checkpoint_inputs, load_model, load_train_config, predict, train

ROOT = Path(__file__).resolve().parents[1]
_plain_apply = data.Normalizer.apply
MASK = {"f_max_hz": None}


def _masked_apply(self, x, rpm):
    xn, rn = _plain_apply(self, x, rpm)
    if MASK["f_max_hz"] is not None:
        k = np.arange(1, xn.shape[-1] + 1)  # half-order k sits at k·rpm/120 Hz
        xn = np.where(k[None, None, :] * np.asarray(rpm)[:, None, None] / 120.0 > MASK["f_max_hz"], 0.0, xn)
        xn = xn.astype(np.float32)
    return xn, rn


data.Normalizer.apply = _masked_apply


def test_presence(model_path):
    model, ckpt = load_model(model_path)
    t = data.read_table(ckpt["dataset_path"])
    rows = data.load_split(model_path, ckpt)["test"]
    pos = np.searchsorted(t.index, rows)
    x, r = data.Normalizer.from_state(ckpt["normalizer"]).apply(
        data.read_features(ckpt["dataset_path"], rows, **checkpoint_inputs(ckpt)), t.rpm[pos])
    return t, pos, predict(model, x, r)["presence"]


def per_bin_auc(t, pos, score, edges):
    keep = ~t.cracked[pos] | (t.depth[pos] >= 0.1)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = keep & (t.rpm[pos] >= lo) & (t.rpm[pos] < hi)
        y = t.cracked[pos][m]
        out.append((roc_auc_score(y, score[m]) if 0 < y.sum() < y.size else float("nan"), int(m.sum())))
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("data")
    p.add_argument("full_band_model", help="a model trained with the same config on the same file")
    p.add_argument("--f-max-hz", type=float, default=1200.0)
    p.add_argument("--out", required=True)
    p.add_argument("--config", default=str(ROOT / "data/configs/train_default.toml"))
    args = p.parse_args()
    cfg: TrainConfig = load_train_config(args.config)
    MASK["f_max_hz"] = args.f_max_hz
    if not (Path(args.out) / "model.pt").is_file():
        train(args.data, args.out, cfg, progress=False)
    t, pos, masked = test_presence(Path(args.out) / "model.pt")
    MASK["f_max_hz"] = None
    t0, pos0, full = test_presence(args.full_band_model)
    if not np.array_equal(t.index[pos], t0.index[pos0]):
        raise SystemExit("the two models were not tested on the same simulations (other split or file)")
    edges = np.linspace(600.0, 3000.0001, 7)
    with data.open_dataset(args.data) as f:
        n_lines = f["spectra"].shape[2]
    print(f"AUC (a/h ≥ 10%) on the same {pos.size} test simulations, per speed bin:")
    print(f"{'rpm':>13} {'n':>5} {'full band':>10} {f'≤ {args.f_max_hz:.0f} Hz':>10}  lines kept (of {n_lines})")
    for (lo, hi), (a, n), (b, _) in zip(zip(edges[:-1], edges[1:]), per_bin_auc(t0, pos0, full, edges),
                                         per_bin_auc(t, pos, masked, edges)):
        kept = int(args.f_max_hz * 120.0 / hi), int(args.f_max_hz * 120.0 / lo)
        print(f"{lo:6.0f}–{hi:<6.0f} {n:5d} {a:10.3f} {b:10.3f}  {min(kept[0], n_lines)}–{min(kept[1], n_lines)}")
    keep = ~t.cracked[pos] | (t.depth[pos] >= 0.1)
    print(f"{'all':>13} {int(keep.sum()):5d} {roc_auc_score(t0.cracked[pos0][keep], full[keep]):10.3f} "
          f"{roc_auc_score(t.cracked[pos][keep], masked[keep]):10.3f}")


if __name__ == "__main__":
    main()
