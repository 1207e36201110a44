"""Depth error of some webs against how many of their cracks the model learns from, the rest held
fixed (issue 7: is the end webs' depth error a shortage of their own examples?).

Trains the shipped model on one training split, keeping only a seeded share of the cracked
training samples at the named webs (`TrainConfig.thin_webs` / `thin_keep`; healthy samples, the
other webs, validation and test untouched; the shares' samples are nested), scores every run on
the same validation split, and fits the named webs' depth MAE as a power law of their number of
cracked training samples. From that fit and the other webs' error at the full share it prints
how many of the named webs' samples the overall depth MAE target (2.5 points) would need, if the
trend held and the other webs stayed where they are.

    python benchmarks/web_learning_curve.py runs/union_intact.h5 --webs 5,34 --shares 1,0.5,0.25 [--runs DIR]
    python benchmarks/web_learning_curve.py runs/union_intact.h5 --webs 5,34 --shares 0.5,0.25 --all [--runs DIR]

--all: the control — thin the whole training split to each share (`TrainConfig.train_samples`,
the learning curve's subsets) instead of the named webs alone, with the same figures: at an
equal number of the named webs' samples, does the rest of the data help them? With three shares
or more it also fits the whole split's learning curve (overall depth MAE, the other webs' MAE and
a90/95 as power laws of the training simulations) and prints what each target would need — the
curve of `learning_curve.py`, on the validation split, to test at sizes beyond the 25k file.

Result (docs/classifier.md, "Depth at the end webs"; intact union 25k file, shipped config, 38
min for both commands): webs 5 and 34 MAE 6.26 / 8.19 / 8.94 points with 3,121 / 1,560 / 780 of
their cracked samples, 7.83 / 8.07 with 1,566 / 815 when the whole split is thinned (the rest of
the data does not help them); the six inner webs 2.86 / 3.01 / 2.78 meanwhile (3.44 / 3.92
thinned themselves): at 2.86 the inner webs alone are above the 2.5 target. On a 45k file
(`--all --shares 1,0.5,0.25`, 40 min; "Past 25,000 engines"): MAE 4.60 / 3.95 / 3.52 and a90/95
27.2 / 21.8 / 20.6% with 7,872 / 15,745 / 31,490 training simulations.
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

from learn.data import read_table, split_indices
from learn.train import load_train_config, train

ROOT = Path(__file__).resolve().parents[1]
TARGET_MAE = 2.5  # points of a/h × 100, issue 7's acceptance
TARGET_A90 = 8.0  # % a/h, issue 7's acceptance
LABELS = {"mae": "MAE all", "mae_other": "MAE others", "a90": "a90/95"}


def web_errors(model_path, index: list[int]) -> dict:
    """Validation-split figures of one run, for the webs at positions ``index`` and for the others."""
    from model_metrics import model_scores

    s, t, _ = model_scores(model_path, None, "validation")
    m = s.metrics(t, np.random.default_rng(1), 50)
    c, a = t["cracked"], t["depth"]
    named = c & np.isin(t["web"], index)
    other = c & ~named
    signed = 100.0 * (s.depth - a)
    err = np.abs(signed)
    deep = a >= 0.2
    return {"mae": m["depth_mae_pct"], "a90": m["pod_a90_95_pct"], "auc10": m["presence_auc_depth_ge_10pct"],
            "mae_named": float(err[named].mean()), "mae_named_deep": float(err[named & deep].mean()),
            "bias_named_deep": float(signed[named & deep].mean()),
            "mae_other": float(err[other].mean()), "n_named": int(named.sum()), "n_other": int(other.sum()),
            "loc_named_deep": float((s.location[named & deep] == t["web"][named & deep]).mean()),
            "loc_other_deep": float((s.location[other & deep] == t["web"][other & deep]).mean())}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("--webs", default="5,34", help="crack elements to thin (default: the two end webs)")
    ap.add_argument("--shares", default="1,0.5,0.25", help="shares of their cracked training samples to keep")
    ap.add_argument("--config", default=str(ROOT / "data" / "configs" / "train_default.toml"))
    ap.add_argument("--runs", metavar="DIR", help="keep the runs in DIR/SHARE instead of a temporary folder")
    ap.add_argument("--all", action="store_true", help="thin the whole training split instead (the control)")
    args = ap.parse_args()
    webs = tuple(int(w) for w in args.webs.split(","))
    shares = [float(x) for x in args.shares.split(",")]
    base = load_train_config(args.config)
    table = read_table(args.data)
    unknown = [w for w in webs if w not in table.web_elements]
    if unknown:
        ap.error(f"--webs: element {unknown[0]} is not one of {args.data}'s crack webs {list(table.web_elements)}")
    index = [list(table.web_elements).index(w) for w in webs]
    rows = []
    full_train = split_indices(table, base.seed, base.fractions, base.rpm_max_train)[0].size
    print(f"{'the whole training split' if args.all else f'webs {list(webs)}'} thinned; validation split of "
          f"{args.data}; MAE in points of a/h × 100, 'webs' = {list(webs)}")
    print("share  n_train  cracked at webs  AUC≥10%  a90/95  MAE all  MAE webs (a/h≥20%, bias)  MAE others  "
          "location≥20% webs / others   s")
    with tempfile.TemporaryDirectory() as tmp:
        for share in shares:
            started = time.perf_counter()
            run = Path(args.runs or tmp) / f"{'all' if args.all else 'webs'}{share:g}"
            cfg = (dataclasses.replace(base, train_samples=int(round(share * full_train))) if args.all else
                   dataclasses.replace(base, thin_webs=webs, thin_keep=share))
            summary = train(args.data, run, cfg, progress=False)
            tr = np.searchsorted(table.index, np.load(run / "split.npz")["train"])
            n_named = int((table.cracked[tr] & np.isin(table.web[tr], index)).sum())
            e = web_errors(run / "model.pt", index)
            rows.append((n_named, e, summary["train"]))
            a90 = "  none" if e["a90"] is None else f"{e['a90']:5.1f}%"  # None: 90% POD never reached
            print(f"{share:5.2f}  {summary['train']:7d}  {n_named:15d}  {e['auc10']:.4f}  {a90}  "
                  f"{e['mae']:7.2f}  {e['mae_named']:8.2f} ({e['mae_named_deep']:.2f}, {e['bias_named_deep']:+.2f})"
                  f"  {e['mae_other']:10.2f}  {e['loc_named_deep']:.3f} / {e['loc_other_deep']:.3f}  "
                  f"{time.perf_counter() - started:5.0f}", flush=True)
    if len(rows) < 3:
        return
    n = np.array([r[0] for r in rows], float)
    y = np.array([r[1]["mae_named"] for r in rows])
    b, a = np.polyfit(np.log(n), np.log(y), 1)
    print(f"fit: MAE at webs {list(webs)} ≈ {np.exp(a):.3g} · n^{b:.3f} (n: their cracked training samples)")
    if args.all:  # the other webs thin too: no "others held" projection, but the whole split's curve
        n_train = np.array([r[2] for r in rows], float)
        for key, target, unit in (("mae", TARGET_MAE, " points"), ("mae_other", TARGET_MAE, " points"),
                                  ("a90", TARGET_A90, "%")):
            y = np.array([np.nan if r[1][key] is None else r[1][key] for r in rows])
            if not np.all(np.isfinite(y)):
                continue
            b, a = np.polyfit(np.log(n_train), np.log(y), 1)
            need = f"≈ {np.exp((np.log(target) - a) / b):,.0f} training simulations" if b < 0 else "no fall with n"
            print(f"fit: {LABELS[key]} ≈ {np.exp(a):.3g} · n_train^{b:.3f}; {target:g}{unit} would need {need} "
                  "if the trend held")
        return
    full = rows[int(np.argmax(n))][1]
    # The overall MAE is the count-weighted mean of the two groups' errors on the validation split.
    needed = (TARGET_MAE * (full["n_named"] + full["n_other"]) - full["n_other"] * full["mae_other"]) / full["n_named"]
    if needed <= 0:
        print(f"the other webs alone are at {full['mae_other']:.2f} points: no error at webs {list(webs)} brings "
              f"the overall MAE to {TARGET_MAE}")
    elif b >= 0:
        print(f"the error at webs {list(webs)} does not fall with their samples over this range")
    else:
        need = np.exp((np.log(needed) - a) / b)
        print(f"overall MAE {TARGET_MAE} with the other webs at {full['mae_other']:.2f} needs {needed:.2f} at webs "
              f"{list(webs)}: ≈ {need:,.0f} of their cracked training samples ({need / n.max():.1f}× the full "
              f"split's), if the trend held")


if __name__ == "__main__":
    main()
