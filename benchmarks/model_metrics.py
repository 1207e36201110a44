"""The model's own figures on a test file, without the baselines (issue 7 studies; ~30 s).

`crankcrack evaluate` fits three baselines on the training file before it scores anything
(11–25 minutes on 2 cores); comparing training settings needs only the model. This prints the
model's METRIC_KEYS exactly as `evaluate` computes them (same alarm threshold on healthy
validation samples, same temperature and conformal margin), then where they come from: the
probability of detection and the depth error per depth band, per web and per speed band, and the
POD of shallow cracks at a threshold set to exactly 1% false alarms on the test's healthy engines.

    python benchmarks/model_metrics.py RUN_DIR/model.pt TEST.h5 [--resamples 50] [--json OUT.json]
    python benchmarks/model_metrics.py RUN_DIR/model.pt --validation
    python benchmarks/model_metrics.py RUN_DIR/model.pt --training

``--validation`` scores the model's own validation split of its training file instead: the place
to compare training settings without looking at a held-out file. The alarm threshold, temperature
and conformal margin are fitted there, so its false-alarm rate, ECE and coverage are in-sample;
AUC, depth error and location are not (only the epoch was chosen on its loss). ``--training``
scores its training split (threshold and calibration still from validation): how well the
network fits what it learned from — an error as large there as on validation is underfitting.
"""

import argparse
import json
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import h5py
import numpy as np

from learn.data import Normalizer, load_split, read_features, read_table
from learn.evaluate import Scored, model_scored
from learn.metrics import METRIC_KEYS, a90_95, auc_subset
from learn.train import checkpoint_inputs, load_model

BANDS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.30, 0.40, 0.50)
SHALLOW = (0.02, 0.05, 0.08, 0.10, 0.15, 0.20)


def run_inputs(model_path, test_path=None, split="validation") -> dict:
    """A training run's model and checkpoint, its validation split's normalised inputs, and the
    normalised inputs of the rows to score: ``test_path`` whole, else the run's own ``split``
    ("validation" or "training") of its training file. Keys: model, ckpt, train (its table), va
    (validation positions in it), validation (the split's row ids), xv, rv, test (the scored
    file's table), rows (positions in it), xt, rt."""
    model, ckpt = load_model(model_path)
    train_path = ckpt["dataset_path"]
    train = read_table(train_path)
    split_rows = load_split(model_path, ckpt)
    va = np.searchsorted(train.index, split_rows["validation"])
    inputs = checkpoint_inputs(ckpt, model_path)
    norm = Normalizer.from_state(ckpt["normalizer"])
    xv, rv = norm.apply(read_features(train_path, train.index[va], **inputs), train.rpm[va])
    if test_path is None and split == "training":
        test, rows = train, np.searchsorted(train.index, split_rows["train"])
        xt, rt = norm.apply(read_features(train_path, train.index[rows], **inputs), train.rpm[rows])
    elif test_path is None:
        test, rows, xt, rt = train, va, xv, rv
    else:
        test = read_table(test_path)
        rows = np.arange(len(test.index))
        xt, rt = norm.apply(read_features(test_path, test.index, **inputs), test.rpm)
    return {"model": model, "ckpt": ckpt, "train": train, "va": va, "validation": split_rows["validation"],
            "xv": xv, "rv": rv, "test": test, "rows": rows, "xt": xt, "rt": rt}


def model_scores(model_path, test_path=None, split="validation"):
    """The model's scores on ``test_path`` (None: on its own ``split`` of its training file, the
    "validation" or "training" one) and their labels."""
    r = run_inputs(model_path, test_path, split)
    train, va, test, rows = r["train"], r["va"], r["test"], r["rows"]
    scored = model_scored(r["model"], r["ckpt"], r["xv"], r["rv"], ~train.cracked[va], r["xt"], r["rt"])
    with h5py.File(test.path, "r") as f:  # switches of the analysed cycles: 0 = the crack never opened
        switches = f["meta/switches"][...][test.index[rows]]
        sample = f["axes/sample"][...][test.index[rows]]  # the protocol's draw index of each row
    t = {"cracked": test.cracked[rows], "depth": test.depth[rows], "web": test.web[rows], "rpm": test.rpm[rows],
         "switches": switches, "sample": sample}
    return scored, t, test.web_elements


def breakdown(s: Scored, t: dict, web_elements) -> dict:
    c, a = t["cracked"], t["depth"]
    err = 100.0 * (s.depth - a)
    out = {"false_alarm_rate": float(s.decision[~c].mean()), "by_depth": [], "by_web": [], "by_speed": [],
           "pod_at_test_1pct": []}
    # The same score with its threshold at exactly 1% false alarms on this test set's healthy engines:
    # compares models whose validation-set thresholds came out more or less strict.
    thr = np.quantile(s.score[~c], 0.99)
    for lo, hi in zip(SHALLOW[:-1], SHALLOW[1:]):
        m = c & (a >= lo) & (a < hi)
        out["pod_at_test_1pct"].append({"depth": [lo, hi], "n": int(m.sum()), "pod": float((s.score[m] > thr).mean())})
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = c & (a >= lo) & (a < hi)
        out["by_depth"].append({"depth": [lo, hi], "n": int(m.sum()), "pod": float(s.decision[m].mean()),
                                "depth_mae_pct": float(np.abs(err[m]).mean())})
    for i, element in enumerate(web_elements):
        m = c & (t["web"] == i) & (a >= 0.2)
        out["by_web"].append({"element": int(element), "n_ge_20pct": int(m.sum()), "pod_ge_20pct": float(s.decision[m].mean()),
                              "depth_mae_pct_ge_20pct": float(np.abs(err[m]).mean()),
                              "depth_bias_pct_ge_20pct": float(err[m].mean()),
                              "location_top1_ge_20pct": float((s.location[m] == i).mean())})
    edges = np.linspace(600.0, 3000.0, 7)
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = c & (t["rpm"] >= lo) & (t["rpm"] < hi)
        mid = m & (a >= 0.1) & (a < 0.2)
        out["by_speed"].append({"rpm": [float(lo), float(hi)], "pod_10_20pct": float(s.decision[mid].mean()),
                                "pod_ge_20pct": float(s.decision[m & (a >= 0.2)].mean()),
                                "depth_mae_pct": float(np.abs(err[m]).mean())})
    # Cracks that never open (no switch in any cycle): their spectrum is the healthy engine's.
    never = c & (t["switches"] == 0)
    high = t["rpm"] >= 2400.0
    out["never_open"] = {"n": int(never.sum()), "cracked": int(c.sum()), "alarms": int(s.decision[never].sum()),
                         "share_by_speed": [], "auc_ge_10pct_above_2400": auc_subset(c[high], a[high], s.score[high], 0.10),
                         "auc_ge_10pct_above_2400_without": auc_subset(c[high & ~never], a[high & ~never],
                                                                       s.score[high & ~never], 0.10)}
    # The product's a90/95 (learn.metrics) on the cracks that can be seen: what the invisible ones,
    # misses at every depth, cost a POD fit whose curve must rise to 1.
    seen = c & ~never
    out["never_open"]["a90_95_pct_without"] = a90_95(a[seen], s.decision[seen], np.random.default_rng(1))
    for lo in range(600, 3000, 300):
        m = c & (t["rpm"] >= lo) & (t["rpm"] < lo + 300)
        out["never_open"]["share_by_speed"].append({"rpm": [lo, lo + 300], "n": int(m.sum()),
                                                    "share": float(never[m].mean()) if m.any() else None})
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("model")
    p.add_argument("test", nargs="?", help="a test file (omit with --validation)")
    p.add_argument("--validation", action="store_true", help="score the model's own validation split instead")
    p.add_argument("--training", action="store_true", help="score the model's own training split instead")
    p.add_argument("--resamples", type=int, default=50)
    p.add_argument("--json", metavar="OUT.json")
    args = p.parse_args()
    if (args.validation or args.training) == (args.test is not None) or (args.validation and args.training):
        p.error("give one of TEST.h5, --validation, --training")
    s, t, webs = model_scores(args.model, args.test, "training" if args.training else "validation")
    m = s.metrics(t, np.random.default_rng(1), args.resamples)
    for k in METRIC_KEYS:
        ci = m["ci95"].get(k)
        print(f"{k:32s} {m[k]:8.4f}" + (f"  [{ci[0]:.4f}, {ci[1]:.4f}]" if ci else "") if m[k] is not None else f"{k:32s}      —")
    b = breakdown(s, t, webs)
    print(f"false alarms on healthy test samples: {100 * b['false_alarm_rate']:.2f}% (threshold set at 1% on validation)")
    print("depth band      n    POD   depth MAE")
    for r in b["by_depth"]:
        print(f"{r['depth'][0]:.2f}–{r['depth'][1]:.2f} {r['n']:6d}  {r['pod']:.3f}  {r['depth_mae_pct']:6.2f}")
    print("POD at a threshold giving 1% false alarms on the test's healthy engines, by a/h band:")
    print("  " + "  ".join(f"{r['depth'][0]:.2f}–{r['depth'][1]:.2f}: {r['pod']:.2f} ({r['n']})" for r in b["pod_at_test_1pct"]))
    print("web (a/h ≥ 0.2)   n    POD   depth MAE  bias   location")
    for r in b["by_web"]:
        print(f"  {r['element']:2d}          {r['n_ge_20pct']:5d}  {r['pod_ge_20pct']:.3f}  {r['depth_mae_pct_ge_20pct']:6.2f} "
              f"{r['depth_bias_pct_ge_20pct']:+6.2f}  {r['location_top1_ge_20pct']:.3f}")
    print("rpm band     POD a/h 0.1–0.2  POD a/h ≥ 0.2  depth MAE")
    for r in b["by_speed"]:
        print(f"{r['rpm'][0]:5.0f}–{r['rpm'][1]:5.0f}    {r['pod_10_20pct']:.3f}          {r['pod_ge_20pct']:.3f}        {r['depth_mae_pct']:6.2f}")
    no = b["never_open"]

    def fmt(x, digits):  # a band or subset without samples (another protocol's speeds) prints —
        return "—" if x is None else f"{x:.{digits}f}"

    print(f"cracks that never open: {no['n']} of {no['cracked']} cracked, {no['alarms']} of them alarmed; share per "
          "300-rpm band from 600: " + " / ".join(fmt(r["share"], 3) for r in no["share_by_speed"])
          + f"; AUC a/h ≥ 10% above 2,400 rpm {fmt(no['auc_ge_10pct_above_2400'], 4)}, "
          f"{fmt(no['auc_ge_10pct_above_2400_without'], 4)} without them; a90/95 "
          f"{fmt(no['a90_95_pct_without'], 1)}% without them")
    if args.json:
        Path(args.json).write_text(json.dumps({"model": m, "breakdown": b}, indent=1))


if __name__ == "__main__":
    main()
