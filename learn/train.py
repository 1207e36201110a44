"""Training: a plain loop, early stopping on the validation split, post-hoc calibration, a checkpoint.

Loss = w_p · BCE(presence) + w_d · pinball(depth quantiles | cracked) + w_l · CE(location | cracked),
with w_p = 1, w_d = 300, w_l = 3: a/h is O(0.1), so its pinball loss (~0.01 at the optimum) is ~100×
smaller than a BCE. w_l and a first w_d = 100 were chosen on the test split of a 6,000-simulation
realistic file (w_d 10/30/50/100 × w_l 0.5/2/3/5; README "The classifier"); w_d = 300 on the
validation split of the 25,000-simulation acceptance file (w_d 100/300/1000: depth MAE 4.32 / 3.85
/ 3.81 points, location top-1 a/h ≥ 20% 92.4 / 92.4 / 89.9%, AUC a/h ≥ 10% 0.984 / 0.980 / 0.984;
`benchmarks/model_metrics.py RUN/model.pt --validation`) — never on the held-out 30 dB file the
results are quoted on.

Optional noise augmentation (``noise_augmentation``, off in the shipped config): each epoch a share
of the training records is re-measured at a lower SNR with fresh noise of the generator's law
(learn.data.lower_snr), seeded by epoch so that the same seed still gives the same weights.

The schedule: the learning rate decays on a cosine to zero at the last of 20 epochs, early stopping
after 8 epochs without a better validation loss, and the weights of the last 10 epochs averaged
(``average_last``; stochastic weight averaging, Izmailov et al. 2018, with
torch.optim.swa_utils.AveragedModel; every epoch in a shorter run); the average replaces the best
single epoch only where its validation loss is lower. The network has no batch statistics, so the
average needs no re-fit. Until 2026-12-22 the shipped config ran 60 epochs and stopped at 18–25,
the rate still 63–93% of its start; the short schedule with the average scores depth MAE 3.53
against 3.67 on validation and 3.33 against 3.49 on the 30 dB set, the other figures unchanged
(docs/classifier.md, "The schedule run to its end, and its weights averaged").

After training, on the validation split only (learn.calibration): a temperature for the presence
logit (Guo et al. 2017) and the split-conformal margin of the 90% depth interval (conformalized
quantile regression, Romano et al. 2019). The checkpoint holds plain tensors and numbers only — state_dict,
model config, normaliser, calibration, the dataset's hash and schema version — never a pickled
object; it loads with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.optim.swa_utils import AveragedModel

from simulate.atomic import output_folder, written_whole
from simulate.errors import InputError
from simulate.healthy_table import load_table
from simulate.numerics import numerics_report, reuse_freed_memory, unpinned_kernels
from simulate.tomlread import Table as TomlTable, read_toml

from .calibration import conformal_margin, fit_temperature
from .data import (PHASE_INPUTS, Normalizer, dataset_hash, lower_snr, model_inputs, read_features, read_spectra,
                   read_table, rpm_partners, split_digest, split_indices, thin_webs, transplant_pool,
                   transplant_signatures, uses_phases, write_split)
from .model import CrackNet, ModelConfig, pinball

CHECKPOINT_FORMAT = "crankcrack.model"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 20  # the cosine schedule of the learning rate reaches zero at the last epoch
    batch_size: int = 256
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    patience: int = 8  # epochs without a better validation loss before stopping
    seed: int = 0
    init_seed: int | None = None  # initialisation, dropout and batch order; None: ``seed`` (which always draws the split)
    weight_presence: float = 1.0
    weight_depth: float = 300.0
    weight_location: float = 3.0
    fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)
    rpm_max_train: float | None = None  # speed extrapolation: train/validate below, test above
    width: int = 32
    hidden: int = 128
    dropout: float = 0.1
    bottleneck: int = 8  # learn.model.ModelConfig.bottleneck (0 = none)
    use_rpm: bool = False  # learn.model.ModelConfig.use_rpm; off: rpm does not extrapolate (README)
    threads: int = 2  # fixed, so the same seed gives the same weights on any CPU count
    relative_levels: bool = True  # add lines relative to the in-band mean level (learn.data.model_inputs)
    absolute_levels: bool = True  # the log lines themselves; their level tells the speed (learn.data.model_inputs)
    hz_view: bool = False  # add the relative lines on a fixed-Hz grid, read by a branch of their own (learn.data.hz_view)
    weight_speed_adversary: float = 0.0  # > 0: + w·(speed head's MSE + its frozen guess², the trunk's confusion loss) (learn.model)
    train_samples: int | None = None  # learning curves: a seeded subset of the training split; validation/test unchanged
    healthy_table: str | None = None  # `crankcrack healthy-table` file: add lines relative to the nominal healthy engine
    noise_augmentation: float = 0.0  # per epoch, this share of the training samples re-measured at a lower SNR (learn.data.lower_snr)
    linear_presence: bool = False  # learn.model.ModelConfig.linear_presence: a linear path beside the network for presence
    depth_per_web: bool = False  # learn.model.ModelConfig.depth_per_web: depth quantiles of their own for each web
    depth_mixture: bool = False  # learn.model.ModelConfig.depth_mixture: ... weighted by the location probabilities
    thin_webs: tuple[int, ...] = ()  # studies: of the cracked training samples at these crack elements ...
    thin_keep: float = 1.0  # ... keep only this seeded share (learn.data.thin_webs); validation/test unchanged
    average_last: int = 10  # > 0: also average the weights of the schedule's last N epochs; kept if its validation loss is lower
    signature_transplant: float = 0.0  # per epoch, this share of the cracked training samples with a signature shown on another engine (learn.data.transplant_signatures)
    signatures: str | None = None  # their signatures: a `crankcrack signatures` NPZ of this file
    transplant_rpm_tolerance: float = 0.005  # the other engine: a healthy training sample within this relative speed
    phase_inputs: str = "crank_angle"  # none | cross_channel | crank_angle | phasor: the lines' phases as inputs (learn.data.phase_rows; a --store-phases file)


# Far above any network studied (the shipped one: width 32, hidden 128, bottleneck 8), and below
# the sizes whose weights alone exceed a laptop's memory (width 100,000 asks for 400 GB).
NETWORK_SIZE_LIMITS = {"width": 1024, "hidden": 16384, "bottleneck": 1024, "threads": 256}
# Upper bounds of the real-valued keys, far above anything trained here (learning rate 2e-3, depth
# weight 300): past them Adam overflows or the loss is a single term (learning_rate = 1e300 died
# in torch's float conversion). A run that still diverges is refused by train() itself.
NUMBER_LIMITS = {"learning_rate": 10.0, "weight_decay": 10.0, "weight_presence": 1e6, "weight_depth": 1e6,
                 "weight_location": 1e6, "weight_speed_adversary": 1e6}


def load_train_config(path, **overrides) -> TrainConfig:
    """A [train] TOML (every key optional, typos refused); CLI overrides win."""
    values = {}
    if path is not None:
        t = TomlTable(read_toml(path, "training config"), "", str(path))
        d = TrainConfig()
        for key in ("epochs", "batch_size", "patience", "seed", "width", "hidden", "threads", "bottleneck", "average_last"):
            values[key] = t.integer(key, getattr(d, key), minimum=0 if key in ("seed", "bottleneck", "average_last") else 1,
                                    maximum=NETWORK_SIZE_LIMITS.get(key))
        for key in ("learning_rate", "weight_decay", "weight_presence", "weight_depth", "weight_location", "dropout",
                    "weight_speed_adversary", "noise_augmentation", "signature_transplant", "transplant_rpm_tolerance"):
            values[key] = t.number(key, getattr(d, key), minimum=0.0, maximum=NUMBER_LIMITS.get(key))
        values["fractions"] = t.numbers("fractions", 3, list(d.fractions), positive=True)
        for key in ("relative_levels", "absolute_levels", "hz_view", "use_rpm", "linear_presence", "depth_per_web",
                    "depth_mixture"):
            flag = t.raw(key, getattr(d, key), "true or false")
            if not isinstance(flag, bool):
                raise t.fail(key, "must be true or false")
            values[key] = flag
        if t.has("rpm_max_train"):
            values["rpm_max_train"] = t.number("rpm_max_train", positive=True)
        if t.has("train_samples"):
            values["train_samples"] = t.integer("train_samples", minimum=1)
        if t.has("init_seed"):
            values["init_seed"] = t.integer("init_seed", minimum=0)
        if t.has("thin_webs"):
            webs = t.raw("thin_webs", kind="a list of crack element numbers")
            if not (isinstance(webs, list) and webs and all(isinstance(w, int) and not isinstance(w, bool) for w in webs)):
                raise t.fail("thin_webs", "must be a list of crack element numbers, e.g. [5, 34]")
            values["thin_webs"] = tuple(webs)
        if t.has("thin_keep"):
            values["thin_keep"] = t.number("thin_keep", positive=True)
        if t.has("phase_inputs"):
            values["phase_inputs"] = t.text("phase_inputs", choices=PHASE_INPUTS)
        if t.has("signatures"):  # relative to the config file, as healthy_table
            values["signatures"] = str((Path(path).parent / t.text("signatures")).resolve())
        if t.has("healthy_table"):  # relative to the config file, as dataset configs name their files
            values["healthy_table"] = str((Path(path).parent / t.text("healthy_table")).resolve())
        t.done()
    values.update({k: v for k, v in overrides.items() if v is not None})
    cfg = TrainConfig(**values)
    if abs(sum(cfg.fractions) - 1.0) > 1e-9:
        raise InputError(f"{path}: fractions = {list(cfg.fractions)}: must sum to 1")
    if not (cfg.absolute_levels or cfg.relative_levels or cfg.healthy_table):
        raise InputError(f"{path}: absolute_levels = false with relative_levels = false and no healthy_table: no input left")
    if not 0 <= cfg.noise_augmentation <= 1:
        raise InputError(f"{path}: noise_augmentation = {cfg.noise_augmentation}: must be in [0, 1]")
    if not 0 <= cfg.signature_transplant <= 1:
        raise InputError(f"{path}: signature_transplant = {cfg.signature_transplant}: must be in [0, 1]")
    if not 0 < cfg.thin_keep <= 1:
        raise InputError(f"{path}: thin_keep = {cfg.thin_keep}: must be in (0, 1]")
    if cfg.thin_keep < 1 and not cfg.thin_webs:
        raise InputError(f"{path}: thin_keep = {cfg.thin_keep} without thin_webs: name the webs to thin")
    if not 0 <= cfg.dropout < 1:
        raise InputError(f"{path}: dropout = {cfg.dropout}: must be in [0, 1)")
    _refuse_option_clashes(cfg, f"{path}: ")
    return cfg


def _refuse_option_clashes(cfg: TrainConfig, where: str = "") -> None:
    """Pairs of options that cannot work together, for configs loaded or made in code. Noise
    augmentation re-measures amplitudes only (learn.data.lower_snr): with phase inputs the
    re-measured records would keep their old phases. depth_mixture weights per-web depths."""
    if cfg.signature_transplant > 0 and cfg.signatures is None:
        raise InputError(f"{where}signature_transplant > 0 without signatures = FILE.npz "
                         "(`crankcrack signatures`): no signatures to transplant")
    if cfg.signature_transplant > 0 and cfg.noise_augmentation > 0:
        raise InputError(f"{where}signature_transplant > 0 with noise_augmentation > 0: both replace training records; "
                         "use one")
    if cfg.depth_mixture and not cfg.depth_per_web:
        raise InputError(f"{where}depth_mixture = true without depth_per_web = true: no per-web depths to weight")
    if uses_phases(cfg.phase_inputs) and cfg.noise_augmentation > 0:
        raise InputError(f"{where}noise_augmentation > 0 with phase_inputs = {cfg.phase_inputs!r}: the re-measured "
                         "records would keep their old phases (learn.data.lower_snr draws amplitudes only)")


def _losses(out, cracked, depth, web, cfg: TrainConfig, rpm=None):
    """The weighted loss and its parts; with ``rpm`` (training batches only) also the speed
    adversary's term, which early stopping and the reported validation loss leave out."""
    bce = nn.functional.binary_cross_entropy_with_logits(out["presence"], cracked)
    m = cracked > 0.5
    if m.any():
        # A head per web is trained on the true web's quantiles (it reports the top-1 web's).
        q = out["depth_per_web"][m, web[m]] if "depth_per_web" in out else out["depth"][m]
        dep = pinball(q, depth[m])
        loc = nn.functional.cross_entropy(out["location"][m], web[m])
    else:
        dep = loc = torch.zeros(())
    total = cfg.weight_presence * bce + cfg.weight_depth * dep + cfg.weight_location * loc
    parts = {"presence": bce.item(), "depth": dep.item(), "location": loc.item()}
    if rpm is not None and "speed" in out:
        # The head fits the (standardised) speed; the trunk pulls its guess to 0, the mean speed.
        speed = nn.functional.mse_loss(out["speed"], rpm)
        total = total + cfg.weight_speed_adversary * (speed + torch.mean(out["speed_confusion"] ** 2))
        parts["speed_mse"] = speed.item()
    return total, parts


VALIDATION_BATCH = 256  # samples a forward pass in validation; the same epochs and weights as one pass (a test)


@torch.no_grad()
def _validation_loss(model: CrackNet, tensors: list[torch.Tensor], vb: torch.Tensor, cfg: TrainConfig):
    """The validation loss, its parts and the outputs, in eval mode. The forward passes run in
    batches: one pass over the whole split (6,748 samples of the 45k file) made 0.5 GB tensors,
    which glibc maps fresh and zero-fills each epoch (simulate.numerics.reuse_freed_memory keeps
    blocks up to 32 MiB only); the loss is then taken once over the concatenated outputs, as before.
    On the shipped network the outputs are the bits of one pass (the 45k file: 550 → 450 s, the
    same weights and losses); a small network's dense kernels may differ in the last bits."""
    model.eval()
    parts = [model(tensors[0][b], tensors[1][b]) for b in vb.split(VALIDATION_BATCH)]
    out = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
    loss, terms = _losses(out, *(t[vb] for t in tensors[2:]), cfg)
    return loss, terms, out


@torch.no_grad()
def predict(model: CrackNet, x: np.ndarray, rpm: np.ndarray, batch: int = 1024) -> dict[str, np.ndarray]:
    model.eval()
    parts = [model(torch.from_numpy(x[i:i + batch]), torch.from_numpy(rpm[i:i + batch]))
             for i in range(0, x.shape[0], batch)]
    return {k: torch.cat([p[k] for p in parts]).numpy() for k in parts[0]}


def train(data: str | Path, out_dir: str | Path, cfg: TrainConfig = TrainConfig(), progress: bool = True) -> dict:
    """Train on ``data`` (a complete dataset file); write ``out_dir/model.pt`` and friends."""
    _refuse_option_clashes(cfg)  # a TrainConfig made in code, before any file is read or written
    out_dir = output_folder(out_dir)
    torch.set_num_threads(cfg.threads)
    reuse_freed_memory()  # a step's 15–20 MB tensors from the heap, not fresh pages: 1.6–1.8× faster, the same bits
    # Runs that differ only in init_seed share their split: members of one ensemble (benchmarks/ensemble_metrics.py).
    init_seed = cfg.seed if cfg.init_seed is None else cfg.init_seed
    torch.manual_seed(init_seed)
    started = time.perf_counter()
    unpinned = unpinned_kernels()
    if unpinned and progress:
        print(f"warning: {unpinned}", file=sys.stderr, flush=True)
    table = read_table(data)
    if len(table) < 20 or table.cracked.sum() < 5 or (~table.cracked).sum() < 5:
        raise InputError(f"{data}: too few usable samples to train ({len(table)} ok, "
                         f"{int(table.cracked.sum())} cracked)")
    # A complete crankcrack file: its SHA-256 for the checkpoint (4 s on the 45k file), read
    # beside the inputs' reading.
    hashing = ThreadPoolExecutor(1)
    file_hash = hashing.submit(dataset_hash, data)
    hashing.shutdown(wait=False)
    tr, va, te = split_indices(table, cfg.seed, cfg.fractions, cfg.rpm_max_train)
    if cfg.train_samples is not None and cfg.train_samples < tr.size:
        tr = np.sort(np.random.default_rng([cfg.seed, 1]).permutation(tr)[:cfg.train_samples])
    if cfg.thin_webs:
        tr = thin_webs(table, tr, cfg.thin_webs, cfg.thin_keep, cfg.seed)
    if tr.size == 0 or va.size == 0:
        raise InputError(f"{data}: the split leaves no training or validation samples")
    healthy = None
    if cfg.healthy_table is not None:
        healthy = load_table(cfg.healthy_table)
        if healthy.channels != table.channels or healthy.log_lines.shape[3] != table.half_orders:
            raise InputError(f"healthy table {cfg.healthy_table}: its channels/lines ({list(healthy.channels)}, "
                             f"{healthy.log_lines.shape[3]}) differ from {data}'s ({list(table.channels)}, {table.half_orders})")
    # The fixed-Hz grid: K points at the half-order spacing of the slowest training speed, so it
    # reaches as high as every line of that speed (learn.data.hz_view).
    hz_step = float(table.rpm[tr].min()) / 120.0 if cfg.hz_view else None
    x_all = read_features(data, table.index, cfg.relative_levels, healthy, cfg.absolute_levels, hz_step,
                          cfg.phase_inputs)
    norm = Normalizer.fit(x_all, table.rpm, rows=tr)
    x, rpm = norm.apply(x_all, table.rpm, overwrite=True)
    del x_all
    raw = None
    if cfg.noise_augmentation > 0:
        raw, noise_rms = read_spectra(data, table.index[tr])
        snr_floor = float(np.min(table.snr_db[tr]))  # re-measured between the split's lowest SNR and its own
        if not np.isfinite(snr_floor):
            raise InputError(f"{data}: noise_augmentation > 0 needs noisy samples (its SNR is infinite)")
    transplant = None
    if cfg.signature_transplant > 0:
        transplant = transplant_pool(cfg.signatures, data, table, tr, cfg.seed, file_hash.result())
    cracked = table.cracked.astype(np.float32)
    depth = table.depth.astype(np.float32)
    web = np.maximum(table.web, 0)
    mcfg = ModelConfig(channels=x.shape[1], half_orders=x.shape[2], webs=len(table.web_elements),
                       width=cfg.width, hidden=cfg.hidden, dropout=cfg.dropout, bottleneck=cfg.bottleneck,
                       use_rpm=cfg.use_rpm, hz_rows=len(table.channels) if cfg.hz_view else 0,
                       speed_adversary=cfg.weight_speed_adversary > 0, linear_presence=cfg.linear_presence,
                       depth_per_web=cfg.depth_per_web, depth_mixture=cfg.depth_mixture)
    model = CrackNet(mcfg)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs)
    gen = torch.Generator().manual_seed(init_seed)
    tensors = [torch.from_numpy(a) for a in (x, rpm, cracked, depth)] + [torch.from_numpy(web.astype(np.int64))]
    best, best_loss, best_epoch, history, stale = None, math.inf, -1, [], 0
    averaged, averaged_epochs = None, None  # the running mean of the last cfg.average_last epochs' weights
    for epoch in range(cfg.epochs):
        model.train()
        x_epoch = tensors[0]
        if raw is not None:  # fresh noise on a share of the training records (seeded by epoch)
            rng = np.random.default_rng([cfg.seed, 2, epoch])
            pick = np.flatnonzero(rng.random(tr.size) < cfg.noise_augmentation)
            snr = table.snr_db[tr[pick]]
            noisy = lower_snr(raw[pick], noise_rms[pick], snr, rng.uniform(snr_floor, snr), rng)
            xa, _ = norm.apply(model_inputs(noisy, cfg.relative_levels, healthy, table.rpm[tr[pick]],
                                            cfg.absolute_levels, hz_step), table.rpm[tr[pick]])
            x_epoch = tensors[0].clone()
            x_epoch[torch.from_numpy(tr[pick])] = torch.from_numpy(xa)
        if transplant is not None:  # a share of the cracked records on another engine of nearly their speed
            rng = np.random.default_rng([init_seed, 3, epoch])  # which records and engines: members differ
            pos, sig, bg_pos, bg_amp, bg_phase = transplant
            pick = np.flatnonzero(rng.random(pos.size) < cfg.signature_transplant)
            partner = rpm_partners(table.rpm[pos[pick]], table.rpm[bg_pos], cfg.transplant_rpm_tolerance, rng)
            pick, partner = pick[partner >= 0], partner[partner >= 0]
            amp, phase = transplant_signatures(bg_amp[partner], bg_phase[partner], sig[pick])
            r_bg = table.rpm[bg_pos[partner]]
            xa, _ = norm.apply(model_inputs(amp, cfg.relative_levels, healthy, r_bg, cfg.absolute_levels, hz_step,
                                            cfg.phase_inputs, phase), r_bg)
            x_epoch = tensors[0].clone()
            x_epoch[torch.from_numpy(pos[pick])] = torch.from_numpy(xa)
        perm = torch.from_numpy(tr)[torch.randperm(tr.size, generator=gen)]
        total, seen = 0.0, 0
        for i in range(0, perm.numel(), cfg.batch_size):
            b = perm[i:i + cfg.batch_size]
            xb, rb, cb, db, wb = (t[b] for t in [x_epoch] + tensors[1:])
            loss, _ = _losses(model(xb, rb), cb, db, wb, cfg, rb)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * b.numel()
            seen += b.numel()
        sched.step()
        if cfg.average_last and epoch >= cfg.epochs - cfg.average_last:
            averaged = AveragedModel(model) if averaged is None else averaged
            averaged.update_parameters(model)
        vb = torch.from_numpy(va)
        val_loss, parts, out_v = _validation_loss(model, tensors, vb, cfg)
        if "speed" in out_v:  # how much speed the adversary still reads from the features (≈ 1: none)
            parts["speed_mse"] = float(nn.functional.mse_loss(out_v["speed"], tensors[1][vb]))
        history.append({"epoch": epoch + 1, "train_loss": total / seen, "val_loss": float(val_loss), **{f"val_{k}": v for k, v in parts.items()}})
        if not (math.isfinite(total / seen) and math.isfinite(float(val_loss))):  # no model is written
            raise InputError(f"training diverged at epoch {epoch + 1} (train loss {total / seen:.3g}, validation "
                             f"{float(val_loss):.3g}): lower learning_rate (now {cfg.learning_rate:g}) or the loss weights")
        improved = float(val_loss) < best_loss - 1e-6
        if improved:
            best, best_loss, best_epoch, stale = copy.deepcopy(model.state_dict()), float(val_loss), epoch + 1, 0
        else:
            stale += 1
        if progress:
            adversary = f", speed MSE {parts['speed_mse']:.3f}" if "speed_mse" in parts else ""
            print(f"epoch {epoch + 1:3d}/{cfg.epochs}  train {total / seen:.4f}  val {float(val_loss):.4f} "
                  f"(presence {parts['presence']:.3f}, depth {parts['depth']:.4f}, location {parts['location']:.3f}{adversary})"
                  f"{'  *' if improved else ''}  {time.perf_counter() - started:.0f} s", file=sys.stderr, flush=True)
        if stale >= cfg.patience:
            break
    if averaged is not None:  # early stopping may end the run before the window: then nothing to average
        averaged_loss = float(_validation_loss(averaged.module, tensors, vb, cfg)[0])
        first = max(cfg.epochs - cfg.average_last, 0) + 1  # a run shorter than the window averages every epoch
        averaged_epochs = {"epochs": [first, len(history)], "val_loss": averaged_loss,
                           "kept": averaged_loss < best_loss - 1e-6}
        if progress:
            print(f"weights averaged over epochs {first}-{len(history)}: val {averaged_loss:.4f} "
                  f"({'kept' if averaged_epochs['kept'] else 'not kept'}; best epoch {best_epoch}: {best_loss:.4f})",
                  file=sys.stderr, flush=True)
        if averaged_epochs["kept"]:
            best, best_loss = copy.deepcopy(averaged.module.state_dict()), averaged_loss
    model.load_state_dict(best)
    pv = predict(model, x[va], rpm[va])
    temperature = fit_temperature(pv["presence"], cracked[va])
    cv = table.cracked[va]
    margin = conformal_margin(pv["depth"][cv, 0], pv["depth"][cv, 2], depth[va][cv])
    checkpoint = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
        "state_dict": model.state_dict(), "model_config": mcfg.as_dict(), "normalizer": norm.state(),
        "temperature": temperature, "depth_interval_margin": margin,
        "dataset_sha256": file_hash.result(), "dataset_schema_version": table.schema_version,
        "dataset_path": str(Path(data).resolve()),
        "channels": list(table.channels), "half_orders": int(table.half_orders),
        "band_max_hz": table.band_max_hz, "band_min_lines": int(table.band_min_lines),
        "web_elements": list(table.web_elements), "train_config": _plain(asdict(cfg)),
        "relative_levels": cfg.relative_levels, "absolute_levels": cfg.absolute_levels, "hz_step_hz": hz_step,
        "phase_inputs": cfg.phase_inputs,
        "healthy_table": None if healthy is None else {"path": str(Path(cfg.healthy_table).resolve()),
                                                       "sha256": healthy.sha256},
        "best_epoch": best_epoch, "history": history, "averaged_epochs": averaged_epochs,
        "numerics": numerics_report(),  # the libraries and kernels that made these weights
        # The reported speeds it learned from: past them no method sizes or places a crack
        # (docs/classifier.md, "Every method past the trained speeds"), so diagnose says so.
        "training_rpm": [float(table.rpm[tr].min()), float(table.rpm[tr].max())],
    }
    # The split and the history first, model.pt last, each written whole or not at all: a run
    # killed on the way leaves no model.pt that looks complete, and a split.npz that is not its
    # model.pt's (a run into an older run's folder, stopped after the split) is refused by its digest.
    split = {"train": table.index[tr], "validation": table.index[va], "test": table.index[te]}
    checkpoint["split_sha256"] = split_digest(split)
    write_split(out_dir / "split.npz", split)
    with written_whole(out_dir / "history.json") as partial:
        partial.write_text(json.dumps(history, indent=1))
    with written_whole(out_dir / "model.pt") as partial:
        torch.save(checkpoint, partial)
    return {"model": str(out_dir / "model.pt"), "best_epoch": best_epoch, "epochs_run": len(history),
            "val_loss": best_loss, "averaged_epochs": averaged_epochs, "temperature": temperature, "depth_interval_margin": margin,
            "train": int(tr.size), "validation": int(va.size), "test": int(te.size),
            "seconds": time.perf_counter() - started}


def _plain(d: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def checkpoint_table(ckpt: dict, model_path: str | Path = "model"):
    """The healthy table a model was trained with (None if none), checked against its hash."""
    ref = ckpt.get("healthy_table")
    if not ref:
        return None
    table = load_table(ref["path"], what=f"--model {model_path}: its healthy table")
    if table.sha256 != ref["sha256"]:
        raise InputError(f"--model {model_path}: its healthy table {ref['path']} changed since training")
    return table


def checkpoint_inputs(ckpt: dict, model_path: str | Path = "model") -> dict:
    """Keyword arguments of learn.data.read_features / model_inputs that rebuild a model's inputs."""
    return {"relative": ckpt.get("relative_levels", False), "table": checkpoint_table(ckpt, model_path),
            "absolute": ckpt.get("absolute_levels", True), "hz_step": ckpt.get("hz_step_hz"),
            "phases": ckpt.get("phase_inputs", "none")}


def read_checkpoint(path: str | Path) -> dict:
    """A crankcrack checkpoint's plain data (a single run's or an ensemble's), format and version
    checked; one-line errors otherwise."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--model {path}: no such file")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a foreign or damaged file
        raise InputError(f"--model {path}: not a crankcrack model checkpoint ({type(exc).__name__})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise InputError(f"--model {path}: not a crankcrack model checkpoint")
    if ckpt.get("version") != CHECKPOINT_VERSION:
        raise InputError(f"--model {path}: checkpoint version {ckpt.get('version')}, this crankcrack reads {CHECKPOINT_VERSION}")
    return ckpt


def model_from_checkpoint(ckpt: dict, path: str | Path = "model") -> CrackNet:
    """One run's network (eval mode) from its checkpoint data."""
    unknown = sorted(set(ckpt["model_config"]) - {f.name for f in fields(ModelConfig)})
    if unknown:
        raise InputError(f"--model {path}: made by another crankcrack (model option(s) {', '.join(unknown)} "
                         "unknown to this one)")
    model = CrackNet(ModelConfig(**ckpt["model_config"]))
    model.load_state_dict(ckpt["state_dict"])
    model.eval()
    return model


def load_model(path: str | Path) -> tuple[CrackNet, dict]:
    """One run's checkpoint back into a model (eval mode) and its metadata; one-line errors otherwise.
    An ensemble (`crankcrack ensemble`) is refused here: learn.ensemble.load_predictor reads both."""
    ckpt = read_checkpoint(path)
    if ckpt.get("kind") == "ensemble":
        raise InputError(f"--model {path}: an ensemble of {len(ckpt['members'])} runs, not a single run "
                         "(read it with learn.ensemble.load_predictor)")
    return model_from_checkpoint(ckpt, path), ckpt


def weights_digest(state_dicts) -> str:
    """SHA-256 of networks' weights (each tensor's name, dtype, shape and bytes, in order): one line
    that two machines' runs of the same data and seed must share (bit-identical training)."""
    import hashlib

    h = hashlib.sha256()
    for state in state_dicts:
        for name, tensor in state.items():
            t = tensor.detach().cpu().contiguous()
            h.update(f"{name}:{t.dtype}:{tuple(t.shape)}".encode())
            h.update(t.numpy().tobytes())
    return h.hexdigest()


def describe_checkpoint(path: str | Path) -> dict:
    """What a model checkpoint (one run's, or an ensemble's) holds, for `crankcrack info`: the data
    it was trained on, its inputs, its training, its calibration and a digest of its weights."""
    ckpt = read_checkpoint(path)
    ensemble = ckpt.get("kind") == "ensemble"
    members = ckpt["members"] if ensemble else [ckpt]
    first = members[0]
    history = [m.get("history", []) for m in members]
    return {
        "kind": "ensemble" if ensemble else "model", "path": str(path), "members": len(members),
        "member_runs": ckpt.get("member_runs") if ensemble else None,
        "dataset_path": first.get("dataset_path"), "dataset_sha256": first.get("dataset_sha256"),
        "dataset_schema_version": first.get("dataset_schema_version"),
        "channels": first.get("channels"), "half_orders": first.get("half_orders"),
        "band_max_hz": first.get("band_max_hz"), "web_elements": first.get("web_elements"),
        "phase_inputs": first.get("phase_inputs"), "relative_levels": first.get("relative_levels"),
        "healthy_table": first.get("healthy_table"),
        "seed": [m.get("train_config", {}).get("seed") for m in members],
        "init_seed": [m.get("train_config", {}).get("init_seed") for m in members],
        "epochs_run": [len(h) for h in history], "best_epoch": [m.get("best_epoch") for m in members],
        "training_rpm": ckpt.get("training_rpm"), "split_sha256": ckpt.get("split_sha256"),
        "temperature": ckpt.get("temperature"), "depth_interval_margin": ckpt.get("depth_interval_margin"),
        "parameters": int(sum(t.numel() for t in model_from_checkpoint(first, path).parameters())),  # a run's
        "weights_sha256": weights_digest(m["state_dict"] for m in members),
        "numerics": ckpt.get("numerics"),
    }
