"""Speed extrapolation (issue 7, held-out set (b)): presence AUC (a/h ≥ 10%) of a model trained
below rpm_max_train on the speeds above it, next to a random-split model's AUC on its own test
split and on the test samples of that split above rpm_max_train.

    python benchmarks/speed_extrapolation.py runs/model6k/model.pt runs/model6k_speed/model.pt [--bootstrap 200]
    python benchmarks/speed_extrapolation.py RANDOM/model.pt SPEED_S0/model.pt SPEED_S1/model.pt ...

``--bootstrap N``: a 95% interval of the drop, resampling the simulations of both test sets
(independently: they are different simulations).

With several speed-split models (other seeds of one config) each is scored alone, then their
ensemble: the mean of their presence logits. Every speed split's test set is the same (all the
samples above rpm_max_train, whatever the seed), so the logits line up sample by sample. Result
(2026-12-18, fifteenth session; the shipped config's four seeds, docs/classifier.md "The four
seeds as one model, and snapshots of one run"): the ensemble of four loses 0.020 against the
single random-split model — but at four times the training time, and against one random-split
model, not an ensemble of its own. ``--random-members RUN.pt ...`` gives it one: more random-split runs
of the first one's split (`crankcrack train --init-seed`), their mean presence logit the reference, so
that an ensemble is set against an ensemble of the same size (docs/classifier.md, "The lines as
phasors; runs that differ only in their start").

    python benchmarks/speed_extrapolation.py RANDOM/model.pt SPEED_0/model.pt SPEED_1/model.pt --random-members RANDOM_1/model.pt
"""

import argparse

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from sklearn.metrics import roc_auc_score

from learn.data import Normalizer, load_split, read_features, read_table
from learn.train import checkpoint_inputs, load_model, predict


def test_scores(model_path):
    model, ckpt = load_model(model_path)
    data = ckpt["dataset_path"]
    t = read_table(data)
    rows = load_split(model_path, ckpt)["test"]
    pos = np.searchsorted(t.index, rows)
    x, r = Normalizer.from_state(ckpt["normalizer"]).apply(
        read_features(data, rows, **checkpoint_inputs(ckpt, model_path)), t.rpm[pos])
    return t, pos, predict(model, x, r)["presence"], ckpt


def auc10(t, pos, score, mask=None):
    keep = (~t.cracked[pos] | (t.depth[pos] >= 0.1)) & (True if mask is None else mask)
    return roc_auc_score(t.cracked[pos][keep], score[keep]), int(keep.sum())


def main():
    p = argparse.ArgumentParser()
    p.add_argument("random_split_model")
    p.add_argument("speed_split_models", nargs="+", metavar="speed_split_model")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N")
    p.add_argument("--random-members", nargs="+", default=[], metavar="RUN.pt",
                   help="more random-split runs of the first one's split: the reference is their mean logit")
    args = p.parse_args()
    t, pos, s, ck = test_scores(args.random_split_model)
    if args.random_members:
        members = [test_scores(m) for m in args.random_members]
        for m, (_, pos_m, s_m, ck_m) in zip(args.random_members, members):
            if ck_m["dataset_sha256"] != ck["dataset_sha256"] or not np.array_equal(pos_m, pos):
                raise SystemExit(f"speed_extrapolation: {m} has another split than {args.random_split_model}")
            print(f"  {m}: random split, its test split: AUC {auc10(t, pos, s_m)[0]:.4f}")
        print(f"  {args.random_split_model}: random split, its test split: AUC {auc10(t, pos, s)[0]:.4f}")
        print(f"the {len(members) + 1} random-split models' ensemble (mean presence logit) is the reference:")
        s = np.mean([s] + [m[2] for m in members], axis=0)
    runs = [test_scores(m) for m in args.speed_split_models]
    t2, pos2, _, ck2 = runs[0]
    limit = ck2["train_config"]["rpm_max_train"]
    for m, (_, pos_m, _, ck_m) in zip(args.speed_split_models, runs):
        if (ck_m["train_config"]["rpm_max_train"] != limit or ck_m["dataset_sha256"] != ck2["dataset_sha256"]
                or not np.array_equal(pos_m, pos2)):
            raise SystemExit(f"speed_extrapolation: {m} has another speed split than {args.speed_split_models[0]}")
    if len(runs) > 1:
        for m, (_, _, s_m, _) in zip(args.speed_split_models, runs):
            print(f"  {m}: trained ≤ {limit:.0f} rpm, tested above: AUC {auc10(t2, pos2, s_m)[0]:.4f}")
        print(f"the {len(runs)} speed-split models' ensemble (mean presence logit):")
    s2 = np.mean([r[2] for r in runs], axis=0)
    a_all, n_all = auc10(t, pos, s)
    a_high, n_high = auc10(t, pos, s, t.rpm[pos] > limit)
    a_ext, n_ext = auc10(t2, pos2, s2)
    print(f"random split, its test split:            AUC(a/h ≥ 10%) {a_all:.3f} ({n_all} simulations)")
    print(f"random split, its test samples > {limit:.0f} rpm: AUC {a_high:.3f} ({n_high})")
    print(f"trained ≤ {limit:.0f} rpm, tested above:       AUC {a_ext:.3f} ({n_ext})")
    print(f"speed-extrapolation drop: {a_all - a_ext:+.3f} vs the random split's whole test set, "
          f"{a_high - a_ext:+.3f} vs its test samples at the same speeds (target ≤ 0.02)")
    if args.bootstrap:
        rng = np.random.default_rng(0)
        high = t.rpm[pos] > limit
        draws = [[], []]
        for _ in range(args.bootstrap):
            i, j = rng.integers(0, pos.size, pos.size), rng.integers(0, pos2.size, pos2.size)
            ext = auc10(t2, pos2[j], s2[j])[0]
            draws[0].append(auc10(t, pos[i], s[i])[0] - ext)
            k = rng.choice(np.flatnonzero(high), int(high.sum()))
            draws[1].append(auc10(t, pos[k], s[k])[0] - ext)
        whole, same_speeds = (np.quantile(d, [0.025, 0.975]) for d in draws)
        print(f"95% intervals ({args.bootstrap} resamples): [{whole[0]:+.3f}, {whole[1]:+.3f}] and "
              f"[{same_speeds[0]:+.3f}, {same_speeds[1]:+.3f}]")


if __name__ == "__main__":
    main()
