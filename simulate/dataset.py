"""The dataset file (`crankcrack generate --out FILE.h5`): schema, writer and checked reader.

Layout (schema ``crankcrack.dataset``, version 1; documented for users in ``data/README.md``)::

    /                 attrs: schema, schema_version, crankcrack_version, complete, n_samples,
                      chunk_size, config_toml (verbatim), config_sha256, crankshaft_toml, engine_toml
    /axes/sample      (n,)       sample index                      ┐ dimension scales of
    /axes/channel     (c,)       channel names                     │ every per-sample dataset
    /axes/half_order  (K,)       k = 1..K, line at k·rpm/120 Hz    ┘
    /spectra          (n, c, K)  float32 half-order amplitudes, noise included; NaN unless status = ok
    /signals          (n, c, S)  float32 clean analysed cycle, S samples per cycle (--store-signals)
    /spectra_phase    (n, c, K)  float32 phase of each noisy line against the cycle's start (--store-phases)
    /labels/...       crack_present, depth_ratio, crack_element, web_index
    /params/...       rpm, rpm_measured, load and every nuisance value
    /meta/...         sample_seed, status (0 pending, 1 ok, 2 failed), failure_reason, cycles,
                      switches, cpu_seconds, crack_index_clean, chunk_done

Per-sample datasets are chunked along samples in the run's chunk size, gzip + shuffle +
fletcher32 (a flipped bit is a read error, never a wrong number). ``complete`` becomes True only
after the last chunk is in; :func:`open_dataset` refuses an incomplete, foreign or corrupted file
with one line.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import h5py
import numpy as np

from .errors import InputError
from .numerics import numerics_report
from .protocol import DatasetConfig
from .runfile import package_version
from .spectra import CHANNEL_UNITS
from .variation import throws

DATASET_SCHEMA = "crankcrack.dataset"
DATASET_SCHEMA_VERSION = 1
PENDING, OK, FAILED = 0, 1, 2
STATUS_NAMES = {PENDING: "pending", OK: "ok", FAILED: "failed"}


@dataclass(frozen=True)
class Field:
    """One per-sample dataset: path, dtype, trailing shape, units, meaning."""

    path: str
    dtype: object
    shape: tuple[int, ...]
    units: str
    description: str
    fill: object = 0


@dataclass(frozen=True)
class Stored:
    """The optional per-sample datasets a run keeps beside the spectra."""

    signals: bool = False  # --store-signals: the clean analysed cycle
    phases: bool = False  # --store-phases: the phase of every noisy line (spectra_phase)
    signatures: bool = False  # --store-signatures: each cracked sample's clean crack signature

    @classmethod
    def of(cls, value: "Stored | bool") -> "Stored":
        """A Stored; a bare bool is the --store-signals setting alone (the older call form)."""
        return value if isinstance(value, Stored) else cls(signals=bool(value))

    @classmethod
    def of_file(cls, attrs) -> "Stored":
        """The setting a dataset file was made with (its attributes; older files lack the newer keys)."""
        return cls(signals=bool(attrs.get("store_signals")), phases=bool(attrs.get("store_phases", False)),
                   signatures=bool(attrs.get("store_signatures", False)))

    @property
    def identity(self) -> str:
        """How a journal names the setting (runs without phases or signatures keep the older form)."""
        return (f"signals={int(self.signals)}" + (" phases=1" if self.phases else "")
                + (" signatures=1" if self.signatures else ""))

    SETTING = "--store-signals/--store-phases/--store-signatures setting"  # how messages name it


def signal_samples(config: DatasetConfig) -> int:
    """Samples per stored cycle: 8 per period of the band's top line (order domain, as the spectra)."""
    return 8 * config.half_orders


def fields(config: DatasetConfig, stored: Stored | bool = False) -> list[Field]:
    stored = Stored.of(stored)
    n_ch, n_k = len(config.channels), config.half_orders
    n_cyl, n_b = config.engine.n_cylinders, len(config.crankshaft.bearings)
    n_t = len(throws(config.crankshaft))
    out = [
        Field("spectra", np.float32, (n_ch, n_k), "channel units (see /axes/channel)",
              "half-order amplitude A(k) (single-sided peak) with measurement noise"
              + (f"; NaN above {config.max_hz:g} Hz at the sample's speed"
                 + (f" and beyond half-order {config.min_half_orders}" if config.min_half_orders else "")
                 + " (outside the band, not simulated)" if config.max_hz is not None else ""), np.nan),
        Field("labels/crack_present", np.int8, (), "1", "1 = cracked web, 0 = healthy"),
        Field("labels/depth_ratio", np.float64, (), "1", "relative slant depth a/h (0 healthy)"),
        Field("labels/crack_element", np.int16, (), "1", "cracked web element (paper numbering), 0 healthy"),
        Field("labels/web_index", np.int8, (), "1", "position of the cracked web in attrs web_elements, -1 healthy", -1),
        Field("params/rpm", np.float64, (), "rev/min", "true engine speed (the spectra are order-tracked at it)"),
        Field("params/rpm_measured", np.float64, (), "rev/min", "speed as the tachometer reports it (jitter)"),
        Field("params/peak_pressure_mpa", np.float64, (), "MPa", "operating point's peak cylinder pressure"),
        Field("params/cylinder_peak_pressure_mpa", np.float64, (n_cyl,), "MPa", "each cylinder's peak (scatter, weak)"),
        Field("params/cylinder_peak_angle_deg", np.float64, (n_cyl,), "deg ATDC", "each cylinder's peak angle"),
        Field("params/weak_cylinder", np.int8, (), "1", "weak cylinder (1-based), 0 none"),
        Field("params/misfire_cylinder", np.int8, (), "1", "misfiring (motored) cylinder (1-based), 0 none"),
        Field("params/bearing_stiffness_factor", np.float64, (n_b,), "1", "per main bearing"),
        Field("params/damping_factor", np.float64, (), "1", "on the Rayleigh damping ratios"),
        Field("params/dashpot_factor", np.float64, (), "1", "on the bearing dashpots"),
        Field("params/section_factor", np.float64, (n_t, 3), "1", "per throw: web width, web thickness, pin diameter"),
        Field("params/snr_db", np.float64, (), "dB", "healthy-twin signal power over noise power, lines 1..K (nan: none)", np.nan),
        Field("params/noise_line_rms", np.float64, (n_ch,), "channel units", "RMS of the complex noise added to each line"),
        Field("params/twin_element", np.int16, (), "1", "web element modelled as a crack element (closed when healthy)"),
        Field("meta/sample_seed", np.uint64, (), "1", "first word of SeedSequence(seed, spawn_key=(index,))"),
        Field("meta/status", np.int8, (), "1", "0 pending, 1 ok, 2 failed"),
        Field("meta/failure_reason", h5py.string_dtype(), (), "", "why a failed sample failed", ""),
        Field("meta/cycles", np.int16, (), "1", "engine cycles simulated"),
        Field("meta/switches", np.int64, (), "1", "crack state switches in the simulated cycles"),
        Field("meta/cpu_seconds", np.float32, (), "s", "CPU time of the sample (not deterministic)"),
        Field("meta/crack_index_clean", np.float64, (n_ch,), "1",
              "R_c of the noise-free lines (§7; in-band 40, 42 fixed frame) — a diagnostic, not an input", np.nan),
    ]
    if stored.phases:
        out.append(Field("spectra_phase", np.float32, (n_ch, n_k), "rad",
                         "phase φ(k) of each noisy line, y = Σ A(k) cos(2π k·rpm/120·t + φ(k)), t from the "
                         "simulated cycle's start (cycle angle 0: the firing top dead centre of the first cylinder "
                         "of the firing order); NaN where spectra is", np.nan))
    if stored.signatures:
        out.append(Field("crack_signature", np.complex64, (n_ch, n_k), "channel units",
                         "clean crack signature of a cracked sample: its complex lines minus those of the same "
                         "engine with the crack held shut, Z(k) = A(k) e^{iφ(k)} (the spectra_phase convention), "
                         "without noise; NaN for a healthy or failed sample and where spectra is NaN "
                         "(`crankcrack signatures` reads it instead of simulating)", complex(np.nan, np.nan)))
    if stored.signals:
        out.append(Field("signals", np.float32, (n_ch, signal_samples(config)), "channel units",
                         "clean analysed cycle from its lines k ≤ K (an ideal anti-aliased record), S = 8K points", np.nan))
    return out


def create(path: Path, config: DatasetConfig, stored: Stored | bool = False) -> None:
    """A new, empty (all pending) dataset file with every attribute, axis and dataset."""
    stored = Stored.of(stored)
    n, chunk = config.samples, config.chunk_size
    with h5py.File(path, "w", track_order=True) as f:
        f.attrs.update({
            "schema": DATASET_SCHEMA, "schema_version": DATASET_SCHEMA_VERSION,
            "crankcrack_version": package_version(), "complete": False, "n_samples": n, "chunk_size": chunk,
            "config_toml": config.text, "config_sha256": config.digest, "config_source": config.source,
            "crankshaft_toml": Path(config.crankshaft_file).read_text(encoding="utf-8"),
            "engine_toml": Path(config.engine_file).read_text(encoding="utf-8"),
            "web_elements": np.array(config.webs, np.int16), "store_signals": stored.signals,
            "store_phases": stored.phases, "store_signatures": stored.signatures,
            # Provenance of the bits (simulate/numerics.py): the libraries and kernels of the process
            # that wrote the file; a worker that ran other kernels says so on stderr as it runs.
            "numerics": json.dumps(numerics_report(), sort_keys=True),
        })
        axes = f.create_group("axes")
        sample = axes.create_dataset("sample", data=np.arange(n, dtype=np.int64))
        sample.make_scale("sample")
        channel = axes.create_dataset("channel", data=np.array(config.channels, dtype=h5py.string_dtype()))
        channel.attrs["units"] = np.array([CHANNEL_UNITS[c] for c in config.channels], dtype=h5py.string_dtype())
        channel.make_scale("channel")
        k = axes.create_dataset("half_order", data=np.arange(1, config.half_orders + 1, dtype=np.int32))
        k.attrs["description"] = "k: line at k·rpm/120 Hz (half-order k/2 of the crank speed)"
        k.make_scale("half_order")
        for fld in fields(config, stored):
            shape = (n, *fld.shape)
            text = fld.dtype is not None and h5py.check_string_dtype(np.dtype(fld.dtype)) is not None
            # Variable-length strings take no filters in HDF5; every number is checksummed.
            filters = {} if text else dict(compression="gzip", shuffle=True, fletcher32=True)
            d = f.create_dataset(fld.path, shape=shape, dtype=fld.dtype, chunks=(min(chunk, n), *fld.shape),
                                 fillvalue=fld.fill, **filters)
            d.attrs["units"] = fld.units
            d.attrs["description"] = fld.description
            d.dims[0].attach_scale(sample)
            if fld.path in ("spectra", "spectra_phase", "crack_signature", "signals"):
                d.dims[1].attach_scale(channel)
                if fld.path != "signals":
                    d.dims[2].attach_scale(k)
        f.create_dataset("meta/chunk_done", shape=(config.n_chunks,), dtype=bool, fillvalue=False)


def write_chunk(f: h5py.File, config: DatasetConfig, number: int, arrays: dict[str, np.ndarray]) -> None:
    """Store one chunk's arrays (keys = dataset paths) and mark it done, flushing the file."""
    rows = config.chunk(number)
    for key, value in arrays.items():
        f[key][rows.start: rows.stop] = value
    f["meta/chunk_done"][number] = True
    f.flush()


def mark_complete(f: h5py.File) -> None:
    f.attrs["complete"] = True
    f.flush()


def open_dataset(path: str | Path, allow_incomplete: bool = False) -> h5py.File:
    """Open a dataset for reading after checking it is ours, of this schema and complete.

    Every refusal is one InputError line naming the file and the reason.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such dataset file")
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable HDF5 file ({str(exc).splitlines()[0]})") from None
    try:
        if f.attrs.get("schema") != DATASET_SCHEMA:
            raise InputError(f"{path}: not a crankcrack dataset (schema attribute missing or foreign)")
        version = f.attrs.get("schema_version")
        if version != DATASET_SCHEMA_VERSION:
            raise InputError(f"{path}: dataset schema version {version}, this crankcrack reads "
                             f"version {DATASET_SCHEMA_VERSION}")
        n = int(f.attrs.get("n_samples", -1))
        missing = [p for p in ("spectra", "labels/crack_present", "labels/depth_ratio", "labels/web_index",
                               "params/rpm", "meta/status", "meta/chunk_done") if p not in f]
        if missing:
            raise InputError(f"{path}: damaged dataset: {missing[0]} is missing")
        if f["spectra"].shape[0] != n or f["meta/status"].shape[0] != n:
            raise InputError(f"{path}: damaged dataset: n_samples = {n} disagrees with the datasets")
        if not f.attrs.get("complete", False) and not allow_incomplete:
            done = int(np.count_nonzero(f["meta/chunk_done"][:]))
            raise InputError(f"{path}: incomplete dataset ({done} of {f['meta/chunk_done'].shape[0]} chunks): "
                             "an unfinished `crankcrack generate`; rerun the same command to finish it")
    except InputError:
        f.close()
        raise
    except (OSError, KeyError) as exc:
        f.close()
        raise InputError(f"{path}: damaged dataset ({str(exc).splitlines()[0]})") from None
    return f


def read(f: h5py.File, key: str, rows=slice(None)) -> np.ndarray:
    """Read a dataset's rows; a checksum or decompression failure is one InputError line."""
    try:
        return f[key][rows]
    except KeyError:
        raise InputError(f"{f.filename}: no dataset {key!r}") from None
    except OSError as exc:
        raise InputError(f"{f.filename}: corrupted data in {key!r} (checksum or decompression failed: "
                         f"{str(exc).splitlines()[0]})") from None


def dataset_hash(path) -> str:
    """SHA-256 of a dataset's spectra, labels and params (what a model learned from)."""
    h = hashlib.sha256()
    with open_dataset(path) as f:
        h.update(str(f.attrs["config_sha256"]).encode())
        for key in ("spectra", "labels/crack_present", "labels/depth_ratio", "labels/web_index", "params/rpm_measured"):
            h.update(np.ascontiguousarray(read(f, key)).tobytes())
    return h.hexdigest()


def describe_dataset(path: str | Path) -> dict:
    """What a dataset file holds, for `crankcrack info`: its provenance, progress, samples,
    labels' ranges, stored extras and (once complete) :func:`dataset_hash`. An unfinished run is
    described too; a foreign or damaged file is one InputError line (:func:`open_dataset`)."""
    path = Path(path)
    with open_dataset(path, allow_incomplete=True) as f:
        a = f.attrs
        status = read(f, "meta/status")
        cracked = (read(f, "labels/crack_present") == 1) & (status == OK)
        depth, rpm = read(f, "labels/depth_ratio"), read(f, "params/rpm")
        snr = read(f, "params/snr_db") if "params/snr_db" in f else np.full(status.shape, np.nan)
        # Only the failed rows: an unfinished file's unwritten strings cannot be read back (HDF5).
        failed_rows = np.flatnonzero(status == FAILED)
        reasons = read(f, "meta/failure_reason", failed_rows) if failed_rows.size and "meta/failure_reason" in f else []
        done = read(f, "meta/chunk_done")
        ok = status == OK
        finite_snr = snr[ok & np.isfinite(snr)]

        def span(values):
            return [float(values.min()), float(values.max())] if values.size else None

        failures: dict[str, int] = {}
        for r in reasons:
            key = (r.decode() if isinstance(r, bytes) else str(r)).split(":")[0]
            failures[key] = failures.get(key, 0) + 1
        described = {
            "kind": "dataset", "path": str(path), "schema": str(a.get("schema")), "schema_version": int(a["schema_version"]),
            "crankcrack_version": str(a.get("crankcrack_version", "")), "complete": bool(a.get("complete", False)),
            "chunks_done": int(np.count_nonzero(done)), "chunks": int(done.size), "samples": int(status.size),
            "ok": int(np.count_nonzero(ok)), "failed": int(np.count_nonzero(status == FAILED)),
            "pending": int(np.count_nonzero(status == PENDING)), "failure_reasons": failures,
            "cracked": int(np.count_nonzero(cracked)), "healthy": int(np.count_nonzero(ok & ~cracked)),
            "depth_ratio": span(depth[cracked]), "rpm": span(rpm[ok]),
            "snr_db": span(finite_snr), "noise_free": int(np.count_nonzero(ok) - finite_snr.size),
            "channels": [c.decode() if isinstance(c, bytes) else str(c) for c in f["axes/channel"][:]],
            "half_orders": int(f["spectra"].shape[2]), "web_elements": [int(w) for w in a.get("web_elements", [])],
            "stored": asdict(Stored.of_file(a)),
            "config_source": str(a.get("config_source", "")), "config_sha256": str(a.get("config_sha256", "")),
            "numerics": json.loads(a["numerics"]) if "numerics" in a else None,
            "bytes": path.stat().st_size,
        }
    described["dataset_sha256"] = dataset_hash(path) if described["complete"] else None
    return described
