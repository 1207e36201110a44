"""From a dataset file to model inputs: splits by simulation, features, normalisation.

Every sample of a ``crankcrack generate`` file is one simulation, so every split here is a split
of simulations. Inputs are in the order domain — log half-order amplitudes, so a crack's lines sit
in fixed bins at any speed — plus the *reported* rpm (resonances stay fixed in Hz, so the model
needs the speed), and optionally the same lines relative to the protocol's nominal healthy engine
at the sample's speed and fitted load (a ``crankcrack healthy-table`` file:
simulate/healthy_table.py). Normalisation statistics come from the training split only.

:class:`SpectraDataset` reads lazily: the HDF5 file is opened in each DataLoader worker process on
first use (an h5py handle must not cross a fork) and whole HDF5 chunks are cached, since a chunk
is decompressed as a unit anyway.
"""

from __future__ import annotations

import hashlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from simulate.atomic import written_whole
from simulate.dataset import OK, dataset_hash, open_dataset, read  # noqa: F401  (dataset_hash: learn's name for it)
from simulate.errors import InputError

LOG_FLOOR = 1e-12  # relative to the channel's largest line: only noise-free paper data reaches it


@dataclass(frozen=True, eq=False)
class Table:
    """The samples of one file that simulated successfully, as arrays (labels and side data)."""

    path: str
    index: np.ndarray  # rows in the file
    cracked: np.ndarray  # bool
    depth: np.ndarray  # a/h (0 healthy)
    web: np.ndarray  # web index, -1 healthy
    rpm: np.ndarray  # reported rpm (the input)
    rpm_true: np.ndarray
    snr_db: np.ndarray
    channels: tuple[str, ...]
    web_elements: tuple[int, ...]
    half_orders: int
    schema_version: int
    band_max_hz: float | None = None  # the protocol's spectra.max_hz (lines above it at each speed are NaN)
    band_min_lines: int = 0  # the protocol's spectra.min_half_orders (lines always carried with max_hz)

    def __len__(self):
        return self.index.size


def read_table(path) -> Table:
    with open_dataset(path) as f:
        ok = np.flatnonzero(read(f, "meta/status") == OK)
        channels = tuple(c.decode() if isinstance(c, bytes) else str(c) for c in read(f, "axes/channel"))
        max_hz, min_lines = _band(f.attrs["config_toml"])
        present = read(f, "labels/crack_present")[ok]
        table = Table(
            path=str(path), index=ok, cracked=present == 1,
            depth=read(f, "labels/depth_ratio")[ok], web=read(f, "labels/web_index")[ok].astype(np.int64),
            rpm=read(f, "params/rpm_measured")[ok], rpm_true=read(f, "params/rpm")[ok],
            snr_db=read(f, "params/snr_db")[ok], channels=channels,
            web_elements=tuple(int(w) for w in f.attrs["web_elements"]), half_orders=f["spectra"].shape[2],
            schema_version=int(f.attrs["schema_version"]), band_max_hz=max_hz, band_min_lines=min_lines)
    _check_labels(table, present)
    return table


def _check_labels(t: Table, present: np.ndarray) -> None:
    """Refuse labels and speeds the generator cannot write (a file edited by something else):
    one line naming the field and the first sample, as for its lines (:class:`_LineCheck`)."""
    with np.errstate(invalid="ignore"):
        checks = (
            ("labels/crack_present", ~np.isin(present, (0, 1)), present, "0 or 1"),
            ("labels/depth_ratio", ~((t.depth >= 0) & (t.depth < 1) & (t.cracked | (t.depth == 0))), t.depth,
             "in [0, 1), 0 for a healthy sample"),
            ("labels/web_index", np.where(t.cracked, (t.web < 0) | (t.web >= len(t.web_elements)), t.web != -1), t.web,
             f"0..{len(t.web_elements) - 1} for a cracked sample, -1 for a healthy one"),
            ("params/rpm", ~(np.isfinite(t.rpm_true) & (t.rpm_true > 0)), t.rpm_true, "a finite speed > 0"),
            ("params/rpm_measured", ~(np.isfinite(t.rpm) & (t.rpm > 0)), t.rpm, "a finite speed > 0"),
        )
    for name, bad, values, allowed in checks:
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"{t.path}: {name} of sample {int(t.index[i])} is {float(values[i]):g}: the generator "
                             f"writes {allowed} (a corrupted file)")


def _band(config_toml: str) -> tuple[float | None, int]:
    """The protocol's band: spectra.max_hz (None: every stored line) and spectra.min_half_orders."""
    import tomllib

    spectra = tomllib.loads(str(config_toml)).get("spectra", {})
    value = spectra.get("max_hz")
    return (None if value is None else float(value)), int(spectra.get("min_half_orders", 0))


def log_spectra(spectra: np.ndarray) -> np.ndarray:
    """log10 of the amplitudes, floored at LOG_FLOOR × each sample-channel's largest line.

    Lines outside a sample's band (a protocol with ``spectra.max_hz``) are NaN and stay NaN."""
    spectra = np.asarray(spectra, np.float64)
    top = np.nanmax(spectra, axis=-1, keepdims=True)  # = np.max where no line is NaN (a max is exact)
    return np.log10(np.maximum(spectra, LOG_FLOOR * np.maximum(top, 1e-300))).astype(np.float32)


IN_BAND = 40  # the paper's excited band: its mean log level measures the load, not the crack


def hz_view(levels: np.ndarray, rpm: np.ndarray, hz_step: float) -> np.ndarray:
    """Line levels (n, c, K) read on a fixed frequency grid f_j = j·hz_step, j = 1..K, by linear
    interpolation between the two half-order lines either side (line k at k·rpm/120 Hz).

    In the order domain a resonance, fixed in Hz, sits at a line that moves with the speed; on
    this grid it stays put, at every speed — also at speeds the network was not trained at
    (docs/classifier.md, "Speed extrapolation"). NaN where a grid point lies below the first line or beyond
    the last carried one."""
    levels = np.asarray(levels, np.float32)
    k = levels.shape[-1]
    u = (np.arange(1, k + 1) * hz_step)[None, :] / (np.asarray(rpm, float)[:, None] / 120.0)  # fractional line number
    lo = np.floor(u).astype(np.int64)  # the line at or below f_j (1-based); lo + 1 above it
    w = (u - lo).astype(np.float32)[:, None, :]
    take = lambda line: np.take_along_axis(levels, np.broadcast_to(np.clip(line - 1, 0, k - 1)[:, None, :], levels.shape), -1)
    # On a line itself (w = 0) its level alone: the next one may be NaN (above a band) or absent.
    grid = np.where(w == 0, take(lo), (1 - w) * take(lo) + w * take(lo + 1))
    outside = (lo < 1) | (lo > k) | ((lo == k) & (w[:, 0, :] > 0))
    grid[np.broadcast_to(outside[:, None, :], grid.shape)] = np.nan
    return grid


PHASE_INPUTS = ("none", "cross_channel", "crank_angle", "phasor")
CRANK_REFERENCED = ("crank_angle", "phasor")  # modes whose phases are read against the cycle's start
PHASOR_SCALE = 0.03  # phasor rows in units of 3% of the record-channel's RMS line: about its noise at 30 dB


def uses_phases(mode: str | None) -> bool:
    """Whether a ``phase_inputs`` mode reads the lines' phases (None, from older checkpoints, is "none")."""
    return mode not in (None, "none")


def phase_rows(phases: np.ndarray, mode: str, amplitudes: np.ndarray | None = None) -> np.ndarray:
    """Phase inputs (n, rows, K) from the lines' phases (n, c, K) (a ``--store-phases`` file's
    ``spectra_phase``): cos and sin of each angle, so that the wrap at ±π is no edge.

    ``cross_channel``: each channel's phase against the first channel's at the same line,
    φ_c(k) − φ_0(k), c = 1..c−1 — a time shift of the record moves every channel's line k alike, so
    these need no crank-angle reference, only simultaneous channels. ``crank_angle``: each line's
    phase against the cycle's start, φ_c(k) (a once-per-cycle reference mark on the engine).
    ``phasor``: each line as the complex number A e^{iφ_c(k)} against the cycle's start, rows
    asinh(A cos φ / s) and asinh(A sin φ / s) with s = PHASOR_SCALE × the record-channel's RMS
    line (needs ``amplitudes`` (n, c, K)): a crack's contribution δ adds to the healthy phasor H,
    and near and below s the rows are that sum itself, where a log amplitude sees only the part of
    δ in phase with H (docs/classifier.md, "The lines as phasors"); far above s they are signed logs.
    A gain on a channel cancels in A / s. NaN (a line outside the band) stays NaN."""
    phases = np.asarray(phases, np.float64)
    if mode == "cross_channel":
        angle = phases[:, 1:] - phases[:, :1]
    elif mode == "crank_angle":
        angle = phases
    elif mode == "phasor":
        if amplitudes is None:
            raise InputError("phase_inputs = 'phasor' needs the lines' amplitudes beside their phases")
        a = np.asarray(amplitudes, np.float64)
        scale = PHASOR_SCALE * np.sqrt(np.nanmean(a * a, axis=-1, keepdims=True))
        z = a / np.maximum(scale, 1e-300)
        return np.concatenate([np.arcsinh(z * np.cos(phases)), np.arcsinh(z * np.sin(phases))],
                              axis=1).astype(np.float32)
    else:
        raise InputError(f"phase_inputs = {mode!r}: must be one of {', '.join(PHASE_INPUTS)}")
    return np.concatenate([np.cos(angle), np.sin(angle)], axis=1).astype(np.float32)


def phase_row_count(channels: int, mode: str | None) -> int:
    """Rows of :func:`phase_rows` for ``channels`` channels (0 without phase inputs)."""
    return 0 if not uses_phases(mode) else {"cross_channel": 2 * (channels - 1), "crank_angle": 2 * channels,
                                                 "phasor": 2 * channels}[mode]


def model_inputs(spectra: np.ndarray, relative: bool = True, table=None, rpm=None,
                 absolute: bool = True, hz_step: float | None = None, phases: str | None = None,
                 line_phases: np.ndarray | None = None) -> np.ndarray:
    """Model inputs from amplitudes (n, c, K): the log spectra (``absolute``) and, with ``relative``, the same
    lines relative to each sample-channel's mean log level over k ≤ 40 — load and sensor gain
    cancel there, so the network need not learn the scaling. With a ``table``
    (simulate.healthy_table.HealthyTable) and the reported ``rpm`` of each sample, also the lines
    relative to the nominal healthy engine at that speed and at the load fitted to the sample's
    in-band lines: what is left is the engine's own deviation and the crack (docs/classifier.md, "A physics
    baseline as input"). Without ``absolute`` the log spectra themselves are left out: their level
    grows with speed (inertia forces ∝ Ω²), so it tells a network the speed, which does not
    extrapolate past the trained speeds (docs/classifier.md, "Speed extrapolation"). With ``hz_step`` (Hz), last,
    the relative lines again on a fixed frequency grid (:func:`hz_view`; needs ``rpm``), which
    learn.model.CrackNet reads with a branch of its own. With ``phases`` (a mode of
    :func:`phase_rows`) and the lines' phases ``line_phases`` (n, c, K), the phase rows come before
    the fixed-Hz view."""
    x = log_spectra(spectra)
    rel = x - x[..., :IN_BAND].mean(axis=-1, keepdims=True) if relative or hz_step is not None else None
    rows = [x] if absolute else []
    if relative:
        rows.append(rel)
    if table is not None:
        healthy, _ = table.lines(np.asarray(rpm, float), log_x=x)
        rows.append(x - healthy)
    if uses_phases(phases):
        if line_phases is None:
            raise InputError(f"phase_inputs = {phases!r} needs the lines' phases (a --store-phases dataset)")
        rows.append(phase_rows(line_phases, phases, spectra))
    if hz_step is not None:
        rows.append(hz_view(rel, rpm, hz_step))
    return rows[0] if len(rows) == 1 else np.concatenate(rows, axis=-2)


def input_groups(channels: int, relative: bool, table=None, absolute: bool = True, hz_step=None,
                 phases: str | None = None) -> dict[str, range]:
    """The row range of each input group of :func:`model_inputs`, in its order."""
    sizes = [(name, n) for name, n in (("log lines", channels if absolute else 0),
                                       ("relative lines", channels if relative else 0),
                                       ("healthy-table residual", channels if table is not None else 0),
                                       ("line phases", phase_row_count(channels, phases)),
                                       ("fixed-Hz view", channels if hz_step is not None else 0)) if n]
    out, start = {}, 0
    for name, n in sizes:
        out[name] = range(start, start + n)
        start += n
    return out


def input_rows(channels: int, relative: bool, table=None, absolute: bool = True, hz_step=None,
               phases: str | None = None) -> int:
    """Rows of :func:`model_inputs` for ``channels`` channels."""
    return sum(len(r) for r in input_groups(channels, relative, table, absolute, hz_step, phases).values())


def _has_phases(f, phases: str | None) -> bool:
    """Whether inputs need the file's ``spectra_phase``; one line if they do and it has none."""
    if not uses_phases(phases):
        return False
    if "spectra_phase" not in f:
        raise InputError(f"{f.filename}: no line phases (spectra_phase) in this dataset, but the model reads "
                         f"phase_inputs = {phases!r}: make the file with `crankcrack generate --store-phases`")
    return True


class _LineCheck:
    """Refuses a file whose stored lines are not what the generator writes: inside each sample's
    band a finite amplitude ≥ 0 (and a finite phase), above it (a protocol with ``spectra.max_hz``)
    NaN. fletcher32 catches a flipped bit, not a value written into the file by something else;
    without this a NaN inside the band would silently read as "outside the band" (the training
    mean) in training and as a crash in a baseline of `evaluate`."""

    def __init__(self, f):
        from simulate.protocol import band_lines

        self.path = f.filename
        self.status = read(f, "meta/status")
        half_orders = f["spectra"].shape[2]
        max_hz, min_lines = _band(f.attrs["config_toml"])
        if max_hz is None:
            self.n_band = np.full(self.status.size, half_orders)
        else:
            rpm = read(f, "params/rpm")
            self.n_band = np.array([band_lines(half_orders, max_hz, float(r), min_lines) if np.isfinite(r) and r > 0
                                    else half_orders for r in rpm])

    def __call__(self, rows: np.ndarray, amplitudes: np.ndarray, phases: np.ndarray | None = None) -> None:
        rows = np.asarray(rows)
        ok = self.status[rows] == OK  # a failed simulation's row carries no lines and is never read as one
        if not ok.any():
            return
        inside = np.arange(amplitudes.shape[-1])[None, None, :] < self.n_band[rows][:, None, None]
        a = amplitudes[ok]
        inside = np.broadcast_to(inside[ok], a.shape)
        with np.errstate(invalid="ignore"):
            bad = np.where(inside, ~(np.isfinite(a) & (a >= 0)), ~np.isnan(a))
        what = "amplitude"
        if phases is not None and not bad.any():
            bad = inside & ~np.isfinite(phases[ok])
            what, a = "phase", phases[ok]
        if bad.any():
            i, c, k = (int(v) for v in np.argwhere(bad)[0])
            where = "inside" if inside[i, c, k] else "above"
            raise InputError(f"{self.path}: sample {int(rows[ok][i])}, channel {c}, half-order {k + 1}: {what} "
                             f"{float(a[i, c, k]):.6g} {where} its band (a corrupted file: the generator writes finite "
                             "amplitudes ≥ 0 inside a band and NaN above it)")


READ_BLOCK_CHUNKS = 32  # file chunks read at once by read_features (32 × 16 rows: ≈ 30 MB of float64 work arrays)
READ_THREADS = 2  # blocks read_features works on at once


def read_features(path, rows: np.ndarray, relative: bool = False, table=None, absolute: bool = True,
                  hz_step: float | None = None, phases: str | None = None) -> np.ndarray:
    """Inputs (n, rows, K) of the given file rows (see :func:`model_inputs`; a ``table`` reads
    each sample's reported rpm too, ``phases`` the stored line phases), read in sorted order,
    chunk by chunk."""
    rows = np.asarray(rows)
    order = np.argsort(rows)
    with open_dataset(path) as f:
        data = f["spectra"]
        chunk = data.chunks[0]
        sorted_rows = rows[order]
        rpm = read(f, "params/rpm_measured") if table is not None or hz_step is not None else None
        with_phases = _has_phases(f, phases)
        check = _LineCheck(f)
        result = np.empty((rows.size, input_rows(data.shape[1], relative, table, absolute, hz_step, phases),
                           data.shape[2]), np.float32)
        # READ_BLOCK_CHUNKS chunks a read: one h5py call per chunk cost a third of a 45k file's
        # read. Every input is computed per sample, so the block size does not change a bit of it;
        # READ_THREADS blocks at a time, since numpy's log, cos and sin let go of the GIL while
        # h5py reads the next block (h5py itself reads one block at a time).
        span = chunk * READ_BLOCK_CHUNKS
        blocks, start = [], 0
        while start < sorted_rows.size:
            first = int(sorted_rows[start] // chunk * chunk)
            stop = int(np.searchsorted(sorted_rows, first + span))
            blocks.append((start, stop, first))
            start = stop

        def one_block(block):
            start, stop, first = block
            picked = sorted_rows[start:stop]
            part = slice(first, int(picked[-1]) + 1)
            values = read(f, "spectra", part)[picked - first]
            line_phases = read(f, "spectra_phase", part)[picked - first] if with_phases else None
            check(picked, values, line_phases)
            result[order[start:stop]] = model_inputs(values, relative, table,
                                                     None if rpm is None else rpm[picked], absolute, hz_step,
                                                     phases, line_phases)

        with ThreadPoolExecutor(READ_THREADS) as pool:
            list(pool.map(one_block, blocks))  # list(): a block's error is raised here
    return result


def read_spectra(path, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stored (noisy) amplitudes (n, channels, K) of the given file rows, in that order, and
    their RMS noise amplitude per channel (n, channels) (the whole array is read: a training file
    fits in memory, and h5py's point selection is slow)."""
    rows = np.asarray(rows)
    with open_dataset(path) as f:
        amplitudes = read(f, "spectra")[rows]
        _LineCheck(f)(rows, amplitudes)
        return amplitudes, read(f, "params/noise_line_rms")[rows]


def read_lines(path, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stored (noisy) amplitudes and phases (n, channels, K) of the given file rows, in that order
    (a ``--store-phases`` file; one line if it has no phases)."""
    rows = np.asarray(rows)
    with open_dataset(path) as f:
        _has_phases(f, "crank_angle")
        amplitudes, phases = read(f, "spectra")[rows], read(f, "spectra_phase")[rows]
        _LineCheck(f)(rows, amplitudes, phases)
        return amplitudes, phases


def transplant_signatures(amplitudes: np.ndarray, phases: np.ndarray, signatures: np.ndarray):
    """Healthy records (amplitudes, phases (n, c, K)) with a crack's signature δ (n, c, K complex:
    the cracked lines minus the healthy twin's, Z = A e^{iφ}; `crankcrack signatures`, simulate/signatures.py) added
    to each line's phasor: the record that engine would give if its lines moved by δ, its own
    measurement noise kept. A line the record does not carry (NaN) stays NaN; a line the signature
    does not carry (NaN: outside its own band) is the record's. Returns (amplitudes, phases)."""
    z = np.asarray(amplitudes, np.float64) * np.exp(1j * np.asarray(phases, np.float64))
    z = z + np.where(np.isnan(signatures), 0.0, signatures)
    return np.abs(z).astype(np.float32), np.angle(z).astype(np.float32)


def rpm_partners(rpm_from: np.ndarray, rpm_pool: np.ndarray, tolerance: float, rng: np.random.Generator) -> np.ndarray:
    """For each speed in ``rpm_from``, the position of a random entry of ``rpm_pool`` within
    ±``tolerance`` (relative) of it, or −1 where none is."""
    order = np.argsort(rpm_pool, kind="stable")
    pool = np.asarray(rpm_pool)[order]
    lo = np.searchsorted(pool, rpm_from * (1.0 - tolerance), side="left")
    hi = np.searchsorted(pool, rpm_from * (1.0 + tolerance), side="right")
    draw = lo + np.floor(rng.random(np.size(rpm_from)) * np.maximum(hi - lo, 1)).astype(np.int64)
    return np.where(hi > lo, order[np.minimum(draw, pool.size - 1)], -1)


def transplant_pool(signatures, data, table: Table, tr: np.ndarray, seed: int, data_sha256: str | None = None):
    """What learn.train's signature_transplant draws from (``signatures``: a
    ``crankcrack signatures`` NPZ of ``data``, of every cracked sample (seed −1), or an older one
    made for the training split ``tr`` drawn with ``seed``): the cracked training samples'
    positions and signatures, and the healthy training samples (no misfire: its lines are another
    engine's) with their noisy lines and phases. Signatures of rows that are not cracked samples of
    ``data``, of another dataset (its hash, where the file keeps one) or, in a one-split file, of
    rows outside ``tr`` are refused; an every-split file's rows outside ``tr`` are left out, so
    validation and test cracks never reach training."""
    path = Path(signatures)
    if not path.is_file():
        raise InputError(f"signatures {path}: no such file (make it with `crankcrack signatures`)")
    try:
        with np.load(path) as z:
            rows, sig = z["rows"], z["signatures"]
            made_for = str(z["dataset_sha256"]) if "dataset_sha256" in z else None
            every_split = "seed" in z and int(z["seed"]) == -1
    except Exception as exc:
        raise InputError(f"signatures {path}: not a crack-signature file ({type(exc).__name__})") from None
    if made_for is not None and data_sha256 is not None and made_for != data_sha256:
        raise InputError(f"signatures {path}: made from another dataset (sha256 {made_for[:16]}…), "
                         f"not {data} ({data_sha256[:16]}…)")
    if sig.shape[1:] != (len(table.channels), table.half_orders):
        raise InputError(f"signatures {path}: lines {sig.shape[1:]}, the data's are {(len(table.channels), table.half_orders)}")
    pos_of = {row: i for i, row in enumerate(table.index)}
    pos = np.array([pos_of.get(int(r), -1) for r in rows], dtype=np.int64)
    foreign = (pos < 0) | ~table.cracked[np.maximum(pos, 0)]
    if foreign.any():
        raise InputError(f"signatures {path}: row {int(rows[np.argmax(foreign)])} is not a cracked sample of {data}")
    cracked_train = np.zeros(len(table), bool)
    cracked_train[tr[table.cracked[tr]]] = True
    outside = ~cracked_train[pos]
    if outside.any() and not every_split:
        raise InputError(f"signatures {path}: row {int(rows[np.argmax(outside)])} is not a cracked training sample of "
                         f"{data} with seed {seed}")
    pos, sig = pos[~outside], sig[~outside]
    if pos.size == 0:
        raise InputError(f"signatures {path}: none of its rows is a cracked training sample of {data} with seed {seed}")
    with open_dataset(data) as f:
        misfire = read(f, "params/misfire_cylinder")[table.index]
    bg_pos = tr[~table.cracked[tr] & (misfire[tr] == 0)]
    amp, phase = read_lines(data, table.index[bg_pos])
    return pos, sig, bg_pos, amp, phase


def lower_snr(spectra: np.ndarray, noise_rms: np.ndarray, snr_db: np.ndarray, target_db: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
    """The amplitudes (n, c, K) as measured at the lower SNR ``target_db`` (n,): circular complex
    noise of the missing power added to each line (:func:`raise_line_noise`; simulate.generate.add_noise's
    law: E|n|² = noise_rms² per line at ``snr_db``)."""
    gain = np.maximum(10.0 ** ((np.asarray(snr_db) - np.asarray(target_db)) / 10.0) - 1.0, 0.0)  # extra/old power
    return raise_line_noise(spectra, np.sqrt(gain[:, None]) * np.asarray(noise_rms, np.float64), rng)


def raise_line_noise(spectra: np.ndarray, extra_rms: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The amplitudes (n, c, K) with circular complex noise of RMS amplitude ``extra_rms`` (n, c)
    more on every line (E|n₂|² = extra_rms²). Exact in law, not an approximation: a stored amplitude
    |A + n₁| is a phasor of unknown phase, and since n₂ is circular, ||A + n₁| e^{iψ} + n₂| has the
    law of |A + n₁ + n₂| whatever ψ — the record measured with the two noises' power, fresh noise."""
    sigma = np.sqrt(0.5 * np.asarray(extra_rms, np.float64) ** 2)[:, :, None]  # per component
    z = rng.standard_normal((2,) + spectra.shape)
    return np.abs(spectra + sigma * (z[0] + 1j * z[1])).astype(np.float32)


NORMALIZER_BLOCK = 256  # rows a step of Normalizer.fit / apply (≈ 15–30 MB of work arrays for 24 × 600 inputs)


def _running_sum(total: np.ndarray | None, block: np.ndarray) -> np.ndarray:
    """``total`` plus the rows of ``block``, added one after another (numpy's order along axis 0)."""
    return np.add.reduce(block if total is None else np.concatenate([total[None], block]), axis=0)


@dataclass(frozen=True)
class Normalizer:
    """Per-(channel, line) mean and std of the log spectra, and of rpm — training split only."""

    mean: np.ndarray  # (channels, K)
    std: np.ndarray
    rpm_mean: float
    rpm_std: float

    @classmethod
    def fit(cls, x: np.ndarray, rpm: np.ndarray, rows: np.ndarray | None = None) -> "Normalizer":
        """The statistics of ``x[rows]`` and ``rpm[rows]`` (every row without ``rows``), read
        NORMALIZER_BLOCK rows at a time, so that no copy of the training split is made.

        Bit for bit numpy's whole-array ``x.mean(0)`` / ``x.std(0)`` (or, where a line is NaN in
        some samples — a band fixed in Hz — each line's statistics over the samples that carry it,
        ``nansum`` / count with float64 deviations): numpy sums along the first axis one row after
        another, and each block's sum starts from the running one, so the additions are the same
        in the same order (tests/learn/test_data.py keeps the whole-array forms as the reference).
        On the 45k file's 31,490 training simulations 15.8 s become 5–7."""
        rows = np.arange(x.shape[0]) if rows is None else np.asarray(rows)
        rpm = np.asarray(rpm)[rows]
        blocks = [rows[i:i + NORMALIZER_BLOCK] for i in range(0, rows.size, NORMALIZER_BLOCK)]
        total = count = None
        for b in blocks:  # the sum with NaN as 0 (= the plain sum where none is NaN) and the count carried
            xb = x[b]
            missing = np.isnan(xb)
            total = _running_sum(total, np.where(missing, np.float32(0), xb))
            count = _running_sum(count, (~missing).astype(np.int64))
        complete = bool((count == rows.size).all())
        # numpy's mean of float32 divides in float32; the NaN-aware form by the count, in float64
        carried = np.float32(rows.size) if complete else np.maximum(count, 1)  # none carried: mean 0, std 1
        mean = total / carried
        var = None
        for b in blocks:
            d = x[b] - mean
            sq = d * d
            var = _running_sum(var, sq if complete else np.where(np.isnan(sq), 0.0, sq))  # nansum's NaN as 0
        std = np.sqrt(var / carried)
        if not complete:
            std = np.where(count == 0, 1.0, std)
            mean = mean.astype(np.float32)
        return cls(mean, np.where(std > 1e-6, std, 1.0).astype(np.float32),
                   float(rpm.mean()), float(rpm.std() or 1.0))

    def apply(self, x: np.ndarray, rpm: np.ndarray, overwrite: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Standardised inputs; a line outside a sample's band (NaN) becomes 0, the training mean:
        it carries no evidence either way. float32 inputs (read_features') are computed block by
        block into one array — with ``overwrite``, into ``x`` itself — the same float32 operations
        as on the whole array, without its temporaries."""
        r = ((rpm - self.rpm_mean) / self.rpm_std).astype(np.float32)
        if not x.dtype == self.mean.dtype == self.std.dtype == np.float32:  # as written, rounded once at the end
            z = ((x - self.mean) / self.std).astype(np.float32)
            return (np.nan_to_num(z, nan=0.0) if np.isnan(z).any() else z), r
        z = x if overwrite else np.empty(x.shape, np.float32)
        nan = False
        for i in range(0, x.shape[0], NORMALIZER_BLOCK):
            block = z[i:i + NORMALIZER_BLOCK]
            np.subtract(x[i:i + NORMALIZER_BLOCK], self.mean, out=block)
            np.divide(block, self.std, out=block)
            nan = nan or bool(np.isnan(block).any())
        if nan:
            for i in range(0, x.shape[0], NORMALIZER_BLOCK):
                np.nan_to_num(z[i:i + NORMALIZER_BLOCK], copy=False, nan=0.0)
        return z, r

    def state(self) -> dict:
        return {"mean": torch.from_numpy(np.asarray(self.mean, np.float32)),
                "std": torch.from_numpy(np.asarray(self.std, np.float32)),
                "rpm_mean": self.rpm_mean, "rpm_std": self.rpm_std}

    @classmethod
    def from_state(cls, state: dict) -> "Normalizer":
        return cls(state["mean"].numpy(), state["std"].numpy(), float(state["rpm_mean"]), float(state["rpm_std"]))


def split_indices(table: Table, seed: int, fractions=(0.7, 0.15, 0.15), rpm_max_train: float | None = None):
    """(train, validation, test) positions into ``table``, stratified by crack presence.

    ``rpm_max_train``: train and validation only below that reported speed, test only above —
    the speed-extrapolation split.
    """
    rng = np.random.default_rng(seed)
    pos = np.arange(len(table))
    if rpm_max_train is not None:
        low, high = pos[table.rpm <= rpm_max_train], pos[table.rpm > rpm_max_train]
        low = rng.permutation(low)
        n_val = int(round(fractions[1] / (fractions[0] + fractions[1]) * low.size))
        return np.sort(low[n_val:]), np.sort(low[:n_val]), np.sort(high)
    parts = ([], [], [])
    for group in (pos[table.cracked], pos[~table.cracked]):
        group = rng.permutation(group)
        n_train = int(round(fractions[0] * group.size))
        n_val = int(round(fractions[1] * group.size))
        parts[0].append(group[:n_train])
        parts[1].append(group[n_train:n_train + n_val])
        parts[2].append(group[n_train + n_val:])
    return tuple(np.sort(np.concatenate(p)) for p in parts)


SPLIT_PARTS = ("train", "validation", "test")


def split_digest(split) -> str:
    """SHA-256 of a split's file rows (train, validation, test, each as int64 after its size): the
    checkpoint keeps it, so a split.npz that is not its model's is refused rather than scored."""
    h = hashlib.sha256()
    for part in SPLIT_PARTS:
        rows = np.ascontiguousarray(split[part], np.int64)
        h.update(part.encode() + np.int64(rows.size).tobytes() + rows.tobytes())
    return h.hexdigest()


def write_split(path, split) -> None:
    """``split.npz``, written whole (a killed run leaves the old one as it was)."""
    with written_whole(path) as partial, open(partial, "wb") as fh:
        np.savez(fh, **{part: np.asarray(split[part]) for part in SPLIT_PARTS})


def load_split(model_path, ckpt: dict) -> dict:
    """The split of the run or ensemble whose checkpoint ``ckpt`` is ``model_path``: the
    ``split.npz`` beside it, checked against the checkpoint's digest (checkpoints made before the
    digest existed are read as they are). A training run into the folder of an older one that
    stopped between writing the two files would otherwise score a model on rows it trained on."""
    split_file = Path(model_path).parent / "split.npz"
    if not split_file.is_file():
        raise InputError(f"{split_file}: the run's split is missing (evaluate a model where `crankcrack train` wrote it)")
    try:
        with np.load(split_file, allow_pickle=False) as z:
            split = {part: z[part] for part in SPLIT_PARTS}
    except Exception as exc:  # zipfile/numpy raise several types for a foreign file
        raise InputError(f"{split_file}: not a readable split ({type(exc).__name__})") from None
    want = ckpt.get("split_sha256")
    if want is not None and split_digest(split) != want:
        raise InputError(f"{split_file}: not the split {Path(model_path).name} was trained on (its digest differs "
                         "from the checkpoint's: a run into this folder stopped between the two files?); train again")
    return split


def thin_webs(table: Table, train: np.ndarray, elements: tuple[int, ...], keep: float, seed: int) -> np.ndarray:
    """The training positions ``train`` with only a seeded share ``keep`` of its cracked samples at the
    crack elements ``elements`` left; every other sample stays (a learning curve for some webs with
    the rest of the training data held fixed: docs/classifier.md, "Depth at the end webs")."""
    web_index = {int(e): i for i, e in enumerate(table.web_elements)}
    unknown = [e for e in elements if e not in web_index]
    if unknown:
        raise InputError(f"thin_webs = {list(elements)}: element {unknown[0]} is not one of this dataset's crack "
                         f"webs {[int(e) for e in table.web_elements]}")
    if not 0.0 < keep <= 1.0:
        raise InputError(f"thin_keep = {keep}: must be in (0, 1]")
    train = np.asarray(train)
    at = train[table.cracked[train] & np.isin(table.web[train], [web_index[e] for e in elements])]
    dropped = np.random.default_rng([seed, 3]).permutation(at)[int(round(keep * at.size)):]
    return np.setdiff1d(train, dropped)


class SpectraDataset(torch.utils.data.Dataset):
    """Lazy (x, rpm, targets) items of some rows of a dataset file; the file is opened per process."""

    def __init__(self, table: Table, positions: np.ndarray, normalizer: Normalizer, relative: bool = False,
                 healthy_table=None, absolute: bool = True, hz_step: float | None = None, phases: str | None = None):
        self.table, self.positions, self.normalizer = table, np.asarray(positions), normalizer
        self.relative, self.healthy_table, self.absolute, self.hz_step = relative, healthy_table, absolute, hz_step
        self.phases = phases
        self._file = None
        self._check = None
        self._cache = (None, None)

    def __len__(self):
        return self.positions.size

    def _row(self, row: int) -> np.ndarray:
        if self._file is None:  # first use in this process (DataLoader workers fork after __init__)
            self._file = open_dataset(self.table.path)
        chunk = self._file["spectra"].chunks[0]
        block = row // chunk
        if self._cache[0] != block:
            part = slice(block * chunk, (block + 1) * chunk)
            needs_rpm = self.healthy_table is not None or self.hz_step is not None
            rpm = read(self._file, "params/rpm_measured", part) if needs_rpm else None
            line_phases = read(self._file, "spectra_phase", part) if _has_phases(self._file, self.phases) else None
            amplitudes = read(self._file, "spectra", part)
            if self._check is None:
                self._check = _LineCheck(self._file)
            self._check(np.arange(part.start, part.start + amplitudes.shape[0]), amplitudes, line_phases)
            self._cache = (block, model_inputs(amplitudes, self.relative,
                                               self.healthy_table, rpm, self.absolute, self.hz_step,
                                               self.phases, line_phases))
        return self._cache[1][row - block * chunk]

    def __getitem__(self, i):
        p = self.positions[i]
        x, rpm = self.normalizer.apply(self._row(int(self.table.index[p]))[None], self.table.rpm[p:p + 1])
        t = self.table
        return (torch.from_numpy(x[0]), torch.tensor(rpm[0]), torch.tensor(float(t.cracked[p])),
                torch.tensor(float(t.depth[p])), torch.tensor(int(t.web[p])))
