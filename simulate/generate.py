"""Dataset generation: protocol → simulations in fixed chunks → one writer → a checked HDF5 file.

Samples are simulated in fixed chunks of sample indices (``solver.chunk_size`` of the config) by
a local process pool (``workers``) or a Dask cluster (``scheduler``); this process is the only
writer. Each sample's random values come from its own stream (:mod:`simulate.protocol`), and the
linear algebra runs single-threaded, so the file's spectra, labels and params do not depend on the
number of workers, the scheduler, or interruptions.

Crash safety: every finished chunk is first saved atomically to the journal folder
``FILE.h5.journal/`` (write to a temporary name, fsync, rename), then written to the HDF5 file,
which carries ``complete = False`` until the last chunk is in. A run killed at any moment —
even mid-write, which can leave an HDF5 file unreadable — is resumed by rerunning the same
command: the HDF5 file is rebuilt from the journal (it is never trusted after a crash), the
missing chunks are simulated, and the journal is removed once the file is complete.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from .atomic import output_file, sole_writer, written_whole
from .dataset import FAILED, OK, Stored, create, fields, mark_complete, signal_samples, write_chunk
from .errors import InputError, SolverError
from .numerics import unpinned_kernels
from .protocol import MAX_SAMPLES, DatasetConfig, SampleDraw, band_lines, draw_sample, sample_case
from .workers import spawned_results

JOURNAL_SUFFIX = ".journal"
_JOURNAL_ID = "config.sha256"


# ----------------------------------------------------------------------------- one sample


def noise_variance_per_line(healthy_lines: np.ndarray, snr_db: float) -> np.ndarray:
    """Per channel, the variance of each real component of the complex noise on every line: the
    healthy twin's line power Σ A_h²/2 over 10^(SNR/10), shared by the K lines (:func:`add_noise`)."""
    power = 0.5 * np.sum(healthy_lines.astype(np.float64) ** 2, axis=1)  # (channels,)
    return power / 10.0 ** (snr_db / 10.0) / healthy_lines.shape[1]


def sample_lines(config: DatasetConfig, case, n_band: int):
    """One sample's fast simulation (``case`` = :func:`sample_case`) and its lines k = 1..n_band:
    (result, lines, healthy-twin lines), the lines as (channels, n_band)."""
    from .fast import run_fast

    r = run_fast(case.crankshaft, case.engine, case.point, case.crack, case.settings, config.fast_settings)
    lines = np.array([r.half_orders[c][1: n_band + 1] for c in config.channels])
    healthy = np.array([r.closed_half_orders[c][1: n_band + 1] for c in config.channels])
    return r, lines, healthy


def sample_signature(config: DatasetConfig, draw) -> tuple[np.ndarray, np.ndarray, bool]:
    """A cracked sample's own crack signature, clean: its complex lines minus those of the same engine
    with the crack held shut (the healthy twin the fast solver solves beside it), in a file's
    convention Z_k = A_k e^{iφ_k} = 2 c_k, k = 1..K (channels, K), NaN above the sample's band; with
    its clean crack index per channel (the file's meta/crack_index_clean) and whether it was steady.
    The same draw, case and solver settings as :func:`simulate_sample` (issue 7's signature
    transplant, simulate/signatures.py)."""
    from .fast import run_fast

    n_band = band_lines(config.half_orders, config.max_hz, draw.rpm, config.min_half_orders)
    case = sample_case(config, draw)
    r = run_fast(case.crankshaft, case.engine, case.point, case.crack, case.settings, config.fast_settings)
    return crack_signature(config, r, n_band), np.array([r.crack_index[c] for c in config.channels]), bool(r.steady)


def crack_signature(config: DatasetConfig, result, n_band: int) -> np.ndarray:
    """A fast run's crack signature Z_k = 2 (c_k − c_k,closed), k = 1..n_band, as (channels, K)
    complex64, NaN above the band (what :func:`sample_signature` and ``--store-signatures`` keep)."""
    sig = np.full((len(config.channels), config.half_orders), np.nan + 0j, np.complex64)
    for i, c in enumerate(config.channels):
        sig[i, :n_band] = 2.0 * (result.line_phasors[c][1: n_band + 1] - result.closed_line_phasors[c][1: n_band + 1])
    return sig


def add_noise(lines: np.ndarray, healthy_lines: np.ndarray, snr_db: float,
              rng: np.random.Generator, phases: np.ndarray | None = None):
    """Measurement noise on half-order amplitudes, set by the healthy twin — never by the run itself.

    Per channel, the noise power over the K lines is the healthy twin's line power Σ A_h²/2 over
    10^(SNR/10), shared equally by the lines. Each line gets complex Gaussian noise n_k
    (E|n_k|² = 2 P_line) added to its phasor; since n_k is circular, |A_k e^{iφ} + n_k| has the
    same law for every line phase φ, so the amplitude alone suffices. Returns (noisy lines, RMS
    noise amplitude per channel). ``lines``/``healthy_lines``: (channels, K).

    With ``phases`` (the clean lines' phases φ_k, same shape) the noisy phases come third: the
    noise added to the phasor A_k e^{iφ_k} is e^{iφ_k} n_k — circular too, so of the same law —
    which leaves the noisy amplitude |A_k + n_k| exactly what it is without phases (a file's
    spectra do not depend on --store-phases) and gives the phase φ_k + arg(A_k + n_k).
    """
    n_ch, n_k = lines.shape
    z = rng.standard_normal((2, n_ch, n_k))  # drawn whatever the SNR: streams stay aligned
    if not math.isfinite(snr_db):
        return (lines, np.zeros(n_ch)) if phases is None else (lines, np.zeros(n_ch), phases)
    per_line = noise_variance_per_line(healthy_lines, snr_db)
    noisy = lines + np.sqrt(per_line)[:, None] * (z[0] + 1j * z[1])
    if phases is None:
        return np.abs(noisy), np.sqrt(2.0 * per_line)
    return np.abs(noisy), np.sqrt(2.0 * per_line), wrap_phase(phases + np.angle(noisy))


def wrap_phase(phi: np.ndarray) -> np.ndarray:
    """Angles in [−π, π)."""
    return np.mod(phi + np.pi, 2.0 * np.pi) - np.pi


def simulate_sample(config: DatasetConfig, draw: SampleDraw, stored: Stored | bool = False) -> dict:
    """One sample: its simulation, noisy spectra, labels and params (keys = dataset paths); with
    ``stored`` (a :class:`simulate.dataset.Stored`, or a bool for signals alone) its signals, phases
    and crack signature."""
    from .fast import band_limited_cycle

    stored = Stored.of(stored)
    store_signals = stored.signals

    n_ch, n_k = len(config.channels), config.half_orders
    n_band = band_lines(n_k, config.max_hz, draw.rpm, config.min_half_orders)  # lines above a band fixed in Hz stay NaN
    case = sample_case(config, draw)
    started = time.process_time()
    status, reason = OK, ""
    spectra = np.full((n_ch, n_k), np.nan)
    phase = np.full((n_ch, n_k), np.nan) if stored.phases else None
    clean_index = np.full(n_ch, np.nan)
    signals = np.full((n_ch, signal_samples(config)), np.nan) if store_signals else None
    signature = np.full((n_ch, n_k), np.nan + 0j, np.complex64) if stored.signatures else None
    cycles = switches = 0
    healthy = None
    try:
        r, lines, healthy = sample_lines(config, case, n_band)
        cycles, switches = int(r.cycles_simulated), int(r.switch_times_s.size)
        if not r.steady:
            status, reason = FAILED, (f"steady-state check failed after {cycles} cycles "
                                      f"(tolerance {config.steady_tolerance:g})")
        elif not (np.all(np.isfinite(lines)) and np.all(np.isfinite(healthy))):
            status, reason = FAILED, "non-finite spectrum (diverged)"
        else:
            spectra[:, :n_band] = lines
            if phase is not None:  # φ_k = arg c_k (y = Σ A_k cos(Ω_k t + φ_k): simulate.fast.line_phasors)
                phase[:, :n_band] = np.array([np.angle(r.line_phasors[c][1: n_band + 1]) for c in config.channels])
            clean_index = np.array([r.crack_index[c] for c in config.channels])
            if store_signals:  # the band as an anti-aliased sensor records it (the lines k ≤ K)
                signals = np.array([band_limited_cycle(r.line_phasors[c][: n_band + 1], signal_samples(config))
                                    for c in config.channels])
            if signature is not None and draw.cracked:  # clean: the file's noise is not in it
                signature = crack_signature(config, r, n_band)
    except (InputError, SolverError, ArithmeticError, np.linalg.LinAlgError) as exc:
        status, reason = FAILED, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    noisy = spectra.copy()
    noisy_phase = None if phase is None else phase.copy()
    made = add_noise(spectra[:, :n_band], healthy if healthy is not None else spectra[:, :n_band],
                     draw.snr_db, draw.noise_rng(config.seed), None if phase is None else phase[:, :n_band])
    noisy[:, :n_band], noise_rms = made[0], made[1]
    if phase is not None:
        noisy_phase[:, :n_band] = made[2]
    if status != OK:  # a failed sample is never data: its spectra, phases and signals stay NaN
        noisy, noise_rms = np.full((n_ch, n_k), np.nan), np.full(n_ch, np.nan)
        noisy_phase = None if phase is None else np.full((n_ch, n_k), np.nan)
    seed_word = np.random.SeedSequence(config.seed, spawn_key=(draw.index,)).generate_state(1, np.uint64)[0]
    out = {
        "spectra": noisy, "labels/crack_present": int(draw.cracked), "labels/depth_ratio": draw.depth_ratio,
        "labels/crack_element": draw.element if draw.cracked else 0,
        "labels/web_index": draw.web_index if draw.cracked else -1,
        "params/rpm": draw.rpm, "params/rpm_measured": draw.rpm_measured,
        "params/peak_pressure_mpa": draw.peak_pressure_pa / 1e6,
        "params/cylinder_peak_pressure_mpa": np.array(draw.cylinder_peak_pressure_pa) / 1e6,
        "params/cylinder_peak_angle_deg": np.array(draw.cylinder_peak_angle_deg),
        "params/weak_cylinder": draw.weak_cylinder, "params/misfire_cylinder": draw.misfire_cylinder,
        "params/bearing_stiffness_factor": np.array(draw.bearing_stiffness_factors),
        "params/damping_factor": draw.damping_factor, "params/dashpot_factor": draw.dashpot_factor,
        "params/section_factor": np.array(draw.section_factors), "params/snr_db": draw.snr_db,
        "params/noise_line_rms": noise_rms, "params/twin_element": draw.element,
        "meta/sample_seed": seed_word, "meta/status": status, "meta/failure_reason": reason,
        "meta/cycles": cycles, "meta/switches": switches,
        "meta/cpu_seconds": time.process_time() - started, "meta/crack_index_clean": clean_index,
    }
    if store_signals:
        out["signals"] = signals
    if noisy_phase is not None:
        out["spectra_phase"] = noisy_phase
    if signature is not None:
        out["crack_signature"] = signature
    return out


_UNPINNED_SAID = False


def _say_if_unpinned() -> None:
    """One stderr line, once per process, where this worker's kernels are not the pinned ones."""
    global _UNPINNED_SAID
    if not _UNPINNED_SAID:
        _UNPINNED_SAID = True
        message = unpinned_kernels()
        if message:
            print(f"warning: {message}", file=sys.stderr, flush=True)


def simulate_chunk(config: DatasetConfig, number: int, stored: Stored | bool = False) -> tuple[int, dict]:
    """Every sample of chunk ``number``, stacked per dataset path (runs in a worker)."""
    from threadpoolctl import threadpool_limits

    _say_if_unpinned()
    # One BLAS thread: results must not depend on the worker's thread count (bit-identity).
    with threadpool_limits(1):
        rows = [simulate_sample(config, draw_sample(config, i), stored) for i in config.chunk(number)]
    dtypes = {f.path: f.dtype for f in fields(config, stored)}
    stacked = {}
    for key in rows[0]:
        values = [r[key] for r in rows]
        if key == "meta/failure_reason":
            stacked[key] = np.array(values, dtype=object)
        else:
            stacked[key] = np.array(values).astype(dtypes[key])
    return number, stacked


# ----------------------------------------------------------------------------- journal


def journal_path(out: Path) -> Path:
    return out.with_name(out.name + JOURNAL_SUFFIX)


def _chunk_file(journal: Path, number: int) -> Path:
    return journal / f"chunk_{number:07d}.npz"


def _save_chunk(journal: Path, number: int, arrays: dict) -> None:
    payload = {k.replace("/", "."): (v.astype(str) if v.dtype == object else v) for k, v in arrays.items()}
    with written_whole(_chunk_file(journal, number), durable=True) as partial, open(partial, "wb") as fh:
        np.savez(fh, **payload)


def _load_chunk(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        out = {k.replace(".", "/"): z[k] for k in z.files}
    if "meta/failure_reason" in out:
        out["meta/failure_reason"] = out["meta/failure_reason"].astype(object)
    return out


def _journal_chunks(journal: Path, config: DatasetConfig) -> dict[int, Path]:
    found = {}
    for p in journal.glob("chunk_*.npz"):
        try:
            number = int(p.stem.split("_")[1])
        except ValueError:
            continue
        if 0 <= number < config.n_chunks:
            found[number] = p
    return found


# ----------------------------------------------------------------------------- reuse of an earlier run


def _chunk_arrays(f, config: DatasetConfig, stored: Stored, rows: range) -> dict:
    """One chunk's rows of every field of an open dataset file, as simulate_chunk returns them."""
    out = {}
    for field in fields(config, stored):
        value = f[field.path][rows.start: rows.stop]
        if field.path == "meta/failure_reason":
            value = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in value], dtype=object)
        out[field.path] = value
    return out


def _check_probe(prior: Path, probe: int, fresh: dict, stored: dict, resumed: bool = False) -> None:
    """The chunk simulated again must equal the earlier run's copy bit for bit (same code, same protocol)."""
    for key in ("spectra", "labels/depth_ratio", "params/rpm_measured", "params/snr_db", "spectra_phase",
                "crack_signature"):
        if key in fresh and not np.array_equal(fresh[key], stored[key], equal_nan=True):
            if resumed:
                raise InputError(f"{prior}: chunk {probe} simulated again gives other {key} than the run "
                                 "that journaled it (the code changed since); finish it with that code, "
                                 "or delete the folder")
            raise InputError(f"--reuse {prior}: chunk {probe} simulated again gives other {key} "
                             "(made by other code); it cannot be reused")


def reuse_chunks(prior: Path, config: DatasetConfig, journal: Path, todo: list[int], stored: Stored | bool) -> int:
    """Journal the chunks of ``todo`` that a complete earlier run of the same protocol already holds
    (or an unfinished one: :func:`_reuse_unfinished`).

    Sample i depends only on the protocol and i (never on the sample count), so the first N samples
    of a ``--samples N`` run are those of any longer run. The earlier file must carry the same
    config text, chunk size, crankshaft and engine files, signal setting and package version, and
    one of its chunks is simulated again and must match bit for bit: a file made by other code is
    refused rather than mixed in. Returns the number of samples journaled.
    """
    from .dataset import open_dataset
    from .runfile import package_version

    stored = Stored.of(stored)
    if journal_path(prior).is_dir():
        return _reuse_unfinished(prior, config, journal, todo, stored)
    with open_dataset(prior) as f:
        a = f.attrs
        checks = (("config", a.get("config_toml"), config.text),
                  ("chunk size", int(a.get("chunk_size", -1)), config.chunk_size),
                  ("crankshaft file", a.get("crankshaft_toml"), Path(config.crankshaft_file).read_text(encoding="utf-8")),
                  ("engine file", a.get("engine_toml"), Path(config.engine_file).read_text(encoding="utf-8")),
                  ("--store-signals setting", bool(a.get("store_signals")), stored.signals),
                  ("--store-phases setting", bool(a.get("store_phases", False)), stored.phases),
                  ("--store-signatures setting", bool(a.get("store_signatures", False)), stored.signatures),
                  ("crankcrack version", a.get("crankcrack_version"), package_version()))
        for what, theirs, ours in checks:
            if theirs != ours:
                raise InputError(f"--reuse {prior}: its {what} differs from this run's; it cannot be reused")
        n_prior = int(a["n_samples"])
        usable = [n for n in todo if config.chunk(n).stop <= n_prior]
        if not usable:
            return 0
        probe = usable[0]
        _, fresh = simulate_chunk(config, probe, stored)
        _check_probe(prior, probe, fresh, _chunk_arrays(f, config, stored, config.chunk(probe)))
        for n in usable:
            _save_chunk(journal, n, fresh if n == probe else _chunk_arrays(f, config, stored, config.chunk(n)))
    return sum(len(config.chunk(n)) for n in usable)


def _reuse_unfinished(prior: Path, config: DatasetConfig, journal: Path, todo: list[int], stored: Stored) -> int:
    """:func:`reuse_chunks` from the journal of an unfinished (running or killed) run of the full protocol.

    The journal holds every chunk that run finished, each written atomically; its identity file
    is the digest of the config text and sample count, which must be this config's text at its
    own ``samples`` or at the sample count the unfinished file names (a ``--samples N`` run: e.g.
    ``--samples 25000`` from a ``--samples 50000`` run still going, or stopped). Sample i does not
    depend on the sample count, so any chunk of full length in both runs is the same chunk. As for
    a complete file, one chunk is simulated again and must match bit for bit.
    """
    import tomllib

    import h5py

    prior_journal = journal_path(prior)
    found = (prior_journal / _JOURNAL_ID).read_text() if (prior_journal / _JOURNAL_ID).is_file() else ""
    counts = {int(tomllib.loads(config.text)["samples"])}
    try:  # the unfinished file's own count; only a hint: the journal's identity must confirm it
        with h5py.File(prior, "r") as f:
            counts.add(int(f.attrs["n_samples"]))
    except (OSError, KeyError, TypeError, ValueError):
        pass
    full = next((c for c in (dataclasses.replace(config, samples=n) for n in sorted(counts))
                 if found == f"{c.digest} {stored.identity}\n"), None)
    if full is None:
        raise InputError(f"--reuse {prior}: its unfinished run ({prior_journal}) is of another config, sample "
                         f"count or {Stored.SETTING}; it cannot be reused")
    held = _journal_chunks(prior_journal, full)
    usable = [n for n in todo if n in held and len(config.chunk(n)) == len(full.chunk(n))]
    if not usable:
        return 0
    probe = usable[0]
    _, fresh = simulate_chunk(config, probe, stored)
    _check_probe(prior, probe, fresh, _load_chunk(held[probe]))
    for n in usable:
        _save_chunk(journal, n, fresh if n == probe else _load_chunk(held[n]))
    return sum(len(config.chunk(n)) for n in usable)


# ----------------------------------------------------------------------------- runs


def _connect(scheduler: str):
    """A Dask client for ``scheduler``, or one InputError line (checked before any file is made)."""
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise InputError("--scheduler needs the 'distributed' package (pip install distributed)") from None
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None


def _executor_results(config: DatasetConfig, todo: list[int], workers: int, client, stored: Stored):
    """Yield (chunk number, arrays) as chunks finish; at most two chunks per worker in flight."""
    if client is not None:
        from distributed import as_completed

        with client:
            slots = max(1, 2 * sum(client.nthreads().values()))
            futures = [client.submit(simulate_chunk, config, n, stored, pure=False) for n in todo[:slots]]
            pending = iter(todo[slots:])
            stream = as_completed(futures)
            for fut in stream:
                yield fut.result()
                fut.release()
                nxt = next(pending, None)
                if nxt is not None:
                    stream.add(client.submit(simulate_chunk, config, nxt, stored, pure=False))
        return
    yield from spawned_results(simulate_chunk, ((config, n, stored) for n in todo), workers)


def generate(config: DatasetConfig, out: str | Path, workers: int = 1, scheduler: str | None = None,
             resume: bool = False, store_signals: bool = False, progress: bool = True,
             reuse: str | Path | None = None, store_phases: bool = True, store_signatures: bool = False) -> dict:
    """Make (or finish) the dataset file ``out``; returns a summary (see the module docstring).

    ``store_signals``/``store_phases``/``store_signatures``: keep each sample's clean analysed
    cycle / the phase of every noisy line / each cracked sample's clean crack signature too
    (simulate.dataset.Stored); none changes the other datasets' bits, and the signature is a
    by-product of the run (the fast solver solves the crack held shut beside it), so it costs
    file space, not simulation. Phases are kept by default because the shipped training config
    reads them (``phase_inputs = "crank_angle"``); ``store_phases=False`` makes an amplitude-only
    file. Signatures serve training's ``signature_transplant`` (``crankcrack signatures`` then
    reads them from the file instead of simulating every cracked sample again).

    ``reuse``: a complete earlier file of the same protocol (e.g. a ``--samples`` prefix) whose
    samples are copied instead of simulated again (:func:`reuse_chunks`).

    One run at a time writes ``out`` (:func:`simulate.atomic.sole_writer`): a second one started
    beside it is refused instead of writing the same journal and HDF5 file."""
    if workers < 1:
        raise InputError(f"--workers {workers}: must be ≥ 1")
    if config.samples > MAX_SAMPLES:  # a --samples override skips the config's own check
        raise InputError(f"samples = {config.samples:,}: at most {MAX_SAMPLES:,} in one file")
    with sole_writer(output_file(out)):
        return _generate(config, out, workers, scheduler, resume, progress, reuse,
                         Stored(signals=store_signals, phases=store_phases, signatures=store_signatures))


def _generate(config: DatasetConfig, out: str | Path, workers: int, scheduler: str | None, resume: bool,
              progress: bool, reuse: str | Path | None, stored: Stored) -> dict:
    import h5py
    from tqdm import tqdm

    out = Path(out)
    journal = journal_path(out)
    identity = f"{config.digest} {stored.identity}\n"
    if journal.is_dir():  # an unfinished run: it must be this one
        found = (journal / _JOURNAL_ID).read_text() if (journal / _JOURNAL_ID).is_file() else ""
        if not found and not any(journal.glob("chunk_*.npz")):  # killed right after mkdir
            (journal / _JOURNAL_ID).write_text(identity)
            found = identity
        if found != identity:
            raise InputError(f"{journal}: an unfinished run of another config (or {Stored.SETTING}) "
                             "is there; finish it with its own command, or delete the folder")
    elif out.exists():
        from .dataset import open_dataset

        f = open_dataset(out, allow_incomplete=True)  # foreign or damaged: one clear line
        try:
            same_config = f.attrs.get("config_sha256") == config.digest
            same = same_config and Stored.of_file(f.attrs) == stored
            complete = bool(f.attrs.get("complete"))
        finally:
            f.close()
        if complete and same:
            return {**_summary(out, config, 0.0, 0), "already_complete": True}
        why = "unfinished, without journal"
        if complete:
            why = "complete, another config" if not same_config else f"complete, made with another {Stored.SETTING}"
        raise InputError(f"--out {out}: exists ({why}); choose another file or delete it")
    elif resume:
        raise InputError(f"--resume: nothing to resume at {out} (no file, no journal)")
    client = _connect(scheduler) if scheduler else None  # a bad address leaves no file behind
    created = not journal.is_dir()
    if created:
        journal.mkdir()
        (journal / _JOURNAL_ID).write_text(identity)

    journaled_before = set(_journal_chunks(journal, config))  # by the run being resumed, if any
    if reuse is not None:
        if Path(reuse).resolve() == out.resolve():
            raise InputError(f"--reuse {reuse}: that is the --out file itself")
        missing = [n for n in range(config.n_chunks) if n not in _journal_chunks(journal, config)]
        try:
            reused = reuse_chunks(Path(reuse), config, journal, missing, stored)
        except InputError:  # refused before anything was journaled: leave no trace of this run
            if created and not any(journal.glob("chunk_*.npz")):
                shutil.rmtree(journal)
            raise
        if progress and reused:
            print(f"reused {reused} samples of {reuse} (one chunk simulated again: identical)", file=sys.stderr)
    saved = _journal_chunks(journal, config)
    # The HDF5 file is rebuilt from the journal: after a crash it may be damaged anywhere.
    with written_whole(out) as building:
        create(building, config, stored)
        with h5py.File(building, "r+") as f:
            for number, path in sorted(saved.items()):
                try:
                    write_chunk(f, config, number, _load_chunk(path))
                except (OSError, ValueError, KeyError):  # a chunk file cut short by the crash: redo it
                    path.unlink(missing_ok=True)
                    del saved[number]

    todo = [n for n in range(config.n_chunks) if n not in saved]
    done_samples = sum(len(config.chunk(n)) for n in saved)
    resumed = sorted(set(saved) & journaled_before)
    if resumed and todo:
        # Resuming: the config digest matches, but the code may not. One journaled chunk is simulated
        # again and must match bit for bit, or the finished file would mix two solvers' samples.
        probe = resumed[0]
        _check_probe(journal, probe, simulate_chunk(config, probe, stored)[1],
                     _load_chunk(saved[probe]), resumed=True)
        if progress:
            print(f"resuming: {done_samples} samples journaled (chunk {probe} simulated again: identical)",
                  file=sys.stderr)
    started = time.perf_counter()
    failures: Counter = Counter()
    bar = tqdm(total=config.samples, initial=done_samples, unit="sim", desc=f"generate {out.name}",
               file=sys.stderr, disable=not progress, smoothing=0.05, mininterval=1.0)
    try:
        with h5py.File(out, "r+") as f:
            for number, arrays in _executor_results(config, todo, workers, client, stored):
                _save_chunk(journal, number, arrays)
                write_chunk(f, config, number, arrays)
                failed = arrays["meta/status"] == FAILED
                failures.update(str(r).split(":")[0] for r in arrays["meta/failure_reason"][failed])
                bar.update(len(config.chunk(number)))
                if failures:
                    bar.set_postfix(failed=sum(failures.values()))
            if not np.all(f["meta/chunk_done"][:]):
                raise RuntimeError("internal error: chunks missing after the run")
            mark_complete(f)
        with open(out, "rb") as fh:
            os.fsync(fh.fileno())
        shutil.rmtree(journal)
    finally:
        bar.close()
    return _summary(out, config, time.perf_counter() - started, config.samples - done_samples)


def _summary(out: Path, config: DatasetConfig, seconds: float, simulated: int) -> dict:
    import h5py

    with h5py.File(out, "r") as f:
        status = f["meta/status"][:]
        reasons = f["meta/failure_reason"][:]
    failed = status == FAILED
    return {
        "out": str(out), "samples": int(config.samples), "ok": int(np.count_nonzero(status == OK)),
        "failed": int(np.count_nonzero(failed)),
        "failure_reasons": dict(Counter(r.decode() if isinstance(r, bytes) else str(r) for r in reasons[failed])),
        "seconds": seconds, "simulated_this_run": simulated,
        "bytes": out.stat().st_size, "bytes_per_sample": out.stat().st_size / config.samples,
        "already_complete": False,
    }
