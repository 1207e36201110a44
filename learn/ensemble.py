"""Several training runs on one split as one model: the mean of their outputs, calibrated on validation.

Runs of one config that differ only in their start (`crankcrack train --init-seed I`) err in
different places; their mean errs less (docs/classifier.md, "The lines as phasors; runs that
differ only in their start": five runs of the shipped config score depth MAE 2.63 on the 30 dB
set as one model, 2.92–3.05 alone). ``make_ensemble`` joins runs that share their training file
and split — their inputs may differ (another ``phase_inputs``, another ``hz_step``): each member
reads its own — into one checkpoint that ``crankcrack evaluate`` and ``diagnose`` read as they read
one run's:

- presence: the mean of the members' logits, then a temperature fitted to that mean on the
  validation split (learn.calibration.fit_temperature), as training fits one run's;
- depth: the mean of the members' quantiles (each member's own reported set: with
  ``depth_per_web`` that of the web it ranks first), then the split-conformal margin of the 90%
  interval fitted to them on validation;
- location: the mean of the members' web probabilities (its log stands for the logits).

The checkpoint holds every member's checkpoint whole (plain data, ``torch.load(weights_only=True)``),
so it stays valid if the member folders go; beside it, the split (``split.npz``, the members'),
which evaluate needs. The alarm threshold is set by evaluate from the validation split as for a
single run.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from simulate.atomic import output_folder, written_whole
from simulate.errors import InputError
from simulate.numerics import numerics_report

from .calibration import conformal_margin, depth_estimates, fit_temperature
from .data import (CRANK_REFERENCED, Normalizer, dataset_hash, load_split, model_inputs, read_features, read_table,
                   split_digest, uses_phases, write_split)
from .metrics import alarm_threshold, metric_set
from .model import CrackNet
from .train import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, checkpoint_inputs, model_from_checkpoint, predict, read_checkpoint

ENSEMBLE_KIND = "ensemble"
# What members must agree on to be one model: the data they were fitted to and what they read and say.
SHARED_KEYS = ("dataset_sha256", "dataset_schema_version", "dataset_path", "channels", "half_orders",
               "band_max_hz", "band_min_lines", "web_elements")
SUMMARY_KEYS = ("presence_auc_depth_ge_10pct", "pod_a90_95_pct", "depth_mae_pct", "location_top1_depth_ge_20pct",
                "ece", "depth_interval_coverage_90")


@dataclass(frozen=True)
class Member:
    """One trained run: its network, checkpoint data, input options and normalisation."""
    model: CrackNet
    ckpt: dict
    inputs: dict
    normalizer: Normalizer

    def input_key(self) -> tuple:
        """Members with equal keys read equal inputs from a file (read once for all of them)."""
        i = self.inputs
        return (i["relative"], None if i["table"] is None else i["table"].sha256, i["absolute"], i["hz_step"], i["phases"])


@dataclass(frozen=True)
class Predictor:
    """What `evaluate` and `diagnose` score: one run, or an ensemble of runs on one split. ``ckpt``
    is the top-level checkpoint: the data and outputs shared by the members, and the calibration
    (``temperature``, ``depth_interval_margin``) of the mean outputs."""
    members: tuple[Member, ...]
    ckpt: dict

    @property
    def phases(self) -> set[str]:
        return {m.inputs["phases"] for m in self.members}

    @property
    def absolute_lines(self) -> bool:
        """Whether the first input rows are the plain log lines for every member (the baselines' input)."""
        return len({m.input_key() for m in self.members}) == 1 and self.members[0].inputs["absolute"]

    def record_needs(self) -> dict:
        """What a measured record must give: line phases, and whether from its first whole cycles (a
        record that starts at cycle angle 0, for crank-angle phases) — learn.diagnose.measured_lines's
        ``with_phases`` and ``from_start``."""
        return {"with_phases": any(uses_phases(mode) for mode in self.phases),
                "from_start": any(mode in CRANK_REFERENCED for mode in self.phases)}

    def outputs_from_file(self, path, rows: np.ndarray, rpm: np.ndarray, features: dict | None = None) -> dict:
        """Raw outputs (presence logit, depth quantiles, location scores) of the file rows ``rows``
        (their reported speeds ``rpm``). ``features``: inputs already read, by :meth:`Member.input_key`."""
        features = {} if features is None else features
        outs = []
        for m in self.members:
            key = m.input_key()
            if key not in features:
                features[key] = read_features(path, rows, **m.inputs)
            outs.append(predict(m.model, *m.normalizer.apply(features[key], rpm)))
        return mean_outputs(outs)

    def outputs_from_lines(self, lines: np.ndarray, phases: np.ndarray | None, rpm: float) -> dict:
        """Raw outputs of one record's lines (c, K) and, where a member reads them, phases (c, K)."""
        r = np.array([rpm], float)
        outs = []
        for m in self.members:
            x = model_inputs(lines[None], rpm=r, **m.inputs, line_phases=None if phases is None else phases[None])
            outs.append(predict(m.model, *m.normalizer.apply(x, r)))
        return mean_outputs(outs)


def mean_outputs(outs: list[dict]) -> dict:
    """The members' outputs as one model's: mean logit, mean depth quantiles, and as location scores
    the log of the mean web probabilities (one member: its own outputs, unchanged)."""
    if len(outs) == 1:
        return outs[0]
    from scipy.special import softmax

    return {"presence": np.mean([o["presence"] for o in outs], axis=0),
            "depth": np.mean([o["depth"] for o in outs], axis=0),
            "location": np.log(np.mean([softmax(o["location"], axis=1) for o in outs], axis=0))}


def _member(ckpt: dict, path) -> Member:
    return Member(model_from_checkpoint(ckpt, path), ckpt, checkpoint_inputs(ckpt, path),
                  Normalizer.from_state(ckpt["normalizer"]))


def load_predictor(path: str | Path) -> Predictor:
    """A `crankcrack train` or `crankcrack ensemble` checkpoint as a :class:`Predictor`."""
    ckpt = read_checkpoint(path)
    if ckpt.get("kind") == ENSEMBLE_KIND:
        return Predictor(tuple(_member(m, path) for m in ckpt["members"]), ckpt)
    return Predictor((_member(ckpt, path),), ckpt)


def _differs(a, b) -> bool:
    return a != b and not (isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b))


def make_ensemble(runs: list[str | Path], out_dir: str | Path, progress: bool = True) -> dict:
    """Join the `crankcrack train` runs ``runs`` (folders with model.pt and split.npz, one training
    file and split) into ``out_dir/model.pt`` + ``split.npz``; return a summary with each member's
    and the ensemble's validation figures."""
    started = time.perf_counter()
    output_folder(out_dir, make=False)  # before the members are read and scored

    def say(msg):
        if progress:
            print(f"[{time.perf_counter() - started:5.0f} s] {msg}", file=sys.stderr, flush=True)

    # A run is its folder; RUN/model.pt names the same run (what `evaluate --model` takes).
    runs = [Path(r).parent if Path(r).name == "model.pt" and Path(r).is_file() else Path(r) for r in runs]
    if len(runs) < 2:
        raise InputError(f"runs: an ensemble needs at least two runs (got {len(runs)})")
    if len(set(r.resolve() for r in runs)) != len(runs):
        raise InputError("runs: a run is named twice (each member must be another run)")
    members, splits = [], []
    for run in runs:
        model_path, split_path = run / "model.pt", run / "split.npz"
        if not model_path.is_file() or not split_path.is_file():
            raise InputError(f"runs: {run} has no model.pt and split.npz (a `crankcrack train` output folder)")
        ckpt = read_checkpoint(model_path)
        if ckpt.get("kind") == ENSEMBLE_KIND:
            raise InputError(f"runs: {run} is itself an ensemble; name its member runs instead")
        members.append(_member(ckpt, model_path))
        splits.append(load_split(model_path, ckpt))
    first = members[0].ckpt
    for run, m, split in zip(runs[1:], members[1:], splits[1:]):
        for key in SHARED_KEYS:
            if _differs(m.ckpt.get(key), first.get(key)):
                raise InputError(f"runs: {run} differs from {runs[0]} in its {key} ({m.ckpt.get(key)} against "
                                 f"{first.get(key)}): members must be trained on one file")
        for part in ("train", "validation", "test"):
            if not np.array_equal(split[part], splits[0][part]):
                raise InputError(f"runs: {run} has another {part} split than {runs[0]} (train members with "
                                 "the same --seed and fractions; --init-seed sets them apart)")
    data = Path(first["dataset_path"])
    if not data.is_file() or dataset_hash(data) != first["dataset_sha256"]:
        raise InputError(f"{data}: the members' training data is missing or changed since training "
                         "(the ensemble is calibrated on its validation split)")
    table = read_table(data)
    pos_of = {row: i for i, row in enumerate(table.index)}
    va = np.array([pos_of[r] for r in splits[0]["validation"]])
    rows, rpm, cracked, depth, web = (table.index[va], table.rpm[va], table.cracked[va], table.depth[va],
                                      table.web[va])
    say(f"ensemble: {len(members)} runs, calibrated on {va.size} validation simulations of {data.name}")
    features: dict = {}
    single = [Predictor((m,), m.ckpt).outputs_from_file(data, rows, rpm, features) for m in members]
    mean = mean_outputs(single)
    temperature = fit_temperature(mean["presence"], cracked)
    margin = conformal_margin(mean["depth"][cracked, 0], mean["depth"][cracked, 2], depth[cracked])

    def figures(out, calibration):
        """In-sample validation figures (its own threshold, temperature and margin), as
        benchmarks/model_metrics.py --validation prints them."""
        from scipy.special import expit

        z = out["presence"]
        median, low, high = depth_estimates(out["depth"], calibration[1])
        m = metric_set(cracked, depth, z, z > alarm_threshold(z[~cracked]), expit(z / calibration[0]), median,
                       (low, high), out["location"].argmax(1), web, np.random.default_rng(1), 50)
        return {k: m[k] for k in SUMMARY_KEYS}

    summary = {"model": str(Path(out_dir) / "model.pt"), "validation": int(va.size),
               "members": [{"run": str(run), **figures(o, (m.ckpt["temperature"], m.ckpt["depth_interval_margin"]))}
                           for run, o, m in zip(runs, single, members)],
               "ensemble": figures(mean, (temperature, margin)), "temperature": temperature, "depth_interval_margin": margin}
    rpm_ranges = np.array([m.ckpt.get("training_rpm", [np.nan, np.nan]) for m in members], float)
    checkpoint = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "kind": ENSEMBLE_KIND,
                  "members": [m.ckpt for m in members], "member_runs": [str(r.resolve()) for r in runs],
                  **{key: first.get(key) for key in SHARED_KEYS},
                  "temperature": temperature, "depth_interval_margin": margin,
                  "training_rpm": None if np.isnan(rpm_ranges).any()
                  else [float(rpm_ranges[:, 0].min()), float(rpm_ranges[:, 1].max())],
                  "validation_figures": summary, "numerics": numerics_report(),
                  "split_sha256": split_digest(splits[0])}
    out_dir = output_folder(out_dir)
    # The split first, model.pt last, each written beside and moved into place: a killed run never
    # leaves a model.pt that looks complete, nor one beside another run's split (the digest).
    write_split(out_dir / "split.npz", splits[0])
    with written_whole(out_dir / "model.pt") as partial:
        torch.save(checkpoint, partial)
    say(f"ensemble: done in {time.perf_counter() - started:.0f} s → {out_dir / 'model.pt'}")
    return summary
