"""Model inputs and dataset reading (learn/data.py): the fixed-Hz view against closed forms, blocks, corrupted files."""

import re

import numpy as np
import pytest

from learn.data import hz_view, model_inputs
from simulate.errors import InputError


def lines_at(rpm, k, level_of_hz):
    """(n, 1, k) levels of half-order lines k·rpm/120 Hz, n speeds."""
    f = np.arange(1, k + 1)[None, :] * np.asarray(rpm, float)[:, None] / 120.0
    return level_of_hz(f)[:, None, :]


def test_hz_view_reads_lines_linear_in_frequency_exactly_and_nan_outside_them():
    rpm, k, step = np.array([600.0, 1200.0, 2400.0]), 40, 5.0
    grid = hz_view(lines_at(rpm, k, lambda f: 3.0 + 0.01 * f), rpm, step)[:, 0]
    f = np.arange(1, k + 1) * step
    for i, r in enumerate(rpm):
        first, last = r / 120.0, k * r / 120.0  # the lines' span in Hz
        inside = (f >= first) & (f <= last)
        assert np.allclose(grid[i, inside], 3.0 + 0.01 * f[inside], atol=1e-5)  # linear: interpolation is exact
        assert np.all(np.isnan(grid[i, ~inside]))
    assert np.isfinite(grid[0, -1])  # 600 rpm: the grid's last point is the last line itself (200 Hz)


def test_hz_view_keeps_a_resonance_at_its_frequency_at_any_speed():
    # A resonance peak fixed in Hz (a parabola in log level, 1 kHz): in the order domain its line
    # moves with the speed; on the Hz grid it stays at 1 kHz, within linear interpolation's error
    # bound h²/8·|g''| for line spacing h (the largest here: 2,700 rpm, h = 22.5 Hz).
    g = lambda f: -((f - 1000.0) / 300.0) ** 2
    rpm, k, step = np.array([900.0, 1800.0, 2700.0]), 200, 10.0
    lines = lines_at(rpm, k, g)
    grid = hz_view(lines, rpm, step)[:, 0]
    f = np.arange(1, k + 1) * step
    bound = (2700.0 / 120.0) ** 2 / 8 * 2 / 300.0 ** 2
    both = np.all(np.isfinite(grid), axis=0)
    assert both.sum() > 100 and np.max(np.abs(grid[:, both] - g(f[both]))) <= bound + 1e-6
    peak_hz = f[np.argmax(np.nan_to_num(grid, nan=-np.inf), axis=1)]
    assert np.all(np.abs(peak_hz - 1000.0) <= step)  # at 1 kHz (± one grid step) at every speed
    assert len(set(np.argmax(lines[:, 0], axis=1))) == 3  # while the order lines' peak moves


def test_hz_view_leaves_lines_above_a_band_nan_and_model_inputs_put_it_last():
    rpm, k = np.array([1200.0]), 60
    lines = lines_at(rpm, k, lambda f: 1.0 + 0 * f)
    lines[..., 30:] = np.nan  # above a band fixed in Hz (spectra.max_hz = 300 Hz at 1,200 rpm)
    grid = hz_view(lines, rpm, 5.0)[0, 0]
    f = np.arange(1, k + 1) * 5.0
    assert np.all(grid[(f >= 10.0) & (f <= 300.0)] == 1.0) and np.all(np.isnan(grid[f > 300.0]))
    spectra = 10.0 ** np.random.default_rng(0).normal(size=(4, 2, k))
    rpm4 = np.array([600.0, 900.0, 1200.0, 1500.0])
    x = model_inputs(spectra, True, rpm=rpm4, hz_step=5.0)
    plain = model_inputs(spectra, True)
    assert x.shape == (4, 6, k) and np.array_equal(x[:, :4], plain)
    assert np.array_equal(x[:, 4:], hz_view(plain[:, 2:], rpm4, 5.0), equal_nan=True)


def test_lower_snr_gives_the_rice_law_of_the_lower_snr_whatever_the_stored_phase():
    """A line of amplitude A measured with circular complex noise of power r² (per component
    σ₁² = r²/2) is Rice(A/σ₁, σ₁); lowered by Δ dB its law must be Rice(A/σ₂, σ₂) with σ₂² = σ₁²·10^(Δ/10)
    — the law of a fresh measurement at the lower SNR (scipy.stats.rice, the closed form)."""
    from scipy import stats

    from learn.data import lower_snr

    rng = np.random.default_rng(5)
    n, amplitude, rms, snr, target = 40_000, 3.0, 1.2, 30.0, 24.0
    s1 = rms / np.sqrt(2)
    stored = np.abs(amplitude * np.exp(1j * rng.uniform(0, 2 * np.pi, n)) + s1 * (rng.standard_normal(n) + 1j * rng.standard_normal(n)))
    lowered = lower_snr(stored.reshape(n, 1, 1), np.full((n, 1), rms), np.full(n, snr), np.full(n, target), rng)[:, 0, 0]
    s2 = s1 * np.sqrt(10 ** ((snr - target) / 10))
    assert stats.kstest(lowered, stats.rice(amplitude / s2, scale=s2).cdf).pvalue > 0.01
    assert stats.kstest(stored, stats.rice(amplitude / s2, scale=s2).cdf).pvalue < 1e-6  # the test can tell the two
    assert np.mean(lowered ** 2) == pytest.approx(amplitude ** 2 + 2 * s2 ** 2, rel=0.02)  # E|A + n|² = A² + E|n|²
    # Not lowered (target = SNR) or a line outside the band (NaN): unchanged.
    same = lower_snr(stored[:5].reshape(5, 1, 1), np.full((5, 1), rms), np.full(5, snr), np.full(5, snr), rng)
    assert np.allclose(same[:, 0, 0], stored[:5], rtol=1e-6)
    assert np.isnan(lower_snr(np.full((1, 1, 2), np.nan), np.ones((1, 1)), np.array([30.0]), np.array([20.0]), rng)).all()


def test_raise_line_noise_gives_each_channel_the_rice_law_of_its_total_noise():
    """Per channel, extra circular noise of RMS e on a line stored with noise RMS r must give the
    law of one measurement with noise RMS √(r² + e²): Rice(A/σ, σ), σ² = (r² + e²)/2 (scipy's closed
    form) — the matched-noise copy of benchmarks/matched_noise.py relies on it, channel by channel."""
    from scipy import stats

    from learn.data import raise_line_noise

    rng = np.random.default_rng(6)
    n, amplitude = 40_000, 2.0
    rms = np.array([0.5, 1.0])  # stored noise, two channels
    extra = np.array([1.5, 0.0])  # channel 1 keeps its noise
    s1 = rms / np.sqrt(2)
    phase = rng.uniform(0, 2 * np.pi, (n, 2))
    stored = np.abs(amplitude * np.exp(1j * phase) + s1 * (rng.standard_normal((n, 2)) + 1j * rng.standard_normal((n, 2))))
    raised = raise_line_noise(stored[:, :, None], np.broadcast_to(extra, (n, 2)), rng)[:, :, 0]
    for c in range(2):
        s = np.sqrt((rms[c] ** 2 + extra[c] ** 2) / 2)
        assert stats.kstest(raised[:, c], stats.rice(amplitude / s, scale=s).cdf).pvalue > 0.01
    assert np.allclose(raised[:, 1], stored[:, 1], rtol=1e-6)  # no extra noise: the record as stored


def test_thin_webs_drops_only_a_seeded_share_of_the_named_webs_cracked_training_samples():
    from types import SimpleNamespace

    from learn.data import thin_webs
    from simulate.errors import InputError

    rng = np.random.default_rng(0)
    n = 400
    cracked = rng.random(n) < 0.7
    web = np.where(cracked, rng.integers(0, 8, n), -1)
    table = SimpleNamespace(web_elements=(5, 7, 14, 16, 23, 25, 32, 34), cracked=cracked, web=web)
    train = np.sort(rng.permutation(n)[:280])
    at_end = train[cracked[train] & np.isin(web[train], [0, 7])]  # elements 5 and 34
    kept = thin_webs(table, train, (5, 34), 0.5, seed=1)
    assert set(kept) <= set(train)
    dropped = np.setdiff1d(train, kept)
    assert set(dropped) <= set(at_end)  # nothing else is touched: healthy, other webs
    assert at_end.size - dropped.size == round(0.5 * at_end.size)
    assert np.array_equal(kept, thin_webs(table, train, (5, 34), 0.5, seed=1))  # seeded
    assert not np.array_equal(kept, thin_webs(table, train, (5, 34), 0.5, seed=2))
    assert np.array_equal(thin_webs(table, train, (5, 34), 1.0, seed=1), train)
    # a smaller share keeps a subset of a larger one's: the points of one curve are nested
    assert set(thin_webs(table, train, (5, 34), 0.25, seed=1)) <= set(kept)
    with pytest.raises(InputError, match=r"thin_webs = \[5, 6\]: element 6 is not one of"):
        thin_webs(table, train, (5, 6), 0.5, seed=1)
    with pytest.raises(InputError, match="thin_keep = 0.0"):
        thin_webs(table, train, (5,), 0.0, seed=1)


def test_cross_channel_phases_do_not_see_a_time_shift_and_crank_angle_phases_do():
    """A record shifted by τ moves line k of every channel by k·Ω₁τ (Ω₁ the first line's angular
    frequency): φ_c(k) − φ_0(k) is unchanged, φ_c(k) is not. Rows are cos and sin of the angles,
    between the healthy-table and fixed-Hz rows; a line outside the band stays NaN."""
    from learn.data import input_groups, phase_row_count, phase_rows

    rng = np.random.default_rng(4)
    n, c, k = 3, 4, 50
    phases = rng.uniform(-np.pi, np.pi, (n, c, k))
    phases[:, :, 40:] = np.nan
    shift = np.arange(1, k + 1) * 0.37  # k·Ω₁τ
    moved = np.mod(phases + shift + np.pi, 2 * np.pi) - np.pi
    cross, cross_moved = phase_rows(phases, "cross_channel"), phase_rows(moved, "cross_channel")
    assert cross.shape == (n, phase_row_count(c, "cross_channel"), k) == (n, 2 * (c - 1), k)
    assert np.allclose(cross[..., :40], cross_moved[..., :40], atol=1e-6) and np.all(np.isnan(cross[..., 40:]))
    assert np.allclose(cross[:, 0, :40], np.cos(phases[:, 1, :40] - phases[:, 0, :40]), atol=1e-6)
    assert np.allclose(cross[:, c - 1, :40], np.sin(phases[:, 1, :40] - phases[:, 0, :40]), atol=1e-6)
    crank, crank_moved = phase_rows(phases, "crank_angle"), phase_rows(moved, "crank_angle")
    assert crank.shape == (n, 2 * c, k) and not np.allclose(crank[..., :40], crank_moved[..., :40], atol=0.1)
    assert np.allclose(crank[..., :40] ** 2 + np.roll(crank, c, axis=1)[..., :40] ** 2, 1.0, atol=1e-6)

    spectra = 10.0 ** rng.normal(size=(n, c, k))
    x = model_inputs(spectra, True, rpm=np.full(n, 1200.0), hz_step=5.0, phases="cross_channel", line_phases=phases)
    groups = input_groups(c, True, hz_step=5.0, phases="cross_channel")
    assert list(groups) == ["log lines", "relative lines", "line phases", "fixed-Hz view"]
    assert x.shape == (n, sum(len(r) for r in groups.values()), k)
    assert np.array_equal(x[:, groups["line phases"]], cross, equal_nan=True)
    assert np.array_equal(x[:, groups["fixed-Hz view"]], hz_view(model_inputs(spectra, True)[:, c:], np.full(n, 1200.0), 5.0),
                          equal_nan=True)
    with pytest.raises(InputError, match="phase_inputs"):
        model_inputs(spectra, True, phases="cross_channel")  # phases asked for, none given
    with pytest.raises(InputError, match="phase_inputs"):
        phase_rows(phases, "polar")


def test_phasor_rows_are_each_line_as_a_complex_number_free_of_the_channel_gain():
    """phase_inputs = phasor: rows asinh(A cos φ / s), asinh(A sin φ / s), s = PHASOR_SCALE × the
    record-channel's RMS line. Undone by sinh they give back each line's phase exactly and its
    power in units of s², whose mean over the band is 1/PHASOR_SCALE² (RMS definition); a sensor's
    gain cancels; a line outside the band stays NaN; the record's amplitudes are required."""
    from learn.data import PHASOR_SCALE, phase_row_count, phase_rows

    rng = np.random.default_rng(7)
    n, c, k = 3, 4, 60
    amp = 10.0 ** rng.normal(-1.0, 1.0, (n, c, k))
    phases = rng.uniform(-np.pi, np.pi, (n, c, k))
    amp[:, :, 50:] = phases[:, :, 50:] = np.nan
    rows = phase_rows(phases, "phasor", amp)
    assert rows.shape == (n, phase_row_count(c, "phasor"), k) == (n, 2 * c, k)
    re, im = np.sinh(rows[:, :c, :50].astype(float)), np.sinh(rows[:, c:, :50].astype(float))
    assert np.allclose(np.angle(np.exp(1j * (np.arctan2(im, re) - phases[..., :50]))), 0.0, atol=1e-5)
    power = re ** 2 + im ** 2
    assert np.allclose(power.mean(axis=-1), 1.0 / PHASOR_SCALE ** 2, rtol=1e-4)
    assert np.allclose(power / amp[..., :50] ** 2, power[..., :1] / amp[..., :1] ** 2, rtol=1e-4)
    gain = np.array([1.0, 3.0, 0.01, 250.0])[None, :, None]
    assert np.allclose(phase_rows(phases, "phasor", amp * gain), rows, atol=1e-5, equal_nan=True)
    assert np.all(np.isnan(rows[..., 50:]))
    with pytest.raises(InputError, match="amplitudes"):
        phase_rows(phases, "phasor")


def test_a_transplanted_signature_adds_to_each_lines_phasor_and_keeps_the_records_band():
    from learn.data import transplant_signatures

    rng = np.random.default_rng(0)
    amp, phase = rng.uniform(0.1, 2.0, (3, 2, 8)), rng.uniform(-np.pi, np.pi, (3, 2, 8))
    amp[0, :, 6:] = np.nan  # the record's band ends at line 6
    phase[0, :, 6:] = np.nan
    sig = (rng.normal(size=(3, 2, 8)) + 1j * rng.normal(size=(3, 2, 8))) * 0.1
    sig[1, :, 7:] = np.nan  # the signature's band ends at line 7
    a, p = transplant_signatures(amp, phase, sig)
    z = amp * np.exp(1j * phase) + np.where(np.isnan(sig), 0, sig)
    ok = ~np.isnan(amp)
    assert np.allclose(a[ok], np.abs(z[ok]), rtol=1e-6) and np.allclose(np.exp(1j * p[ok]), np.exp(1j * np.angle(z[ok])), atol=1e-6)
    assert np.all(np.isnan(a[0, :, 6:]))
    assert np.allclose(a[1, :, 7:], amp[1, :, 7:]) and np.allclose(p[1, :, 7:], phase[1, :, 7:])  # no signature: the record
    # No crack, no change; a signature of the record's own phasor doubles its amplitude, keeps its phase.
    a0, p0 = transplant_signatures(amp, phase, np.zeros_like(sig))
    assert np.allclose(a0[ok], amp[ok]) and np.allclose(np.exp(1j * p0[ok]), np.exp(1j * phase[ok]))
    a2, p2 = transplant_signatures(amp, phase, np.nan_to_num(amp * np.exp(1j * phase)))
    assert np.allclose(a2[ok], 2 * amp[ok], rtol=1e-6) and np.allclose(np.exp(1j * p2[ok]), np.exp(1j * phase[ok]), atol=1e-6)


def test_rpm_partners_lie_within_the_tolerance_or_are_minus_one():
    from learn.data import rpm_partners

    rng = np.random.default_rng(1)
    pool = rng.uniform(600, 3000, 500)
    wanted = np.concatenate([rng.uniform(600, 3000, 200), [100.0, 5000.0]])
    got = rpm_partners(wanted, pool, 0.005, rng)
    assert np.all(got[-2:] == -1)
    found = got[:-2] >= 0
    assert found.mean() > 0.8
    assert np.all(np.abs(pool[got[:-2][found]] / wanted[:-2][found] - 1) <= 0.005 + 1e-12)
    # Every speed with a partner gets one; and draws spread over the window, not always its first entry.
    has = np.array([np.any(np.abs(pool / w - 1) <= 0.005) for w in wanted[:-2]])
    assert np.array_equal(found, has)
    picks = {int(rpm_partners(np.array([1800.0]), pool, 0.05, np.random.default_rng(s))[0]) for s in range(30)}
    assert len(picks) > 5


@pytest.mark.parametrize("block_chunks", [1, 2, 32])
def test_read_features_in_any_block_size_is_model_inputs_of_the_rows_asked_in_their_order(learnable, monkeypatch,
                                                                                           block_chunks):
    """The reference: every row's spectra and phases read whole, model_inputs of them, then the rows
    picked. read_features reads blocks of chunks and must give the same bits in the order asked."""
    import h5py

    from learn import data

    with h5py.File(learnable, "r") as f:
        spectra, phases = f["spectra"][:], f["spectra_phase"][:]
        chunk = f["spectra"].chunks[0]
    assert spectra.shape[0] > 2 * chunk  # several chunks, so the blocks have edges to get wrong
    rows = np.random.default_rng(3).permutation(spectra.shape[0])[: spectra.shape[0] - 5]  # unsorted, with gaps
    monkeypatch.setattr(data, "READ_BLOCK_CHUNKS", block_chunks)
    for kwargs in ({}, {"relative": True, "phases": "crank_angle"}, {"relative": True, "absolute": False}):
        expected = data.model_inputs(spectra, kwargs.get("relative", False), absolute=kwargs.get("absolute", True),
                                     phases=kwargs.get("phases"), line_phases=phases)[rows]
        got = data.read_features(learnable, rows, **kwargs)
        np.testing.assert_array_equal(got, expected)


def whole_array_statistics(x):
    """The reference: Normalizer's statistics as whole-array numpy (before they were read in blocks)."""
    if np.isnan(x).any():
        carried = np.maximum((~np.isnan(x)).sum(axis=0), 1)
        mean = np.nansum(x, axis=0) / carried
        std = np.sqrt(np.nansum((x - mean) ** 2, axis=0) / carried)
        std = np.where(np.isnan(x).all(axis=0), 1.0, std)
        mean = mean.astype(np.float32)
    else:
        mean, std = x.mean(axis=0), x.std(axis=0)
    return mean, np.where(std > 1e-6, std, 1.0).astype(np.float32)


@pytest.mark.parametrize("band", [False, True])
def test_normalizer_in_blocks_is_the_whole_array_statistics_bit_for_bit(monkeypatch, band):
    """Blocks of 7 rows over 600 samples, a subset of rows in no order, with (band) and without NaN
    lines — also a line no sample carries and a constant line — and apply, also in place."""
    from learn import data

    monkeypatch.setattr(data, "NORMALIZER_BLOCK", 7)
    rng = np.random.default_rng(5)
    x = (rng.standard_normal((600, 3, 50)) * rng.uniform(0.1, 30, (3, 50)) + rng.uniform(-8, 2, (3, 50))).astype(np.float32)
    x[:, 1, 7] = -2.5  # constant: std 1
    if band:
        x[rng.random(600) < 0.4, :, 40:] = np.nan  # lines above a band in 40% of the samples
        x[:, 2, 49] = np.nan  # carried by none: mean 0, std 1
    rows = rng.permutation(600)[:451]
    rpm = rng.uniform(600, 3000, 600)
    norm = data.Normalizer.fit(x, rpm, rows=rows)
    mean, std = whole_array_statistics(x[rows])
    np.testing.assert_array_equal(norm.mean, mean)
    np.testing.assert_array_equal(norm.std, std)
    assert (norm.rpm_mean, norm.rpm_std) == (float(rpm[rows].mean()), float(rpm[rows].std()))
    expected = ((x - mean) / std).astype(np.float32)
    expected = np.nan_to_num(expected, nan=0.0) if np.isnan(expected).any() else expected
    z, r = norm.apply(x, rpm)
    np.testing.assert_array_equal(z, expected)
    np.testing.assert_array_equal(r, ((rpm - norm.rpm_mean) / norm.rpm_std).astype(np.float32))
    x64 = x.astype(np.float64)  # not float32: the whole-array form, rounded once
    np.testing.assert_array_equal(norm.apply(x64, rpm)[0], np.nan_to_num(((x64 - mean) / std).astype(np.float32), nan=0.0))
    own = x.copy()
    z2, _ = norm.apply(own, rpm, overwrite=True)
    assert z2 is own
    np.testing.assert_array_equal(z2, expected)


@pytest.mark.parametrize("dataset, value, message", [
    ("spectra", np.nan, "amplitude nan inside its band"),
    ("spectra", -1e-3, "amplitude -0.001 inside its band"),
    ("spectra", np.inf, "amplitude inf inside its band"),
    ("spectra_phase", np.nan, "phase nan inside its band"),
])
def test_a_line_the_generator_cannot_write_is_refused_by_every_reader(learnable, tmp_path, dataset, value, message):
    # A value written into a complete file by something else passes fletcher32. Inside a band the
    # generator writes finite amplitudes ≥ 0 and finite phases; every reader names the first
    # offending line instead of training on it as "outside the band" or crashing in a baseline.
    import shutil

    import h5py

    from learn.data import Normalizer, SpectraDataset, read_features, read_lines, read_spectra, read_table

    bad = tmp_path / "bad.h5"
    shutil.copy(learnable, bad)
    table = read_table(bad)
    row = int(table.index[7])
    with h5py.File(bad, "r+") as f:
        f[dataset][row, 1, 4] = value
    where = f"sample {row}, channel 1, half-order 5: {message}"
    readers = [lambda: read_features(bad, table.index, phases="crank_angle"), lambda: read_lines(bad, table.index)]
    if dataset == "spectra":
        readers += [lambda: read_features(bad, table.index), lambda: read_spectra(bad, table.index)]
    for reader in readers:
        with pytest.raises(InputError, match=where):
            reader()
    clean = read_features(learnable, table.index[:4])  # the untouched rows of a file read as before
    norm = Normalizer.fit(clean, table.rpm[:4])
    items = SpectraDataset(table, np.arange(len(table)), norm, phases="crank_angle")
    with pytest.raises(InputError, match=where):
        items[7]
    assert read_features(learnable, table.index).shape[0] == len(table)


@pytest.mark.parametrize("field, value, cracked, message", [
    ("params/rpm_measured", np.nan, None, "params/rpm_measured of sample {row} is nan: the generator writes a finite speed > 0"),
    ("params/rpm", -5.0, None, "params/rpm of sample {row} is -5"),
    ("labels/depth_ratio", 1.5, True, "labels/depth_ratio of sample {row} is 1.5"),
    ("labels/depth_ratio", 0.1, False, "labels/depth_ratio of sample {row} is 0.1: the generator writes in [0, 1), 0 for a healthy"),
    ("labels/web_index", 9, True, "labels/web_index of sample {row} is 9"),
    ("labels/crack_present", 2, None, "labels/crack_present of sample {row} is 2"),
])
def test_labels_the_generator_cannot_write_are_refused(learnable, tmp_path, field, value, cracked, message):
    import shutil

    import h5py

    from learn.data import read_table

    bad = tmp_path / "bad.h5"
    shutil.copy(learnable, bad)
    table = read_table(bad)
    pick = np.flatnonzero(table.cracked if cracked is None or cracked else ~table.cracked)[0]
    row = int(table.index[pick])
    with h5py.File(bad, "r+") as f:
        f[field][row] = value
    with pytest.raises(InputError, match=re.escape(message.format(row=row))):
        read_table(bad)
