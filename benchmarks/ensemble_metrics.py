"""Several training runs on one split as one model: each run's figures and their ensemble's (issue 7:
what does averaging independent runs buy, per metric?).

The runs must share their training file and split (the same data, seed and fractions: e.g. the
same config trained with other arithmetic, or `web_learning_curve.py`/`learning_curve.py` runs
of one file's shares, which keep the validation split). The ensemble averages the presence
logits, the depth quantiles and the location probabilities, then calibrates itself as `crankcrack
train` calibrates one run, on the validation split only: the alarm threshold at 1% false alarms
on healthy validation samples, a temperature for the probability, the split-conformal margin of
the 90% depth interval. Every figure is computed as `crankcrack evaluate` computes the model's.

    python benchmarks/ensemble_metrics.py RUN_A RUN_B [RUN_C ...] [--data TEST.h5] [--resamples 50]

Without ``--data`` it scores the runs' common validation split (ECE and coverage in-sample, as
`model_metrics.py --validation`); with it, a held-out file such as the 30 dB one.

Result (docs/classifier.md, "Past 25,000 engines"): the nineteenth session's two runs of the
shipped config on the regenerated 25k acceptance file (one with the old kernels, one pinned),
validation split: depth MAE 3.70 and 3.67 alone, 3.53 together; a90/95 22.8 / 22.6 → 22.6%; AUC
a/h ≥ 10% 0.982 / 0.984 → 0.984; with the `train_short_cosine.toml` run (3.55) as a third: MAE
3.42, a90/95 22.0%, AUC 0.985. Members of one config on one split differ in `crankcrack train
--init-seed` ("The lines as phasors; runs that differ only in their start"): three runs of the
shipped config, 30 dB set, depth MAE 2.92 / 3.05 / 3.04 alone, 2.72 together.
"""

import argparse
import sys
from pathlib import Path

import learn  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from scipy.special import softmax

from learn.evaluate import Scored, outputs_scored
from learn.metrics import METRIC_KEYS
from learn.calibration import conformal_margin, fit_temperature
from learn.train import predict

sys.path.insert(0, str(Path(__file__).parent))
from model_metrics import run_inputs  # noqa: E402  (a sibling study script: one run's inputs, loaded once)

SHOWN = {"presence_auc_depth_ge_10pct": "AUC a/h≥10%", "pod_a90_95_pct": "a90/95 %", "depth_mae_pct": "depth MAE",
         "location_top1_depth_ge_20pct": "location≥20%", "ece": "ECE", "depth_interval_coverage_90": "coverage 90%"}


def run_outputs(run: Path, test_path: str | None):
    """One run's raw outputs on its validation split and on the test rows, with the split's identity."""
    r = run_inputs(run / "model.pt", test_path)
    train, va, test, rows = r["train"], r["va"], r["test"], r["rows"]
    out = {"key": (r["ckpt"]["dataset_sha256"], tuple(r["validation"])),
           "val": predict(r["model"], r["xv"], r["rv"]),
           "val_truth": (train.cracked[va], train.depth[va])}
    out["test"] = out["val"] if test_path is None else predict(r["model"], r["xt"], r["rt"])
    out["truth"] = {"cracked": test.cracked[rows], "depth": test.depth[rows], "web": test.web[rows],
                    "rpm": test.rpm[rows]}
    out["single"] = (r["ckpt"]["temperature"], r["ckpt"]["depth_interval_margin"])
    return out


def scored(val: list[dict], test: list[dict], val_cracked, val_depth, calibration=None) -> Scored:
    """The mean of the runs' outputs, scored as `model_scored` scores one run; ``calibration`` =
    (temperature, margin) of a single run, else fitted to the mean on validation as training does."""
    def mean(outputs):
        return {"presence": np.mean([o["presence"] for o in outputs], 0),
                "depth": np.mean([o["depth"] for o in outputs], 0),
                "location": np.mean([softmax(o["location"], axis=1) for o in outputs], 0)}

    mean_val, mean_test = mean(val), mean(test)
    if calibration is None:
        c, q = val_cracked, mean_val["depth"]
        calibration = (fit_temperature(mean_val["presence"], c), conformal_margin(q[c, 0], q[c, 2], val_depth[c]))
    return outputs_scored(mean_val, mean_test, ~val_cracked, *calibration)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run directories (each with model.pt and split.npz)")
    ap.add_argument("--data", metavar="TEST.h5", help="score this file instead of the common validation split")
    ap.add_argument("--resamples", type=int, default=50, help="bootstrap resamples for a90/95 and the intervals")
    args = ap.parse_args()
    if len(args.runs) < 2:
        ap.error("runs: give at least two run directories")
    for run in args.runs:
        if not (run / "model.pt").is_file() or not (run / "split.npz").is_file():
            ap.error(f"runs: {run} has no model.pt and split.npz (a `crankcrack train` output folder)")
    outs = [run_outputs(run, args.data) for run in args.runs]
    if any(o["key"] != outs[0]["key"] for o in outs):
        ap.error("runs: not all were trained on the same file with the same validation split")
    truth, (vc, vd) = outs[0]["truth"], outs[0]["val_truth"]
    where = args.data or "the runs' common validation split (ECE and coverage in-sample)"
    print(f"{len(outs)} runs scored on {where}; ensemble = mean logit, mean depth quantiles, mean location "
          "probabilities, calibrated on validation")
    width = max(len(str(run)) for run in args.runs)
    print(f"{'run':{width}s}" + "".join(f"  {label:>12s}" for label in SHOWN.values()))
    rows = [(str(run), scored([o["val"]], [o["test"]], vc, vd, o["single"])) for run, o in zip(args.runs, outs)]
    rows.append(("ensemble", scored([o["val"] for o in outs], [o["test"] for o in outs], vc, vd)))
    assert set(SHOWN) <= set(METRIC_KEYS)
    for name, s in rows:
        m = s.metrics(truth, np.random.default_rng(1), args.resamples)
        cells = "".join(f"  {'—' if m[k] is None else f'{m[k]:.4f}':>12s}" for k in SHOWN)
        print(f"{name:{width}s}{cells}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
