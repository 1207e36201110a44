"""Diagnosis of a measured signal: channel time series → half-order lines → the model's verdict.

The lines are computed as the generator's are for a periodic steady state (physics.md §7): whole
engine cycles, resampled to an integer number of points per cycle (Fourier resampling, so no
leakage), rectangular window, A_k = 2|X_{k·n_c}|. For a periodic record this equals the
generator's exact line integrals; measured noise stays in as it is. The record must be
anti-alias filtered below half its sample rate, as any acquisition system does: the crack's
switch transients ring far above the band, and sampling them raw folds them into the lines.

Files: NPZ with one array per channel (the model's channel names) and ``sample_rate_hz``; or CSV
with a header ``time_s,<channel>,...`` and uniformly spaced times.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from simulate.errors import InputError
from simulate.spectra import amplitude_spectrum

from .calibration import depth_estimates
from .ensemble import load_predictor

POINTS_PER_LINE = 8  # resampled points per period of the top line (the generator stores 8K per cycle)


def read_signal_file(path: str | Path) -> tuple[dict[str, np.ndarray], float]:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--signal {path}: no such file")
    if path.suffix.lower() == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: np.asarray(z[k]) for k in z.files}  # each channel checked by measured_lines
        except Exception as exc:  # zipfile/numpy raise several types for a foreign file
            raise InputError(f"--signal {path}: not a readable NPZ file ({type(exc).__name__})") from None
        rate = data.pop("sample_rate_hz", None)
        if rate is None or rate.size != 1 or rate.dtype.kind not in "iuf":
            raise InputError(f"--signal {path}: needs a scalar 'sample_rate_hz' array (a real number)")
        fs = float(rate.reshape(()))
    elif path.suffix.lower() == ".csv":
        if not path.read_bytes().strip():
            raise InputError(f"--signal {path}: empty file")
        try:
            table = np.genfromtxt(path, delimiter=",", names=True, dtype=float)
        except Exception as exc:  # genfromtxt's message lists each bad row on a line of its own
            raise InputError(f"--signal {path}: not a readable CSV file ({' '.join(str(exc).split())})") from None
        names = table.dtype.names or ()
        if "time_s" not in names:
            raise InputError(f"--signal {path}: the CSV header needs a 'time_s' column")
        t = np.atleast_1d(table["time_s"])
        steps = np.diff(t)
        if t.size < 2 or not np.all(np.isfinite(steps)) or np.ptp(steps) > 1e-6 * abs(steps.mean()) or steps.mean() <= 0:
            raise InputError(f"--signal {path}: time_s must be increasing and uniformly spaced")
        fs = 1.0 / steps.mean()
        data = {n: np.atleast_1d(table[n]).astype(float) for n in names if n != "time_s"}
    else:
        raise InputError(f"--signal {path}: expected a .npz or .csv file")
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f"--signal {path}: sample rate {fs} Hz must be > 0")
    return data, fs


def check_record(signals: dict[str, np.ndarray], fs: float, rpm: float, channels, half_orders: int,
                 band_max_hz: float | None = None, band_min_lines: int = 0) -> tuple[int, int, int]:
    """One InputError line for a record the lines cannot be read from at ``rpm`` (a missing
    channel, a rate at or below twice the top line, channels that are not one real series each or
    differ in length, under one cycle); else (lines in the band at rpm, samples, whole cycles)."""
    from simulate.protocol import band_lines

    if not (math.isfinite(rpm) and rpm > 0):
        raise InputError(f"--rpm {rpm}: must be a finite number > 0")
    missing = [c for c in channels if c not in signals]
    if missing:
        raise InputError(f"--signal: channel {missing[0]!r} is missing (the model needs {', '.join(channels)})")
    half_orders = band_lines(half_orders, band_max_hz, rpm, band_min_lines)
    top_hz = half_orders * rpm / 120.0
    if fs <= 2.0 * top_hz:
        raise InputError(f"--signal: sample rate {fs:g} Hz is too low: line k = {half_orders} at {rpm:g} rpm is "
                         f"{top_hz:g} Hz, so the rate must exceed {2 * top_hz:g} Hz")
    cycle_s = 120.0 / rpm
    for c in channels:
        x = np.asarray(signals[c])
        if x.dtype.kind not in "iuf":
            raise InputError(f"--signal: channel {c!r} holds {x.dtype} values; a channel is real numbers")
        if x.ndim != 1:
            raise InputError(f"--signal: channel {c!r} has shape {x.shape}; a channel is one time series (1-D)")
    lengths = {c: signals[c].size for c in channels}
    n = min(lengths.values())
    if len(set(lengths.values())) != 1:
        raise InputError(f"--signal: channels have different lengths {sorted(set(lengths.values()))}")
    n_cycles = int(math.floor(n / fs / cycle_s + 1e-9))
    if n_cycles < 1:
        raise InputError(f"--signal: {n / fs:.3g} s is shorter than one engine cycle ({cycle_s:.3g} s at {rpm:g} rpm)")
    return half_orders, n, n_cycles


def measured_lines(signals: dict[str, np.ndarray], fs: float, rpm: float, channels, half_orders: int,
                   band_max_hz: float | None = None, band_min_lines: int = 0, with_phases: bool = False,
                   from_start: bool = False):
    """Half-order amplitudes (channels, K), k = 1..K, of whole cycles of measured signals; with
    ``band_max_hz`` (the training protocol's spectra.max_hz) the lines above it are NaN, as the
    generator leaves them. The last whole cycles are used, or with ``from_start`` the first (a
    record that starts at cycle angle 0, for crank-angle phases). ``with_phases``: (amplitudes,
    phases), φ(k) against the analysed segment's first sample, as a ``--store-phases`` file holds them."""
    from scipy.signal import resample

    stored = half_orders
    half_orders, n, n_cycles = check_record(signals, fs, rpm, channels, stored, band_max_hz, band_min_lines)
    cycle_s = 120.0 / rpm
    per_cycle = POINTS_PER_LINE * half_orders
    used = int(round(n_cycles * cycle_s * fs))
    out = np.full((len(channels), stored), np.nan)
    phases = np.full((len(channels), stored), np.nan)
    bins = n_cycles * np.arange(1, half_orders + 1)
    for i, c in enumerate(channels):
        x = np.asarray(signals[c][:used] if from_start else signals[c][n - used:], float)  # whole cycles
        if not np.all(np.isfinite(x)):
            raise InputError(f"--signal: channel {c!r} holds NaN or infinite values")
        y = resample(x, n_cycles * per_cycle)
        out[i, :half_orders] = amplitude_spectrum(y)[bins]
        if with_phases:
            phases[i, :half_orders] = np.angle(np.fft.rfft(y)[bins])
    return (out, phases) if with_phases else out


SPEED_SEARCH = 0.01  # ± relative: the tachometer error the speed fit absorbs (protocols report speeds to ±0.5%)
SPEED_FIT_CYCLES = 8  # the last (or first) cycles the fit reads: enough to resolve, and it stays seconds long
SPEED_WARN = 0.005  # a fitted speed this far from --rpm is outside the reporting error the model learnt
LINE_ENERGY_WARN = 0.8  # below this share on the lines the record is not a steady state of one speed
FIT_TIE = 1e-9  # shares of line energy closer than this are the same fit


def line_energy_fraction(signals, fs: float, rpm: float, channels, half_orders: int, from_start: bool = False,
                         max_cycles: int | None = None) -> float:
    """The share of the record's energy up to line K that lies on the half-order lines, with its
    whole cycles cut and resampled at ``rpm`` as :func:`measured_lines` cuts them; NaN for a record
    of under two cycles (every frequency bin is then a line). A periodic record at ``rpm`` puts all
    of it there but its noise; a speed off by δ moves line k by k·δ·n_c bins and spreads it."""
    from scipy.signal import resample

    cycle_s = 120.0 / rpm
    n = min(np.asarray(signals[c]).size for c in channels)
    n_cycles = int(math.floor(n / fs / cycle_s + 1e-9))
    if max_cycles is not None:
        n_cycles = min(n_cycles, max_cycles)
    if n_cycles < 2:
        return math.nan
    used = int(round(n_cycles * cycle_s * fs))
    on = total = 0.0
    for c in channels:
        x = np.asarray(signals[c], float)
        x = x[:used] if from_start else x[n - used:]
        power = np.abs(np.fft.rfft(resample(x, n_cycles * POINTS_PER_LINE * half_orders))) ** 2
        band = power[1: n_cycles * half_orders + 1]
        on += band[n_cycles - 1:: n_cycles].sum()
        total += band.sum()
    return float(on / total) if total > 0 else math.nan


def fit_speed(signals, fs: float, rpm: float, channels, half_orders: int, from_start: bool = False):
    """The speed within ±SPEED_SEARCH of ``rpm`` whose half-order lines hold the most of the
    record's energy (:func:`line_energy_fraction` on its last SPEED_FIT_CYCLES cycles), and that
    share. The generator reads its lines at the true speed and gives the model the reported one,
    so diagnose does the same: a tachometer 0.2% off would otherwise move the top lines of a few
    cycles' record by a frequency bin and more (k·δ·n_c bins) and smear them over their
    neighbours. ``(rpm, nan)`` for a record of under two cycles, where the fit has nothing to go on.

    Coarse to fine: a scan on two cycles (whose lines are wide, so the scan is short and cheap),
    a scan on SPEED_FIT_CYCLES around its best, then a bounded Brent search; each scan steps a
    quarter of the speed change that moves the top line one bin."""
    from scipy.optimize import minimize_scalar

    n = min(np.asarray(signals[c]).size for c in channels)

    def cycles(r):
        return int(math.floor(n / fs / (120.0 / r) + 1e-9))

    def share(r, cap=SPEED_FIT_CYCLES):
        return line_energy_fraction(signals, fs, r, channels, half_orders, from_start, cap)

    at_rpm = share(rpm)
    if math.isnan(at_rpm):
        return rpm, math.nan

    # Every stage stays inside the window: a record far off --rpm (the wrong tachometer channel,
    # another engine order) would otherwise be "fitted" up to a few tenths of a percent past it.
    low, high = rpm * (1.0 - SPEED_SEARCH), rpm * (1.0 + SPEED_SEARCH)

    def scan(centre, half_width, cap):
        step = 0.25 / (half_orders * min(cycles(rpm), cap))
        grid = np.clip(centre * (1.0 + np.arange(-half_width, half_width + 0.5 * step, step)), low, high)
        values = np.array([share(r, cap) for r in grid])
        values = np.where(np.isnan(values), -1.0, values)
        return float(grid[int(np.argmax(values))]), step, grid, values

    coarse, coarse_step, _, _ = scan(rpm, SPEED_SEARCH, 2)
    best, step, grid, values = scan(coarse, 2 * coarse_step, SPEED_FIT_CYCLES)
    candidates = [(float(v), float(r)) for v, r in zip(values, grid)]
    fit = minimize_scalar(lambda r: -share(r), bounds=(max(low, best * (1 - step)), min(high, best * (1 + step))),
                          method="bounded", options={"xatol": rpm * step * 1e-3})
    candidates.append((float(-fit.fun), float(fit.x)))
    top = max(v for v, _ in candidates)
    if at_rpm >= top - FIT_TIE:
        return rpm, at_rpm
    # Speeds closer than a sample's worth of cycle length cut the same segment and tie: of the
    # tied best, the one that keeps the most whole cycles of the record, then the nearest to rpm.
    tied = [r for v, r in candidates if v >= top - FIT_TIE]
    fitted = max(tied, key=lambda r: (cycles(r), -abs(r - rpm)))
    return fitted, share(fitted)


def diagnose(model_path, signal_path, rpm: float, top: int = 3) -> dict:
    predictor = load_predictor(model_path)  # one run, or an ensemble of runs (learn.ensemble)
    ckpt = predictor.ckpt
    signals, fs = read_signal_file(signal_path)
    # Crank-angle phases and phasors need the record to start at cycle angle 0 (a once-per-cycle mark): its
    # first whole cycles are read; cross-channel phases and amplitudes take the last ones.
    needs = predictor.record_needs()
    # The lines at the record's own speed (the generator's are at the true one), once the record
    # passes measured_lines' checks at the reported speed; the model is given the reported speed.
    fit_lines, _, _ = check_record(signals, fs, rpm, ckpt["channels"], ckpt["half_orders"], ckpt.get("band_max_hz"),
                                   int(ckpt.get("band_min_lines", 0)))
    line_rpm, on_lines = fit_speed(signals, fs, rpm, ckpt["channels"], fit_lines, needs["from_start"])
    lines = measured_lines(signals, fs, line_rpm, ckpt["channels"], ckpt["half_orders"], ckpt.get("band_max_hz"),
                           int(ckpt.get("band_min_lines", 0)), needs["with_phases"], needs["from_start"])
    lines, phases = lines if needs["with_phases"] else (lines, None)
    out = predictor.outputs_from_lines(lines, phases, rpm)
    from scipy.special import expit

    prob = float(expit(out["presence"][0] / ckpt["temperature"]))
    median, low, high = depth_estimates(out["depth"], ckpt["depth_interval_margin"])
    logits = out["location"][0]
    p_web = np.exp(logits - logits.max())
    p_web /= p_web.sum()
    order = np.argsort(p_web)[::-1][:top]
    trained = ckpt.get("training_rpm")  # absent from checkpoints written before it was stored
    return {"presence_probability": prob,
            "depth_ratio": float(median[0]), "depth_interval_90": [float(low[0]), float(high[0])],
            "webs": [{"element": int(ckpt["web_elements"][i]), "probability": float(p_web[i])} for i in order],
            "rpm": rpm, "rpm_of_lines": line_rpm,
            "line_energy_fraction": None if math.isnan(on_lines) else on_lines,
            "sample_rate_hz": fs, "cycles_used": int(math.floor(
                min(np.asarray(signals[c]).size for c in ckpt["channels"]) / fs / (120.0 / line_rpm) + 1e-9)),
            "model_runs": len(predictor.members),  # 1, or the members of an ensemble
            "training_rpm_range": trained,
            "outside_training_speeds": None if trained is None else bool(not trained[0] <= rpm <= trained[1])}
