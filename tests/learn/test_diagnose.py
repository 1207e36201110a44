"""Diagnosis of a measured signal (learn/diagnose.py): lines as the generator's, one-line errors."""

import h5py
import numpy as np
import pytest

from learn.diagnose import measured_lines
from simulate.cli import main

CHANNELS = ("torsion", "axial", "bending_y", "bending_z", "bending_y_fixed", "bending_z_fixed")


def stored_signal(path, i=0):
    with h5py.File(path, "r") as f:
        sig = f["signals"][i].astype(float)
        rpm = float(f["params/rpm"][i])
        lines = f["spectra"][i].astype(float)
    return sig, rpm, lines


def test_lines_of_a_periodic_record_equal_the_generators(learnable):
    """Three whole cycles of the stored clean cycle (no noise in this file) give back the stored
    lines: resampling + rectangular window on whole cycles is the exact line of §7."""
    sig, rpm, lines = stored_signal(learnable)
    per_cycle = sig.shape[1]
    fs = per_cycle * rpm / 120.0
    signals = {c: np.tile(sig[i], 3) for i, c in enumerate(CHANNELS)}
    got = measured_lines(signals, fs, rpm, CHANNELS, lines.shape[1])
    assert np.max(np.abs(got - lines) / lines.max(axis=1, keepdims=True)) < 1e-4


def test_lines_above_a_band_fixed_in_hz_are_nan_as_the_generator_leaves_them(learnable):
    from simulate.protocol import band_lines

    sig, rpm, lines = stored_signal(learnable)
    fs = sig.shape[1] * rpm / 120.0
    signals = {c: np.tile(sig[i], 3) for i, c in enumerate(CHANNELS)}
    max_hz = 0.5 * lines.shape[1] * rpm / 120.0  # half the stored band
    n = band_lines(lines.shape[1], max_hz, rpm)
    got = measured_lines(signals, fs, rpm, CHANNELS, lines.shape[1], band_max_hz=max_hz)
    assert n == lines.shape[1] // 2 and np.all(np.isnan(got[:, n:]))
    assert np.max(np.abs(got[:, :n] - lines[:, :n]) / lines.max(axis=1, keepdims=True)) < 1e-4
    # The union with a half-order band (spectra.min_half_orders): at least 3/4 of the stored lines.
    m = 3 * lines.shape[1] // 4
    got = measured_lines(signals, fs, rpm, CHANNELS, lines.shape[1], band_max_hz=max_hz, band_min_lines=m)
    assert np.all(np.isfinite(got[:, :m])) and np.all(np.isnan(got[:, m:]))


@pytest.fixture(scope="module")
def model(learnable, tmp_path_factory):
    from learn.train import TrainConfig, train

    out = tmp_path_factory.mktemp("diag")
    train(learnable, out, TrainConfig(epochs=2, width=4, hidden=8), progress=False)
    return out / "model.pt"


def write_npz(path, sig, fs, drop=None, nan=False, cycles=3):
    data = {c: np.tile(sig[i], cycles) for i, c in enumerate(CHANNELS) if c != drop}
    if nan:
        data["axial"][5] = np.nan
    np.savez(path, sample_rate_hz=fs, **data)
    return path


def test_diagnose_prints_a_verdict(model, learnable, tmp_path, capsys):
    sig, rpm, _ = stored_signal(learnable)
    fs = sig.shape[1] * rpm / 120.0
    npz = write_npz(tmp_path / "rec.npz", sig, fs)
    assert main(["diagnose", "--model", str(model), "--signal", str(npz), "--rpm", str(rpm), "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert 0 <= out["presence_probability"] <= 1 and out["cycles_used"] == 3
    assert [w["element"] for w in out["webs"]] in ([16, 23], [23, 16])  # the smoke protocol has two webs
    assert sum(w["probability"] for w in out["webs"]) == pytest.approx(1.0)
    lo, hi = out["depth_interval_90"]
    assert lo <= hi
    csv = tmp_path / "rec.csv"
    t = np.arange(sig.shape[1] * 2) / fs
    cols = np.column_stack([t] + [np.tile(sig[i], 2) for i in range(len(CHANNELS))])
    np.savetxt(csv, cols, delimiter=",", header=",".join(("time_s",) + CHANNELS), comments="")
    assert main(["diagnose", "--model", str(model), "--signal", str(csv), "--rpm", str(rpm)]) == 0
    assert "crack probability" in capsys.readouterr().out


@pytest.mark.parametrize("case,message", [
    ("low_rate", "sample rate"), ("short", "shorter than one engine cycle"),
    ("missing", "channel 'bending_z' is missing"), ("nan", "NaN"), ("rpm", "--rpm"), ("suffix", ".npz or .csv"),
    ("two_d", "channel 'torsion' has shape (3, "), ("complex", "channel 'torsion' holds complex128 values"),
    ("rate_text", "needs a scalar 'sample_rate_hz'"), ("empty_csv", "empty file"),
    ("ragged_csv", "not a readable CSV file (Some errors were detected ! Line #4"),
])
def test_diagnose_bad_input_is_one_line_exit_2(model, learnable, tmp_path, capsys, case, message):
    sig, rpm, _ = stored_signal(learnable)
    fs = sig.shape[1] * rpm / 120.0
    path = tmp_path / "rec.npz"
    rpm_arg = rpm
    if case == "low_rate":  # every other sample, but told it is at a quarter of the rate
        write_npz(path, sig[:, ::4], fs / 8)
    elif case == "short":
        np.savez(path, sample_rate_hz=fs, **{c: sig[i, : sig.shape[1] // 2] for i, c in enumerate(CHANNELS)})
    elif case == "missing":
        write_npz(path, sig, fs, drop="bending_z")
    elif case == "nan":
        write_npz(path, sig, fs, nan=True)
    elif case == "rpm":
        write_npz(path, sig, fs)
        rpm_arg = -5.0
    elif case in ("two_d", "complex", "rate_text"):
        data = {c: np.tile(sig[i], 3) for i, c in enumerate(CHANNELS)}
        if case == "two_d":
            data["torsion"] = data["torsion"].reshape(3, -1)
        if case == "complex":
            data["torsion"] = data["torsion"].astype(complex)
        np.savez(path, sample_rate_hz="fast" if case == "rate_text" else fs, **data)
    elif case == "empty_csv":
        path = tmp_path / "rec.csv"
        path.write_text("\n")
    elif case == "ragged_csv":  # genfromtxt's multi-line message, on one line
        path = tmp_path / "rec.csv"
        path.write_text("time_s,torsion\n0,1\n1,2\n2,3,4\n3,4\n")
    else:
        path = tmp_path / "rec.txt"
        path.write_text("x")
    code = main(["diagnose", "--model", str(model), "--signal", str(path), "--rpm", str(rpm_arg)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and err.count("\n") == 0, err


def test_diagnose_warns_outside_the_speeds_the_model_was_trained_on(model, learnable, tmp_path, capsys):
    """The checkpoint keeps the reported speeds of its training split (min, max, read here from the
    file and split.npz); a record outside them gets one warning line on stderr (past the trained
    speeds no method sizes or places a crack, docs/classifier.md) and the verdict, exit 0."""
    import json

    import torch

    ckpt = torch.load(model, weights_only=True)
    train_rows = np.load(model.parent / "split.npz")["train"]
    with h5py.File(learnable, "r") as f:
        reported = f["params/rpm_measured"][:][train_rows]
    assert ckpt["training_rpm"] == [float(reported.min()), float(reported.max())]
    sig, rpm, _ = stored_signal(learnable)
    npz = write_npz(tmp_path / "rec.npz", sig, sig.shape[1] * rpm / 120.0)
    inside = ckpt["training_rpm"][0] <= rpm <= ckpt["training_rpm"][1]
    assert main(["diagnose", "--model", str(model), "--signal", str(npz), "--rpm", str(rpm), "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["training_rpm_range"] == ckpt["training_rpm"] and out["outside_training_speeds"] is (not inside)
    assert ("warning" in captured.err) is (not inside)
    # The same record against a copy of the model whose training speeds exclude it.
    narrow = tmp_path / "narrow.pt"
    torch.save({**ckpt, "training_rpm": [rpm + 100.0, rpm + 200.0]}, narrow)
    assert main(["diagnose", "--model", str(narrow), "--signal", str(npz), "--rpm", str(rpm)]) == 0
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "crack probability" in captured.out
    assert err.count("\n") == 0 and "outside the speeds this model was trained on" in err and f"{rpm + 100:.0f}" in err
    # A checkpoint written before the range was stored: no range, no warning.
    old = tmp_path / "old.pt"
    torch.save({k: v for k, v in ckpt.items() if k != "training_rpm"}, old)
    assert main(["diagnose", "--model", str(old), "--signal", str(npz), "--rpm", str(rpm), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["outside_training_speeds"] is None and captured.err == ""


def test_a_tachometer_half_a_percent_off_still_reads_the_generators_lines(learnable):
    # The generator reads lines at the true speed; a record cut at a reported speed 0.4% off
    # smears every line above k ≈ 40. fit_speed finds the speed whose lines hold the energy.
    from learn.diagnose import fit_speed, line_energy_fraction

    sig, rpm, lines = stored_signal(learnable)
    fs = sig.shape[1] * rpm / 120.0
    signals = {c: np.tile(sig[i], 6) for i, c in enumerate(CHANNELS)}
    reported = rpm * 1.004
    smeared = measured_lines(signals, fs, reported, CHANNELS, lines.shape[1])
    scale = lines.max(axis=1, keepdims=True)
    assert np.max(np.abs(smeared - lines) / scale) > 0.05  # what reading at the reported speed gives
    assert line_energy_fraction(signals, fs, reported, CHANNELS, lines.shape[1]) < 0.9
    fitted, share = fit_speed(signals, fs, reported, CHANNELS, lines.shape[1])
    # Speeds closer than a sample per record cut the same samples: the fit is exact to that.
    assert abs(fitted / rpm - 1) < 1.0 / (6 * sig.shape[1]) and share > 1 - 1e-9
    got = measured_lines(signals, fs, fitted, CHANNELS, lines.shape[1])
    assert np.max(np.abs(got - lines) / scale) < 1e-4
    assert fit_speed(signals, fs, rpm, CHANNELS, lines.shape[1]) == (rpm, pytest.approx(1.0, abs=1e-9))
    one = {c: v[: sig.shape[1] + 10] for c, v in signals.items()}  # a single cycle: nothing to fit
    assert fit_speed(one, fs, reported, CHANNELS, lines.shape[1])[0] == reported
    # A record 3% off --rpm: the fit stays in its ±1% window (its lines then hold little energy,
    # which diagnose warns of) instead of reaching past it toward the record's speed.
    for off in (1.03, 0.97):
        fitted, share = fit_speed(signals, fs, rpm * off, CHANNELS, lines.shape[1])
        assert abs(fitted / (rpm * off) - 1) <= 0.01 + 1e-12 and share < 0.9


def test_diagnose_warns_of_a_tachometer_off_and_of_a_record_off_every_speed(model, learnable, tmp_path, capsys):
    import json

    sig, rpm, _ = stored_signal(learnable)
    fs = sig.shape[1] * rpm / 120.0
    npz = write_npz(tmp_path / "rec.npz", sig, fs, cycles=6)
    assert main(["diagnose", "--model", str(model), "--signal", str(npz), "--rpm", str(rpm * 1.008), "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert "half-order lines sit at" in captured.err and "-0.79% from --rpm" in captured.err
    assert out["rpm"] == pytest.approx(rpm * 1.008) and out["rpm_of_lines"] == pytest.approx(rpm, rel=3e-4)
    noise = {c: np.random.default_rng(i).standard_normal(6 * sig.shape[1]) for i, c in enumerate(CHANNELS)}
    np.savez(tmp_path / "noise.npz", sample_rate_hz=fs, **noise)
    assert main(["diagnose", "--model", str(model), "--signal", str(tmp_path / "noise.npz"), "--rpm", str(rpm)]) == 0
    assert "is it a steady record of this engine" in capsys.readouterr().err
