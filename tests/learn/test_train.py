"""Training, checkpoints and evaluation (learn/train.py, evaluate.py) on a small learnable dataset."""

import dataclasses
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from learn.data import Normalizer, SpectraDataset, dataset_hash, read_features, read_table, split_indices
from learn.evaluate import evaluate
from learn.metrics import METRIC_KEYS
from learn.train import TrainConfig, load_model, load_train_config, predict, train
from simulate.cli import main
from simulate.errors import InputError
from simulate.generate import generate
from simulate.protocol import load_config

from .conftest import TINY


@pytest.fixture(scope="module")
def run(tiny_run):
    return tiny_run


def test_splits_are_by_simulation_stratified_and_speed_split_respects_rpm(learnable):
    t = read_table(learnable)
    tr, va, te = split_indices(t, 0)
    assert not (set(tr) & set(va) or set(tr) & set(te) or set(va) & set(te))
    assert len(tr) + len(va) + len(te) == len(t)
    for part in (tr, va, te):
        assert t.cracked[part].any() and (~t.cracked[part]).any()
    tr, va, te = split_indices(t, 0, rpm_max_train=1800.0)
    assert np.all(t.rpm[tr] <= 1800) and np.all(t.rpm[va] <= 1800) and np.all(t.rpm[te] > 1800)


def test_normaliser_of_a_band_fixed_in_hz_uses_the_samples_that_carry_each_line():
    # Lines above a sample's band are NaN (spectra.max_hz): each line's mean and std come from the
    # samples that carry it, and a missing line is standardised to 0 (the mean: no evidence).
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, (50, 2, 6)).astype(np.float32)
    x[:20, :, 4:] = np.nan  # the slow samples' band ends at line 4
    x[:, :, 5] = np.nan  # a line no sample carries
    norm = Normalizer.fit(x, np.linspace(600, 3000, 50))
    for c in range(2):
        for k in range(5):
            carried = x[:, c, k][~np.isnan(x[:, c, k])]
            assert norm.mean[c, k] == pytest.approx(carried.mean(), rel=1e-5)
            assert norm.std[c, k] == pytest.approx(carried.std(), rel=1e-5)
    assert np.all(norm.mean[:, 5] == 0) and np.all(norm.std[:, 5] == 1)
    z, _ = norm.apply(x, np.linspace(600, 3000, 50))
    assert np.all(np.isfinite(z)) and np.all(z[:20, :, 4:] == 0) and np.all(z[:, :, 5] == 0)


def test_lazy_dataset_equals_chunked_read_and_normaliser_uses_train_only(learnable):
    t = read_table(learnable)
    tr, va, _ = split_indices(t, 0)
    x = read_features(learnable, t.index)
    norm = Normalizer.fit(x[tr], t.rpm[tr])
    assert np.allclose(norm.mean, x[tr].mean(axis=0)) and not np.allclose(norm.mean, x.mean(axis=0))
    ds = SpectraDataset(t, va, norm)
    xn, rn = norm.apply(x[va], t.rpm[va])
    for i in (0, len(va) - 1):
        item = ds[i]
        assert np.allclose(item[0].numpy(), xn[i]) and float(item[1]) == pytest.approx(float(rn[i]))
        assert float(item[2]) == float(t.cracked[va[i]])
    loader = torch.utils.data.DataLoader(ds, batch_size=8, num_workers=2)  # file opened per worker
    batch = next(iter(loader))
    assert torch.allclose(batch[0], torch.from_numpy(xn[:8]))


def test_tiny_model_beats_chance_on_held_out_simulations(run, learnable):
    out, summary = run
    model, ckpt = load_model(out / "model.pt")
    t = read_table(learnable)
    split = np.load(out / "split.npz")
    pos = np.searchsorted(t.index, split["test"])
    x, r = Normalizer.from_state(ckpt["normalizer"]).apply(read_features(learnable, t.index[pos], ckpt.get("relative_levels", False)), t.rpm[pos])
    from sklearn.metrics import roc_auc_score

    auc = roc_auc_score(t.cracked[pos], predict(model, x, r)["presence"])
    assert auc > 0.85, auc  # chance is 0.5; the cracks are visible above k = 40 here
    assert ckpt["dataset_schema_version"] == 1 and len(ckpt["dataset_sha256"]) == 64
    assert set(ckpt) >= {"state_dict", "model_config", "normalizer", "temperature", "depth_interval_margin"}
    # The libraries and kernels that made the weights, as plain strings (weights_only loads them).
    assert ckpt["numerics"]["torch"] == str(torch.__version__)
    assert ckpt["numerics"]["torch_cpu_capability"] == str(torch.backends.cpu.get_cpu_capability())


def test_same_data_and_seed_give_identical_weights(run, learnable, tmp_path):
    again = train(learnable, tmp_path, TINY, progress=False)
    a = torch.load(run[0] / "model.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "model.pt", weights_only=True)["state_dict"]
    assert again["best_epoch"] == run[1]["best_epoch"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_the_heap_kept_for_reuse_changes_no_weight(learnable, tmp_path):
    """simulate.numerics.reuse_freed_memory changes where a training step's tensors come from, not
    one operation on them: a run with glibc's default malloc (the call made a no-op) and one with it
    end with the same bits. malloc's settings are per process, so each run has its own."""
    import platform
    import subprocess
    import sys

    script = ("import sys, torch, learn.train as t\n"
              "from simulate.numerics import reuse_freed_memory\n"
              "from tests.learn.conftest import TINY\n"
              "if sys.argv[3] == 'default': t.reuse_freed_memory = lambda: False\n"
              "else: print('applied', reuse_freed_memory())\n"
              "t.train(sys.argv[1], sys.argv[2], TINY, progress=False)\n")
    root = Path(__file__).resolve().parents[2]
    out = {}
    for mode in ("default", "reuse"):
        done = subprocess.run([sys.executable, "-c", script, str(learnable), str(tmp_path / mode), mode],
                              cwd=root, capture_output=True, text=True, check=True)
        out[mode] = done.stdout
    if platform.system() == "Linux" and platform.libc_ver()[0] == "glibc":
        assert "applied True" in out["reuse"]
    a = torch.load(tmp_path / "default" / "model.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "reuse" / "model.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_validation_in_batches_changes_no_training_step_and_no_choice(learnable, tmp_path, monkeypatch):
    """learn.train runs validation's forward passes in batches of VALIDATION_BATCH (memory) and
    takes the loss over the concatenated outputs. The training steps never see validation, so their
    losses are the same bits; a validation loss may differ from one pass over the split in its last
    bits (the dense kernels' blocking depends on the rows a call), far below early stopping's 1e-6,
    so the same epochs are chosen and the same weights kept."""
    import learn.train as t

    cfg = dataclasses.replace(TINY, epochs=6, average_last=3, width=8, hidden=16)
    runs, hist, ckpt = {}, {}, {}
    for batch in (10**9, 7, 3):  # one pass; then batches that leave a short last one
        monkeypatch.setattr(t, "VALIDATION_BATCH", batch)
        runs[batch] = train(learnable, tmp_path / str(batch), cfg, progress=False)
        hist[batch] = json.loads((tmp_path / str(batch) / "history.json").read_text())
        ckpt[batch] = torch.load(tmp_path / str(batch) / "model.pt", weights_only=True)
    assert runs[10**9]["validation"] > 7  # the split is really cut into several batches
    whole = 10**9
    for b in (7, 3):
        assert [h["train_loss"] for h in hist[b]] == [h["train_loss"] for h in hist[whole]]
        for h, w in zip(hist[b], hist[whole]):
            assert all(h[k] == pytest.approx(w[k], rel=1e-6) for k in w)
        assert runs[b]["best_epoch"] == runs[whole]["best_epoch"]
        assert runs[b]["averaged_epochs"]["kept"] == runs[whole]["averaged_epochs"]["kept"]
        assert all(torch.equal(ckpt[b]["state_dict"][k], ckpt[whole]["state_dict"][k]) for k in ckpt[whole]["state_dict"])


def test_init_seed_keeps_the_split_and_changes_the_weights(run, learnable, tmp_path):
    """Members of an ensemble: init_seed draws the initialisation, dropout and batch order, the
    split stays the one ``seed`` draws; init_seed = seed is the run without it, bit for bit."""
    base = np.load(run[0] / "split.npz")
    train(learnable, tmp_path / "same", dataclasses.replace(TINY, init_seed=TINY.seed), progress=False)
    train(learnable, tmp_path / "other", dataclasses.replace(TINY, init_seed=TINY.seed + 7), progress=False)
    a = torch.load(run[0] / "model.pt", weights_only=True)["state_dict"]
    for name, equal in (("same", True), ("other", False)):
        split = np.load(tmp_path / name / "split.npz")
        assert all(np.array_equal(base[k], split[k]) for k in ("train", "validation", "test"))
        b = torch.load(tmp_path / name / "model.pt", weights_only=True)["state_dict"]
        assert all(torch.equal(a[k], b[k]) for k in a) == equal
    toml = tmp_path / "member.toml"
    toml.write_text("init_seed = 3\n")
    assert load_train_config(toml).init_seed == 3 and load_train_config(toml).seed == 0
    toml.write_text("init_seed = -1\n")
    with pytest.raises(InputError, match="init_seed"):
        load_train_config(toml)
    for flag in ("--init-seed", "--seed"):  # the CLI's overrides: refused by argparse, exit code 2
        with pytest.raises(SystemExit) as exc:
            main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), flag, "-1"])
        assert exc.value.code == 2


def test_a_split_that_is_not_its_models_is_refused_not_scored(learnable, tmp_path, monkeypatch):
    # A run of another seed into an older run's folder, killed after its split.npz and before its
    # model.pt: the old model beside the new split would be scored on rows it trained on. The
    # checkpoint's digest of its split refuses that pair; a run that finishes leaves a valid pair.
    from learn import train as train_module
    from learn.data import load_split, split_digest
    from learn.ensemble import make_ensemble

    out = tmp_path / "run"
    quick = dataclasses.replace(TINY, epochs=2)
    train(learnable, out, quick, progress=False)
    ckpt = torch.load(out / "model.pt", weights_only=True)
    split = load_split(out / "model.pt", ckpt)
    assert ckpt["split_sha256"] == split_digest(split)
    moved = {k: v.copy() for k, v in split.items()}
    moved["test"], moved["train"] = moved["test"][1:], np.append(moved["train"], moved["test"][0])
    assert split_digest(moved) != split_digest(split)  # one row moved from test to train

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module.torch, "save", killed)
    with pytest.raises(KeyboardInterrupt):
        train(learnable, out, dataclasses.replace(quick, seed=4), progress=False)
    monkeypatch.undo()
    assert not np.array_equal(np.load(out / "split.npz")["test"], split["test"])  # the new split, the old model
    for refused in (lambda: evaluate(out / "model.pt", learnable, tmp_path / "eval", resamples=5, progress=False),
                    lambda: make_ensemble([out, out.parent / "other"], tmp_path / "ens", progress=False)):
        with pytest.raises(InputError, match="split.npz: not the split model.pt was trained on"):
            refused()
    assert load_split(out / "model.pt", {})["test"].size  # a checkpoint from before the digest: read as it is
    train(learnable, out, dataclasses.replace(quick, seed=4), progress=False)  # finished: a pair again
    evaluate(out / "model.pt", learnable, tmp_path / "eval", resamples=5, progress=False, figures=False)


def test_an_evaluation_killed_while_writing_leaves_no_metrics_json(run, learnable, tmp_path, monkeypatch):
    # metrics.json is written last: killed among the figures, into the folder of an earlier
    # evaluation, the folder holds no metrics.json that would pass for this evaluation's.
    from learn import figures

    out = tmp_path / "eval"
    evaluate(run[0] / "model.pt", learnable, out, resamples=5, progress=False, figures=False)
    assert json.loads((out / "metrics.json").read_text())["model"]["presence_auc"] is not None

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(figures, "write_figures", killed)
    with pytest.raises(KeyboardInterrupt):
        evaluate(run[0] / "model.pt", learnable, out, resamples=5, progress=False)
    assert not (out / "metrics.json").exists() and (out / "predictions.csv").exists()


def test_evaluate_writes_every_metric_with_intervals_and_figures(run, learnable, tmp_path):
    out, _ = run
    m = evaluate(out / "model.pt", learnable, tmp_path, resamples=20, progress=False)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert set(saved["baselines"]) == {"threshold", "gradient_boosting", "logistic"}
    for block in [saved["model"], *saved["baselines"].values()]:
        assert set(METRIC_KEYS) <= set(block) and set(block["ci95"]) == set(METRIC_KEYS)
    assert saved["baselines"]["threshold"]["depth_mae_pct"] is None  # no such output
    assert saved["model"]["depth_interval_coverage_90"] is not None
    assert m["test"]["same_file_test_split"] is True
    for name in ("roc_by_depth", "pod", "depth_parity", "location_confusion", "reliability", "metrics_by_speed"):
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
    # predictions.csv: one row per test simulation, labels from the file, outputs matching metrics.json
    pred = np.genfromtxt(tmp_path / "predictions.csv", delimiter=",", names=True)
    split = np.load(out / "split.npz")
    assert np.array_equal(np.sort(pred["row"].astype(int)), np.sort(split["test"]))
    with h5py.File(learnable, "r") as f:
        rows = pred["row"].astype(int)
        assert np.array_equal(pred["crack_present"], f["labels/crack_present"][:][rows])
        assert np.array_equal(pred["web_element"], f["labels/crack_element"][:][rows])
    from sklearn.metrics import roc_auc_score
    assert roc_auc_score(pred["crack_present"], pred["model_probability"]) == pytest.approx(m["model"]["presence_auc"], abs=1e-4)


@pytest.mark.parametrize("band, min_lines", [("max_hz = 1000.0", 0), ("max_hz = 1000.0\nmin_half_orders = 60", 60)])
def test_a_band_fixed_in_hz_trains_evaluates_and_is_not_mixed_with_another_band(learnable, tmp_path, band, min_lines):
    # The learnable protocol with spectra.max_hz = 1 kHz (50–80 of its 80 lines, by speed; with
    # min_half_orders = 60 the union, 60–80): NaN lines reach neither the network nor the
    # baselines, and the checkpoint records the band, so a file of another band is refused.
    from simulate.generate import generate
    from simulate.protocol import load_config

    from .conftest import learnable_config

    path = learnable_config(tmp_path, samples=40)
    path.write_text(path.read_text().replace("half_orders = 80", "half_orders = 80\n" + band))
    banded = tmp_path / "banded.h5"
    generate(load_config(path), banded, workers=2, progress=False)
    with h5py.File(banded, "r") as f:
        spectra, rpm = f["spectra"][:], f["params/rpm"][:]
    from simulate.protocol import band_lines

    carried = np.isfinite(spectra[:, 0, :]).sum(axis=1)  # lines each sample carries
    assert np.isnan(spectra).any() and carried.min() >= max(min_lines, 50)
    assert np.array_equal(carried, [band_lines(80, 1000.0, r, min_lines) for r in rpm])
    train(banded, tmp_path / "run", TrainConfig(epochs=3, batch_size=16, width=4, hidden=8, seed=1, phase_inputs="none"),
          progress=False)
    model, ckpt = load_model(tmp_path / "run" / "model.pt")
    assert ckpt["band_max_hz"] == 1000.0 and ckpt["band_min_lines"] == min_lines
    assert all(torch.isfinite(v).all() for v in model.state_dict().values())
    m = evaluate(tmp_path / "run" / "model.pt", banded, tmp_path / "eval", resamples=10, progress=False)
    assert m["model"]["presence_auc"] is not None and np.isfinite(m["model"]["presence_auc"])
    assert np.isfinite(m["baselines"]["threshold"]["presence_auc"])
    with pytest.raises(InputError, match=r"band_max_hz \(None\) differ"):
        evaluate(tmp_path / "run" / "model.pt", learnable, tmp_path / "eval2", resamples=10, progress=False)
    # A finite line above a sample's band is not the generator's either: refused, named.
    row = int(np.argmin(carried))
    with h5py.File(banded, "r+") as f:
        f["spectra"][row, 2, carried[row]] = 1.0
    from learn.data import read_features, read_table

    with pytest.raises(InputError, match=f"sample {row}, channel 2, half-order {carried[row] + 1}: amplitude 1 above"):
        read_features(banded, read_table(banded).index)


def test_train_and_evaluate_refuse_bad_inputs(learnable, tmp_path, capsys):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["spectra"] = np.zeros((3, 2, 2))
    assert main(["train", "--data", str(foreign), "--out", str(tmp_path / "r")]) == 2
    assert "not a crankcrack dataset" in capsys.readouterr().err
    partial = tmp_path / "partial.h5"
    partial.write_bytes(learnable.read_bytes())
    with h5py.File(partial, "r+") as f:
        f.attrs["complete"] = False
    assert main(["train", "--data", str(partial), "--out", str(tmp_path / "r")]) == 2
    assert "incomplete dataset" in capsys.readouterr().err
    not_model = tmp_path / "model.pt"
    not_model.write_text("hello")
    assert main(["evaluate", "--model", str(not_model), "--data", str(learnable), "--out", str(tmp_path / "e")]) == 2
    assert "not a crankcrack model checkpoint" in capsys.readouterr().err
    torch.save({"format": "other"}, not_model)
    with pytest.raises(InputError, match="not a crankcrack model"):
        load_model(not_model)
    # A checkpoint naming a model option this crankcrack lacks (written by another version).
    from learn.train import CHECKPOINT_FORMAT, CHECKPOINT_VERSION

    torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "state_dict": {},
                "model_config": {"channels": 12, "half_orders": 80, "webs": 2, "depth_per_cylinder": False}}, not_model)
    with pytest.raises(InputError, match="model option.*depth_per_cylinder"):
        load_model(not_model)
    bad_cfg = tmp_path / "t.toml"
    bad_cfg.write_text("epoch = 3\n")
    assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), "--config", str(bad_cfg)]) == 2
    assert "epoch" in capsys.readouterr().err
    bad_cfg.write_text("width = 100000\n")  # 400 GB of weights: refused before torch tries to allocate them
    assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), "--config", str(bad_cfg)]) == 2
    assert "width = 100000: must be ≤ 1024" in capsys.readouterr().err
    for line, words in (("threads = 100000", "threads = 100000: must be ≤ 256"),  # a MemoryError before
                        ("learning_rate = 1e300", "learning_rate = 1e+300: must be ≤ 10"),  # torch's overflow before
                        ("weight_depth = 1e300", "weight_depth = 1e+300: must be ≤ 1000000")):  # a NaN loss before
        bad_cfg.write_text(line + "\n")
        assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), "--config", str(bad_cfg)]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err


def test_train_into_a_file_is_one_line(learnable, tmp_path, capsys):
    (tmp_path / "run").write_text("not a folder")
    assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "run"), "--epochs", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "a file, not a folder" in err and err.count("\n") == 1 and "Traceback" not in err


def test_evaluate_refuses_a_bootstrap_of_years(learnable, tmp_path, capsys):
    for count in ("0", "100000000"):
        with pytest.raises(SystemExit) as exc:
            main(["evaluate", "--model", str(tmp_path / "m.pt"), "--data", str(learnable), "--out", str(tmp_path / "e"),
                  "--resamples", count])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and "--resamples" in err and err.count("\n") <= 2  # usage line + error


def test_a_diverged_training_is_one_line_and_writes_no_model(learnable, tmp_path):
    from learn.train import TrainConfig, train

    with pytest.raises(InputError, match=r"^training diverged at epoch 1 \(train loss inf, validation nan\): lower "):
        train(learnable, tmp_path / "r", TrainConfig(epochs=2, width=4, hidden=8, weight_presence=float("inf")),
              progress=False)
    assert not (tmp_path / "r" / "model.pt").exists()


def test_shipped_training_configs_load():
    from pathlib import Path

    from learn.train import load_train_config

    configs = Path(__file__).resolve().parents[2] / "data" / "configs"
    default = load_train_config(configs / "train_default.toml")
    assert default == TrainConfig()  # the file states the defaults
    speed = load_train_config(configs / "train_speed_extrapolation.toml", epochs=3)
    assert speed.rpm_max_train == 2400.0 and speed.epochs == 3
    assert not default.use_rpm and not speed.use_rpm
    # The studies were run on the schedule shipped until 2026-12-22 (60 epochs, early-stopped, no weight
    # averaging): each states it, so that it still trains what its figures in docs/classifier.md came from.
    # They also state the inputs they were run with: amplitudes only (the shipped inputs until 2026-12-22).
    earlier = {"epochs": 60, "average_last": 0, "phase_inputs": "none"}
    with_rpm = load_train_config(configs / "train_speed_extrapolation_with_rpm.toml")
    assert with_rpm == dataclasses.replace(load_train_config(configs / "train_speed_extrapolation.toml"), use_rpm=True,
                                           **earlier)
    # The input studies (docs/classifier.md, "Speed extrapolation: what the network keys on"): each is its
    # shipped pair with one input changed, trained on one thread.
    for base, study, change in [("train_default", "train_hz_view", {"hz_view": True}),
                                ("train_speed_extrapolation", "train_speed_extrapolation_hz_view", {"hz_view": True}),
                                ("train_default", "train_relative_only", {"absolute_levels": False}),
                                ("train_speed_extrapolation", "train_speed_extrapolation_relative_only", {"absolute_levels": False}),
                                ("train_default", "train_speed_adversary", {"weight_speed_adversary": 1.0}),
                                ("train_speed_extrapolation", "train_speed_extrapolation_speed_adversary", {"weight_speed_adversary": 1.0}),
                                ("train_default", "train_linear_presence", {"linear_presence": True}),
                                ("train_speed_extrapolation", "train_speed_extrapolation_linear_presence", {"linear_presence": True})]:
        expected = dataclasses.replace(load_train_config(configs / f"{base}.toml"), threads=1, **change, **earlier)
        assert load_train_config(configs / f"{study}.toml") == expected, study
    assert load_train_config(configs / "train_noise_augmentation.toml") == dataclasses.replace(
        default, noise_augmentation=0.5, **earlier)
    # The schedule study: the shipped schedule without early stop and without the average.
    assert load_train_config(configs / "train_short_cosine.toml") == dataclasses.replace(
        default, patience=20, average_last=0, phase_inputs="none")
    assert (default.epochs, default.patience, default.average_last, default.phase_inputs) == (20, 8, 10, "crank_angle")
    # The shipped pair without the phases, for records without a once-per-cycle reference.
    assert load_train_config(configs / "train_amplitudes.toml") == dataclasses.replace(default, phase_inputs="none")
    assert load_train_config(configs / "train_speed_extrapolation_amplitudes.toml") == dataclasses.replace(
        load_train_config(configs / "train_speed_extrapolation.toml"), phase_inputs="none")
    assert speed == dataclasses.replace(default, rpm_max_train=2400.0, epochs=3)
    # The 45,000-simulation acceptance file's equal-passes pair (a study since the shipped schedule fits the
    # clause there): the shipped pair on 11 epochs, the last 6 averaged — as many sample passes over its
    # 31,490 training simulations as 20 over the 25k file's 17,497.
    large = load_train_config(configs / "train_45k.toml")
    assert large == dataclasses.replace(default, epochs=11, average_last=6)
    assert load_train_config(configs / "train_speed_extrapolation_45k.toml") == dataclasses.replace(
        large, rpm_max_train=2400.0)
    # no more sample passes than the 25k file's run: the training budget, not the data, stays fixed
    assert large.epochs * round(large.fractions[0] * 45000) <= default.epochs * round(default.fractions[0] * 25000)
    # A head per web (docs/classifier.md, "Depth: a line per web, a head per web"): the shipped config plus it.
    assert load_train_config(configs / "train_depth_per_web.toml") == dataclasses.replace(default, depth_per_web=True)
    # Each line as a complex number (docs/classifier.md, "The lines as phasors; ..."): the shipped config plus it.
    assert load_train_config(configs / "train_phasor.toml") == dataclasses.replace(default, phase_inputs="phasor")
    assert load_train_config(configs / "train_depth_mixture.toml") == dataclasses.replace(
        default, depth_per_web=True, depth_mixture=True)
    # A crack's signature on other engines (docs/classifier.md): the shipped config plus it, the
    # signatures named relative to the config file.
    assert load_train_config(configs / "train_transplant.toml") == dataclasses.replace(
        default, signature_transplant=0.5, signatures=str((configs / "../../runs/signatures.npz").resolve()),
        transplant_rpm_tolerance=0.005)
    assert load_train_config(configs / "train_transplant_all.toml") == dataclasses.replace(
        load_train_config(configs / "train_transplant.toml"),
        signatures=str((configs / "../../runs/signatures_all.npz").resolve()))
    # The same on the 45k acceptance file, with its every-split signatures, and its speed-split twin.
    transplant45 = load_train_config(configs / "train_transplant_45k.toml")
    assert transplant45 == dataclasses.replace(
        load_train_config(configs / "train_transplant.toml"),
        signatures=str((configs / "../../runs/signatures45k.npz").resolve()))
    assert load_train_config(configs / "train_speed_extrapolation_transplant_45k.toml") == dataclasses.replace(
        transplant45, rpm_max_train=2400.0)


def test_linear_presence_adds_an_affine_function_of_the_whole_input_to_the_presence_logit_only():
    """ModelConfig.linear_presence: presence = deep logit + w·vec(x) + b over every input row and
    line; depth and location are the deep network's alone; off, there is no such parameter (so a
    checkpoint written before the key existed loads as before)."""
    import torch

    from learn.model import CrackNet, ModelConfig

    torch.manual_seed(0)
    cfg = ModelConfig(channels=12, half_orders=240, webs=8, width=8, bottleneck=4, use_rpm=False, linear_presence=True)
    model = CrackNet(cfg).eval()
    x, r = torch.randn(5, 12, 240), torch.zeros(5)
    with torch.no_grad():
        w, b = torch.randn(1, 12 * 240), torch.tensor([0.7])
        model.presence_linear.weight.copy_(w)
        model.presence_linear.bias.copy_(b)
        out = model(x, r)
        model.presence_linear.weight.zero_()
        model.presence_linear.bias.zero_()
        deep = model(x, r)
    expected = (x.reshape(5, -1).double() @ w.double().T)[:, 0] + 0.7  # the affine map, by hand
    assert torch.allclose((out["presence"] - deep["presence"]).double(), expected, atol=1e-4)
    assert torch.equal(out["depth"], deep["depth"]) and torch.equal(out["location"], deep["location"])
    plain = CrackNet(ModelConfig(channels=12, half_orders=240, webs=8, width=8, bottleneck=4, use_rpm=False))
    assert plain.presence_linear is None
    assert sum(p.numel() for p in model.parameters()) - sum(p.numel() for p in plain.parameters()) == 12 * 240 + 1


def test_bottleneck_shrinks_the_dense_input_and_older_configs_load_without_it():
    """ModelConfig.bottleneck: a 1×1 projection to b channels before flattening, so the first dense
    layer sees b·K/4 features instead of 2w·K/4; a checkpoint's model_config written before the
    key existed means no projection."""
    import torch

    from learn.model import CrackNet, ModelConfig

    plain = CrackNet(ModelConfig(channels=12, half_orders=240, webs=8, width=32))
    narrow = CrackNet(ModelConfig(channels=12, half_orders=240, webs=8, width=32, bottleneck=8))
    assert plain.trunk[0].in_features == 64 * 60 + 1 and narrow.trunk[0].in_features == 8 * 60 + 1
    out = narrow(torch.zeros(5, 12, 240), torch.zeros(5))
    assert out["presence"].shape == (5,) and out["depth"].shape == (5, 3) and out["location"].shape == (5, 8)
    assert bool((out["depth"][:, 0] <= out["depth"][:, 1]).all() and (out["depth"][:, 1] <= out["depth"][:, 2]).all())
    old = {"channels": 12, "half_orders": 240, "webs": 8, "width": 32, "hidden": 128, "dropout": 0.1}
    assert ModelConfig(**old).bottleneck == 0 and ModelConfig(**old).use_rpm
    blind = CrackNet(ModelConfig(channels=12, half_orders=240, webs=8, bottleneck=8, use_rpm=False))
    assert blind.trunk[0].in_features == 8 * 60  # the speed is not an input
    x = torch.randn(3, 12, 240)
    blind.eval()  # no dropout
    assert torch.equal(blind(x, torch.zeros(3))["presence"], blind(x, torch.full((3,), 5.0))["presence"])


def f_channels(path):
    with h5py.File(path, "r") as f:
        return list(f["axes/channel"][:])


@pytest.fixture(scope="module")
def healthy_table(learnable, tmp_path_factory):
    """A coarse healthy table of the learnable set's protocol (22 nominal runs)."""
    import tomllib

    from simulate.dataset import open_dataset
    from simulate.healthy_table import build_healthy_table, save_table
    from simulate.protocol import load_config

    from .conftest import learnable_config

    tmp = tmp_path_factory.mktemp("healthy")
    config = load_config(learnable_config(tmp))
    with open_dataset(learnable) as f:  # the fixture's file was made from the same protocol
        assert tomllib.loads(str(f.attrs["config_toml"])) == tomllib.loads(config.text)
    path = tmp / "healthy.npz"
    save_table(build_healthy_table(config, rpm_step=0.1, pressure_step_mpa=3.0, progress=False), path)
    return path


def test_healthy_table_rows_are_the_lines_against_the_nominal_engine(learnable, healthy_table, tmp_path, capsys):
    from learn.data import model_inputs
    from learn.train import checkpoint_table
    from simulate.dataset import open_dataset, read
    from simulate.healthy_table import load_table

    table = load_table(healthy_table)
    t = read_table(learnable)
    x = read_features(learnable, t.index, True, table)
    plain = read_features(learnable, t.index, True)
    n = len(t.channels)
    assert x.shape[1] == 3 * n and np.array_equal(x[:, :2 * n], plain)
    with open_dataset(learnable) as f:
        spectra, rpm = read(f, "spectra")[t.index[:5]], read(f, "params/rpm_measured")[t.index[:5]]
    healthy, _ = table.lines(rpm, log_x=plain[:5, :n])
    assert np.allclose(x[:5, 2 * n:], plain[:5, :n] - healthy, equal_nan=True)
    assert np.allclose(model_inputs(spectra, True, table, rpm), x[:5], equal_nan=True)
    # Train with it: the checkpoint names the table and its hash; evaluate-side readers find it.
    run = tmp_path / "run"
    assert main(["train", "--data", str(learnable), "--out", str(run), "--epochs", "2", "--quiet",
                 "--healthy-table", str(healthy_table)]) == 0
    capsys.readouterr()
    ckpt = torch.load(run / "model.pt", weights_only=True)
    assert ckpt["healthy_table"]["sha256"] == table.sha256
    assert checkpoint_table(ckpt).sha256 == table.sha256
    with h5py.File(learnable, "r") as f:  # diagnose reads the table through the checkpoint too
        sig, rpm0 = f["signals"][0].astype(float), float(f["params/rpm"][0])
    channels = [c.decode() if isinstance(c, bytes) else str(c) for c in f_channels(learnable)]
    np.savez(tmp_path / "rec.npz", sample_rate_hz=sig.shape[1] * rpm0 / 120.0,
             **{c: np.tile(sig[i], 3) for i, c in enumerate(channels)})
    assert main(["diagnose", "--model", str(run / "model.pt"), "--signal", str(tmp_path / "rec.npz"),
                 "--rpm", str(rpm0), "--json"]) == 0
    assert 0 <= json.loads(capsys.readouterr().out)["presence_probability"] <= 1
    # A table replaced after training is refused in one line.
    from simulate.healthy_table import HealthyTable, save_table

    other = tmp_path / "other.npz"
    save_table(HealthyTable(table.rpm, table.pressure_mpa, table.log_lines + 1.0, table.channels,
                            table.protocol_sha256), other)
    ckpt["healthy_table"]["path"] = str(other)
    with pytest.raises(InputError, match="changed since training"):
        checkpoint_table(ckpt, "m.pt")


def test_relative_only_inputs_ignore_the_overall_level_and_leave_the_baselines_unchanged(run, learnable, tmp_path):
    # absolute_levels = false: only the lines relative to each channel's in-band mean level, so a
    # common factor on a channel's lines (a sensor gain; the Ω² growth of the inertia forces) is
    # no input at all (learn.data.model_inputs).
    from learn.data import model_inputs
    from learn.train import load_train_config
    from simulate.dataset import open_dataset, read

    t = read_table(learnable)
    with open_dataset(learnable) as f:
        spectra = read(f, "spectra")[t.index[:6]]
    n = spectra.shape[1]
    gain = np.array([10.0, 0.3, 2.0, 1.0, 5.0, 0.01][:n])[None, :, None]
    rel = model_inputs(spectra, True, absolute=False)
    assert rel.shape[1] == n and np.array_equal(rel, model_inputs(spectra, True)[:, n:])
    assert np.allclose(model_inputs(spectra * gain, True, absolute=False), rel, atol=1e-5)
    assert not np.allclose(model_inputs(spectra * gain, True)[:, :n], model_inputs(spectra, True)[:, :n], atol=1e-2)
    # Nothing left to learn from is refused, naming the fields.
    cfg = tmp_path / "none.toml"
    cfg.write_text("absolute_levels = false\nrelative_levels = false\n")
    with pytest.raises(InputError, match="absolute_levels = false with relative_levels = false"):
        load_train_config(cfg)
    # Trained with the same seed (so the same split), the model's inputs differ but evaluate's
    # baselines, which always see the log lines standardised on the training split, do not.
    out = tmp_path / "rel"
    train(learnable, out, dataclasses.replace(TINY, absolute_levels=False), progress=False)
    model, ckpt = load_model(out / "model.pt")
    assert ckpt["absolute_levels"] is False and model.cfg.channels == n
    assert np.array_equal(np.load(out / "split.npz")["test"], np.load(run[0] / "split.npz")["test"])
    rel_metrics = evaluate(out / "model.pt", learnable, tmp_path / "e_rel", resamples=10, progress=False, figures=False)
    abs_metrics = evaluate(run[0] / "model.pt", learnable, tmp_path / "e_abs", resamples=10, progress=False, figures=False)
    for name in ("threshold", "gradient_boosting", "logistic"):
        for key in METRIC_KEYS:
            expected = abs_metrics["baselines"][name][key]
            assert rel_metrics["baselines"][name][key] == (expected if expected is None else pytest.approx(expected, rel=1e-9, abs=1e-12)), (name, key)


def test_hz_view_has_a_branch_of_its_own_is_checkpointed_and_reaches_diagnose(learnable, tmp_path, capsys):
    """train hz_view = true: the relative lines on a fixed-Hz grid (learn.data.hz_view) are the
    last input rows, read by their own convolution stack; the grid step is the slowest training
    speed's half-order spacing, stored with the model, so diagnose rebuilds the same inputs."""
    from learn.data import model_inputs
    from learn.model import CrackNet, ModelConfig

    two = CrackNet(ModelConfig(channels=18, half_orders=240, webs=8, bottleneck=8, hz_rows=6, use_rpm=False))
    assert two.features[0].in_channels == 12 and two.hz_features[0].in_channels == 6
    assert two.trunk[0].in_features == 2 * 8 * 60
    two.eval()
    x = torch.randn(2, 18, 240)
    moved = x.clone()
    moved[:, 12:] += 1.0  # the Hz rows reach the output through their own branch
    assert not torch.equal(two(x, torch.zeros(2))["presence"], two(moved, torch.zeros(2))["presence"])
    assert "hz_features.0.weight" in two.state_dict()
    assert not any(k.startswith("hz_") for k in CrackNet(ModelConfig(channels=12, half_orders=240, webs=8)).state_dict())

    out = tmp_path / "hz"
    train(learnable, out, dataclasses.replace(TINY, epochs=3, hz_view=True), progress=False)
    model, ckpt = load_model(out / "model.pt")
    t = read_table(learnable)
    split = np.load(out / "split.npz")
    n = len(t.channels)
    assert ckpt["hz_step_hz"] == pytest.approx(t.rpm[np.searchsorted(t.index, split["train"])].min() / 120.0)
    assert model.cfg.hz_rows == n and model.cfg.channels == 3 * n
    with h5py.File(learnable, "r") as f:
        sig, rpm, lines = f["signals"][0].astype(float), float(f["params/rpm"][0]), f["spectra"][0].astype(float)
    channels = [c.decode() if isinstance(c, bytes) else str(c) for c in f_channels(learnable)]
    np.savez(tmp_path / "rec.npz", sample_rate_hz=sig.shape[1] * rpm / 120.0,
             **{c: np.tile(sig[i], 3) for i, c in enumerate(channels)})
    assert main(["diagnose", "--model", str(out / "model.pt"), "--signal", str(tmp_path / "rec.npz"),
                 "--rpm", str(rpm), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["presence_probability"]
    # The generator's own lines through the checkpoint's inputs: the same probability.
    x, r = Normalizer.from_state(ckpt["normalizer"]).apply(
        model_inputs(lines[None], True, rpm=np.array([rpm]), hz_step=ckpt["hz_step_hz"]), np.array([rpm]))
    expected = 1.0 / (1.0 + np.exp(-predict(model, x, r)["presence"][0] / ckpt["temperature"]))
    assert got == pytest.approx(expected, abs=1e-3)


def test_speed_adversary_trains_the_head_on_the_speed_and_the_trunk_to_confuse_it(learnable, tmp_path):
    """weight_speed_adversary > 0 (adversarial training, the speed as the domain): the speed head's
    MSE moves only the head; the confusion term (its guess squared, head frozen) moves only the
    trunk, by exactly the gradient of that guess through the trunk; with weight 0 there is no head."""
    from learn.model import CrackNet, ModelConfig

    torch.manual_seed(0)
    net = CrackNet(ModelConfig(channels=12, half_orders=80, webs=2, width=4, hidden=16, use_rpm=False, speed_adversary=True))
    x, rpm = torch.randn(7, 12, 80), torch.randn(7)
    net.eval()  # no dropout: every pass sees the same features (gradients flow in eval mode too)

    def grads(loss):
        net.zero_grad()
        loss.backward()
        g = lambda module: {n: (torch.zeros_like(q) if q.grad is None else q.grad.clone()) for n, q in module.named_parameters()}
        return g(net.trunk), g(net.speed)

    trunk, head = grads(torch.nn.functional.mse_loss(net(x, rpm)["speed"], rpm))
    assert all(v.abs().max() == 0 for v in trunk.values()) and all(v.abs().max() > 0 for v in head.values())
    trunk, head = grads(torch.mean(net(x, rpm)["speed_confusion"] ** 2))
    assert all(v.abs().max() == 0 for v in head.values())
    direct, _ = grads(torch.mean(net.speed(net.trunk(net._flat(x)))[:, 0] ** 2))
    assert all(torch.allclose(trunk[n], direct[n], atol=1e-7) and direct[n].abs().max() > 0 for n in direct)
    assert "speed" not in CrackNet(ModelConfig(channels=12, half_orders=80, webs=2, width=4, hidden=16))(x, rpm)
    # Trained through the CLI config key: the checkpoint carries the head, loads, and predicts.
    out = tmp_path / "adv"
    train(learnable, out, dataclasses.replace(TINY, epochs=3, weight_speed_adversary=1.0), progress=False)
    model, ckpt = load_model(out / "model.pt")
    assert model.cfg.speed_adversary and any(k.startswith("speed.") for k in ckpt["state_dict"])
    assert "val_speed_mse" in ckpt["history"][-1] and ckpt["history"][-1]["val_loss"] == pytest.approx(
        TINY.weight_presence * ckpt["history"][-1]["val_presence"] + TINY.weight_depth * ckpt["history"][-1]["val_depth"]
        + TINY.weight_location * ckpt["history"][-1]["val_location"], rel=1e-5)  # early stopping ignores the adversary


def test_noise_augmentation_is_seeded_changes_training_and_needs_noisy_data(learnable, tmp_path):
    """noise_augmentation re-measures a share of the training records at a lower SNR each epoch
    (learn.data.lower_snr): the same seed gives the same weights, the augmented model differs from
    the plain one, and a noise-free file is refused in one line."""
    from .conftest import learnable_config

    text = learnable_config(tmp_path, samples=40).read_text().replace("[noise]", "[noise]\nsnr_db = [25.0, 35.0]")
    (tmp_path / "noisy.toml").write_text(text)
    noisy = tmp_path / "noisy.h5"
    generate(load_config(tmp_path / "noisy.toml"), noisy, workers=2, progress=False)
    cfg = dataclasses.replace(TINY, epochs=3, noise_augmentation=0.5)
    weights = []
    for name, c in (("a", cfg), ("b", cfg), ("plain", dataclasses.replace(cfg, noise_augmentation=0.0))):
        train(noisy, tmp_path / name, c, progress=False)
        weights.append(torch.load(tmp_path / name / "model.pt", weights_only=True)["state_dict"])
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert not all(torch.equal(weights[0][k], weights[2][k]) for k in weights[0])
    with pytest.raises(InputError, match="noise_augmentation > 0 needs noisy samples"):
        train(learnable, tmp_path / "clean", cfg, progress=False)


def test_thin_webs_config_loads_refuses_bad_values_and_thins_the_training_split_only(learnable, tmp_path):
    from learn.train import load_train_config

    cfg = tmp_path / "thin.toml"
    cfg.write_text("thin_webs = [5, 34]\nthin_keep = 0.5\n")
    assert load_train_config(cfg) == TrainConfig(thin_webs=(5, 34), thin_keep=0.5)
    for text, message in (("thin_webs = 5\n", "thin_webs.*must be a list of crack element numbers"),
                          ("thin_webs = [5]\nthin_keep = 1.5\n", "thin_keep = 1.5: must be in"),
                          ("thin_keep = 0.5\n", "thin_keep = 0.5 without thin_webs"),
                          ("thin_web = [5]\n", "thin_web")):
        cfg.write_text(text)
        with pytest.raises(InputError, match=message):
            load_train_config(cfg)
    t = read_table(learnable)
    webs = [int(e) for e in t.web_elements]
    summary = train(learnable, tmp_path / "thin", dataclasses.replace(TINY, epochs=1, thin_webs=tuple(webs[:2]), thin_keep=0.5),
                    progress=False)
    full = split_indices(t, TINY.seed)
    split = np.load(tmp_path / "thin" / "split.npz")
    assert np.array_equal(split["validation"], t.index[full[1]]) and np.array_equal(split["test"], t.index[full[2]])
    at = full[0][t.cracked[full[0]] & np.isin(t.web[full[0]], [0, 1])]
    assert summary["train"] == full[0].size - (at.size - round(0.5 * at.size)) < full[0].size
    with pytest.raises(InputError, match="thin_webs = \\[999\\]"):
        train(learnable, tmp_path / "bad", dataclasses.replace(TINY, epochs=1, thin_webs=(999,)), progress=False)


def test_weight_averaging_is_the_mean_of_the_last_epochs_and_is_kept_only_where_validation_prefers_it(
        learnable, tmp_path, monkeypatch):
    """average_last = N: the same trajectory as without (the history's losses identical), the
    average the arithmetic mean of the last N epochs' weights (snapshots recorded independently,
    averaged in float64), its validation loss recorded, and the saved weights the average only
    where that loss is below the best single epoch's; a one-epoch "average" is the last epoch."""
    import learn.train as lt
    from learn.train import load_train_config

    snapshots = []

    class Recording(lt.AveragedModel):
        def update_parameters(self, model):
            snapshots.append({k: v.detach().double().clone() for k, v in model.state_dict().items()})
            super().update_parameters(model)

    monkeypatch.setattr(lt, "AveragedModel", Recording)
    cfg = dataclasses.replace(TINY, epochs=12, patience=12)  # here the average of the last 6 is kept
    plain = train(learnable, tmp_path / "plain", cfg, progress=False)
    assert plain["averaged_epochs"] is None and not snapshots
    avg = train(learnable, tmp_path / "avg", dataclasses.replace(cfg, average_last=6), progress=False)
    h0, h1 = (json.loads((tmp_path / d / "history.json").read_text()) for d in ("plain", "avg"))
    assert h0 == h1  # averaging watches the run, it does not steer it
    assert len(snapshots) == 6 and avg["averaged_epochs"]["epochs"] == [7, 12]
    ckpt = torch.load(tmp_path / "avg" / "model.pt", weights_only=True)
    mean = {k: sum(s[k] for s in snapshots) / 6 for k in snapshots[0]}
    if avg["averaged_epochs"]["kept"]:
        assert all(torch.allclose(ckpt["state_dict"][k].double(), mean[k], rtol=1e-6, atol=1e-7) for k in mean)
        assert avg["val_loss"] == avg["averaged_epochs"]["val_loss"] < plain["val_loss"]
    else:
        plain_sd = torch.load(tmp_path / "plain" / "model.pt", weights_only=True)["state_dict"]
        assert all(torch.equal(ckpt["state_dict"][k], plain_sd[k]) for k in plain_sd)
        assert avg["averaged_epochs"]["val_loss"] >= plain["val_loss"] - 1e-6
    # N = 1: the last epoch itself — the validation loss the history recorded for it, never kept.
    snapshots.clear()
    one = train(learnable, tmp_path / "one", dataclasses.replace(cfg, average_last=1), progress=False)
    assert one["averaged_epochs"]["val_loss"] == pytest.approx(h0[-1]["val_loss"], rel=1e-6)
    assert not one["averaged_epochs"]["kept"] and one["val_loss"] == plain["val_loss"]
    # A window longer than the run (``--epochs 3`` on a config that averages 10): every epoch.
    snapshots.clear()
    short = train(learnable, tmp_path / "short", dataclasses.replace(cfg, epochs=3, average_last=10), progress=False)
    assert short["averaged_epochs"]["epochs"] == [1, 3] and len(snapshots) == 3
    toml = tmp_path / "avg.toml"
    toml.write_text("average_last = -1\n")
    with pytest.raises(InputError, match="average_last"):
        load_train_config(toml)


def test_phase_inputs_train_are_checkpointed_reach_diagnose_and_need_a_file_with_phases(learnable, tmp_path, capsys):
    """phase_inputs = cross_channel: the stored lines' phases enter as cos/sin rows
    (learn.data.phase_rows), the mode is checkpointed, and diagnose computes a record's phases as
    the generator stores them — from any whole cycles, since a time shift cancels between channels."""
    from learn.data import model_inputs
    from learn.diagnose import measured_lines

    out = tmp_path / "ph"
    train(learnable, out, dataclasses.replace(TINY, epochs=3, phase_inputs="cross_channel"), progress=False)
    model, ckpt = load_model(out / "model.pt")
    n = len(read_table(learnable).channels)
    assert ckpt["phase_inputs"] == "cross_channel" and model.cfg.channels == 2 * n + 2 * (n - 1)
    with h5py.File(learnable, "r") as f:
        sig, rpm = f["signals"][0].astype(float), float(f["params/rpm"][0])
        lines, phases = f["spectra"][0].astype(float), f["spectra_phase"][0].astype(float)
    channels = [c.decode() if isinstance(c, bytes) else str(c) for c in f_channels(learnable)]
    per_cycle = sig.shape[1]
    fs = per_cycle * rpm / 120.0
    # Start a third of a cycle in: the crank-angle phases move, the cross-channel ones do not.
    record = {c: np.roll(np.tile(sig[i], 3), -per_cycle // 3) for i, c in enumerate(channels)}
    amp, got = measured_lines(record, fs, rpm, channels, lines.shape[1], with_phases=True)
    big = lines > 1e-3 * lines.max(axis=1, keepdims=True)
    cross = lambda p: np.angle(np.exp(1j * (p[1:] - p[:1])))
    both = big[1:] & big[:1]
    assert np.max(np.abs(np.angle(np.exp(1j * (cross(got) - cross(phases)))))[both]) < 1e-3
    assert np.max(np.abs(np.angle(np.exp(1j * (got - phases))))[big]) > 0.5
    _, from_start = measured_lines({c: np.tile(sig[i], 3) for i, c in enumerate(channels)}, fs, rpm, channels,
                                   lines.shape[1], with_phases=True, from_start=True)
    assert np.max(np.abs(np.angle(np.exp(1j * (from_start - phases))))[big]) < 1e-3
    np.savez(tmp_path / "rec.npz", sample_rate_hz=fs, **record)
    np.savez(tmp_path / "start.npz", sample_rate_hz=fs, **{c: np.tile(sig[i], 3) for i, c in enumerate(channels)})
    # Both modes through diagnose: the generator's own lines and phases through the checkpoint's inputs
    # give the same probability (crank-angle phases from a record that starts at cycle angle 0).
    crank, phasor = tmp_path / "crank", tmp_path / "phasor"
    train(learnable, crank, dataclasses.replace(TINY, epochs=3, phase_inputs="crank_angle"), progress=False)
    train(learnable, phasor, dataclasses.replace(TINY, epochs=3, phase_inputs="phasor"), progress=False)
    for run, mode, rec in ((out, "cross_channel", "rec.npz"), (crank, "crank_angle", "start.npz"),
                           (phasor, "phasor", "start.npz")):
        assert main(["diagnose", "--model", str(run / "model.pt"), "--signal", str(tmp_path / rec),
                     "--rpm", str(rpm), "--json"]) == 0
        prob = json.loads(capsys.readouterr().out)["presence_probability"]
        model, ckpt = load_model(run / "model.pt")
        assert ckpt["phase_inputs"] == mode
        x, r = Normalizer.from_state(ckpt["normalizer"]).apply(
            model_inputs(lines[None], True, rpm=np.array([rpm]), phases=mode, line_phases=phases[None]),
            np.array([rpm]))
        expected = 1.0 / (1.0 + np.exp(-predict(model, x, r)["presence"][0] / ckpt["temperature"]))
        assert prob == pytest.approx(expected, abs=1e-3)

    plain = tmp_path / "plain.h5"  # the same file without its phases
    plain.write_bytes(learnable.read_bytes())
    with h5py.File(plain, "r+") as f:
        del f["spectra_phase"]
    assert main(["evaluate", "--model", str(out / "model.pt"), "--data", str(plain), "--out", str(tmp_path / "e")]) == 2
    assert "no line phases" in capsys.readouterr().err
    cfg = tmp_path / "p.toml"
    cfg.write_text('phase_inputs = "cross_channel"\n')
    assert main(["train", "--data", str(plain), "--out", str(tmp_path / "r"), "--config", str(cfg)]) == 2
    assert "--store-phases" in capsys.readouterr().err
    cfg.write_text('phase_inputs = "cross_channel"\nnoise_augmentation = 0.5\n')
    assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), "--config", str(cfg)]) == 2
    assert "noise_augmentation" in capsys.readouterr().err
    cfg.write_text('phase_inputs = "polar"\n')
    assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), "--config", str(cfg)]) == 2
    assert "phase_inputs" in capsys.readouterr().err



def test_depth_per_web_reports_the_top_web_quantiles_and_trains_only_the_true_webs():
    """ModelConfig.depth_per_web: one ordered set of depth quantiles for each web; the reported
    depth is the set of the web the location head ranks first, and the pinball loss reaches only
    the true web's outputs of the depth layer. Off, the head is the three quantiles of before."""
    from learn.model import CrackNet, ModelConfig
    from learn.train import _losses

    torch.manual_seed(0)
    cfg = ModelConfig(channels=12, half_orders=80, webs=4, width=4, hidden=16, use_rpm=False, depth_per_web=True)
    net = CrackNet(cfg).eval()
    x, r = torch.randn(6, 12, 80), torch.zeros(6)
    out = net(x, r)
    per_web = out["depth_per_web"]
    assert per_web.shape == (6, 4, 3) and torch.all(per_web[..., 0] <= per_web[..., 1])
    assert torch.all(per_web[..., 1] <= per_web[..., 2])
    top = out["location"].argmax(1)
    assert torch.equal(out["depth"], per_web[torch.arange(6), top])
    cracked = torch.tensor([1.0, 1.0, 0.0, 1.0, 0.0, 1.0])
    web = torch.tensor([2, 0, 0, 2, 3, 0])
    _, parts = _losses(out, cracked, torch.full((6,), 0.2), web, TrainConfig(weight_presence=0, weight_location=0))
    loss, _ = _losses(out, cracked, torch.full((6,), 0.2), web,
                      TrainConfig(weight_presence=0, weight_depth=1, weight_location=0))
    net.zero_grad()
    loss.backward()
    rows = net.depth.weight.grad.abs().sum(1).view(4, 3)  # (web, quantile) rows of the depth layer
    assert torch.all(rows[[0, 2]] > 0) and torch.all(rows[[1, 3]] == 0)  # webs 0 and 2 hold the cracks
    from learn.model import pinball
    expected = pinball(per_web[[0, 1, 3, 5], [2, 0, 2, 0]], torch.full((4,), 0.2))
    assert parts["depth"] == pytest.approx(expected.item())
    plain = CrackNet(ModelConfig(channels=12, half_orders=80, webs=4, width=4, hidden=16, use_rpm=False))
    assert plain.depth.out_features == 3 and "depth_per_web" not in plain(x, r)
    # depth_mixture: the webs' quantiles weighted by the location probabilities, which the depth
    # loss leaves alone (the location layer gets no gradient from it).
    torch.manual_seed(0)
    mix = CrackNet(dataclasses.replace(cfg, depth_mixture=True)).eval()
    torch.manual_seed(0)
    same = CrackNet(cfg).eval()  # the same weights: the option adds no parameter
    out_m, out_s = mix(x, r), same(x, r)
    p = torch.softmax(out_s["location"], 1)
    assert torch.allclose(out_m["depth"], (p[:, :, None] * out_s["depth_per_web"]).sum(1), atol=1e-6)
    loss, _ = _losses(out_m, cracked, torch.full((6,), 0.2), web,
                      TrainConfig(weight_presence=0, weight_depth=1, weight_location=0))
    mix.zero_grad()
    loss.backward()
    assert mix.location.weight.grad is None or torch.all(mix.location.weight.grad == 0)
    assert torch.all(mix.depth.weight.grad.abs().sum(1) > 0)  # every web's quantiles are trained


def test_depth_mixture_needs_depth_per_web(learnable, tmp_path):
    from learn.train import load_train_config

    cfg = tmp_path / "m.toml"
    cfg.write_text("depth_mixture = true\n")
    with pytest.raises(InputError, match="depth_mixture = true without depth_per_web"):
        load_train_config(cfg)
    with pytest.raises(InputError, match="depth_mixture = true without depth_per_web"):  # a config made in code
        train(learnable, tmp_path / "r", dataclasses.replace(TINY, depth_mixture=True), progress=False)
    assert not (tmp_path / "r").exists()


def test_signature_transplant_is_deterministic_changes_training_and_refuses_foreign_rows(learnable, tmp_path, capsys):
    """signature_transplant: the cracked training records' own signatures (simulate.generate.sample_signature)
    shown on other healthy training engines each epoch; seeded, so the same config gives the same weights."""
    from simulate.generate import sample_signature
    from simulate.protocol import draw_sample

    from .conftest import learnable_config

    config = load_config(learnable_config(tmp_path))
    t = read_table(learnable)
    tr, _, _ = split_indices(t, TINY.seed)
    rows = np.sort(t.index[tr[t.cracked[tr]]])[:10]
    sigs = np.array([sample_signature(config, draw_sample(config, int(r)))[0] for r in rows])
    np.savez(tmp_path / "sig.npz", rows=rows, signatures=sigs)
    cfg = dataclasses.replace(TINY, epochs=3, phase_inputs="crank_angle", signature_transplant=1.0,
                              signatures=str(tmp_path / "sig.npz"), transplant_rpm_tolerance=0.2)
    weights = []
    for name, c in (("a", cfg), ("b", cfg), ("plain", dataclasses.replace(cfg, signature_transplant=0.0))):
        train(learnable, tmp_path / name, c, progress=False)
        weights.append(load_model(tmp_path / name / "model.pt")[0].state_dict())
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert not all(torch.equal(weights[0][k], weights[2][k]) for k in weights[0])
    healthy_row = t.index[tr[~t.cracked[tr]]][0]
    np.savez(tmp_path / "bad.npz", rows=np.array([healthy_row]), signatures=sigs[:1])
    with pytest.raises(InputError, match=f"row {healthy_row} is not a cracked sample"):
        train(learnable, tmp_path / "bad", dataclasses.replace(cfg, signatures=str(tmp_path / "bad.npz")), progress=False)
    # A cracked validation sample: refused in a one-split file; an every-split file
    # (`crankcrack signatures`: seed -1) leaves it out, and trains exactly as the
    # training split's own rows do. A file made from another dataset is refused by its hash.
    _, va, _ = split_indices(t, TINY.seed)
    val_row = int(t.index[va[t.cracked[va]]][0])
    val_sig = sample_signature(config, draw_sample(config, val_row))[0]
    order = np.argsort(np.r_[rows, val_row])
    both = dict(rows=np.r_[rows, val_row][order], signatures=np.concatenate([sigs, val_sig[None]])[order])
    np.savez(tmp_path / "one_split.npz", seed=TINY.seed, **both)
    with pytest.raises(InputError, match=f"row {val_row} is not a cracked training sample"):
        train(learnable, tmp_path / "bad", dataclasses.replace(cfg, signatures=str(tmp_path / "one_split.npz")),
              progress=False)
    np.savez(tmp_path / "every.npz", seed=-1, dataset_sha256=dataset_hash(learnable), **both)
    train(learnable, tmp_path / "every", dataclasses.replace(cfg, signatures=str(tmp_path / "every.npz")), progress=False)
    every = load_model(tmp_path / "every" / "model.pt")[0].state_dict()
    assert all(torch.equal(weights[0][k], every[k]) for k in every)
    np.savez(tmp_path / "other.npz", seed=-1, dataset_sha256="0" * 64, **both)
    with pytest.raises(InputError, match="made from another dataset"):
        train(learnable, tmp_path / "bad", dataclasses.replace(cfg, signatures=str(tmp_path / "other.npz")), progress=False)
    toml = tmp_path / "t.toml"
    toml.write_text("signature_transplant = 0.5\n")
    assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), "--config", str(toml)]) == 2
    assert "without signatures" in capsys.readouterr().err
    toml.write_text('signature_transplant = 1.5\nsignatures = "sig.npz"\n')
    assert main(["train", "--data", str(learnable), "--out", str(tmp_path / "r"), "--config", str(toml)]) == 2
    assert "signature_transplant = 1.5" in capsys.readouterr().err


def test_info_names_a_models_data_training_and_weights(run, learnable, tmp_path, capsys):
    """`crankcrack info model.pt`: the data's hash and the training's figures as the file and the
    training summary give them, the network's size as torch counts it, and a weights digest that a
    one-ulp change of one weight moves."""
    model_path = run[0] / "model.pt"
    assert main(["info", str(model_path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    model, ckpt = load_model(model_path)
    assert d["kind"] == "model" and d["members"] == 1 and d["dataset_sha256"] == dataset_hash(learnable)
    assert d["parameters"] == sum(p.numel() for p in model.parameters())
    assert d["best_epoch"] == [run[1]["best_epoch"]] and d["epochs_run"] == [run[1]["epochs_run"]]
    assert d["seed"] == [TINY.seed] and d["half_orders"] == ckpt["half_orders"]
    same = tmp_path / "same.pt"
    torch.save(torch.load(model_path, weights_only=True), same)
    nudged = torch.load(model_path, weights_only=True)
    name = next(iter(nudged["state_dict"]))
    flat = nudged["state_dict"][name].view(-1)
    flat[0] = torch.nextafter(flat[0], torch.tensor(float("inf")))
    torch.save(nudged, tmp_path / "nudged.pt")
    digests = []
    for path in (same, tmp_path / "nudged.pt"):
        assert main(["info", str(path), "--json"]) == 0
        digests.append(json.loads(capsys.readouterr().out)["weights_sha256"])
    assert digests[0] == d["weights_sha256"] != digests[1]
    assert main(["info", str(model_path)]) == 0
    assert f"weights sha256  {d['weights_sha256']}" in capsys.readouterr().out
    (tmp_path / "notes.txt").write_text("not a model")
    assert main(["info", str(tmp_path / "notes.txt")]) == 2
    err = capsys.readouterr().err
    assert "neither a crankcrack dataset" in err and err.count("\n") == 1
