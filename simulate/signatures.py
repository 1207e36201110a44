"""Crack signatures of a dataset's cracked samples (``crankcrack signatures``).

A crack adds to an engine's lines: the cracked run's complex lines minus those of the same engine
with the crack held shut (the healthy twin the fast solver solves beside every cracked run), in a
file's convention Z_k = A_k e^{iφ_k} = 2 c_k (:func:`simulate.generate.sample_signature`). This
module simulates the cracked samples of a finished ``crankcrack generate`` file again — the same
draw, case and solver settings as the generator's, each one checked against the clean crack index
the file stored for it — and writes their signatures clean, without the record's noise, for
learn's ``signature_transplant``: a crack shown on another healthy training engine at nearly its
speed (learn/train.py). Every split's cracks are written; training takes its own split's only
(learn.data.transplant_pool), so one file serves the random split, the speed split and any seed.
A file made with ``crankcrack generate --store-signatures`` already keeps each cracked sample's
signature (the same bits: it comes from the same run); they are then read from it, not simulated.

The output (NPZ, written atomically) holds ``rows`` (file rows, ascending), ``signatures``
(n, channels, K) complex64 with NaN above each sample's band, ``min_depth``/``max_depth``,
``seed`` = −1 (every split) and the file's ``dataset_sha256``. A killed run resumes from its
journal (``OUT.journal/``, blocks of :data:`BLOCK` rows written atomically) and loses nothing.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from .atomic import output_file, sole_writer, written_whole
from .dataset import OK, Stored, dataset_hash, open_dataset, read
from .errors import InputError
from .protocol import DatasetConfig, draw_sample
from .workers import spawned_results

BLOCK = 256  # rows per journal block: a killed run loses at most one block per worker in flight
INDEX_TOLERANCE = 1e-6  # relative: the file keeps the clean crack index as float32 (≈ 6e-8)
FORMAT = "crankcrack-crack-signatures"


@dataclasses.dataclass(frozen=True)
class SignaturePlan:
    """What one signature run makes: the file, its rows and the identity a journal must carry."""

    data: Path
    dataset_sha256: str
    min_depth: float
    max_depth: float
    rows: np.ndarray  # file rows of the cracked samples with min_depth < a/h ≤ max_depth, ascending
    stored_index: np.ndarray  # (rows, channels) the file's clean crack index of each
    in_file: bool = False  # the file keeps them (`generate --store-signatures`): read, not simulated

    @property
    def identity(self) -> str:
        return json.dumps({"dataset_sha256": self.dataset_sha256, "min_depth": self.min_depth,
                           "max_depth": self.max_depth, "rows": int(self.rows.size), "block": BLOCK})

    def block(self, number: int) -> np.ndarray:
        return self.rows[number * BLOCK: (number + 1) * BLOCK]

    @property
    def n_blocks(self) -> int:
        return -(-self.rows.size // BLOCK)


def plan_signatures(data: str | Path, config: DatasetConfig, min_depth: float = 0.0,
                    max_depth: float = 0.2) -> tuple[SignaturePlan, DatasetConfig]:
    """Check that ``config`` is the protocol that made ``data`` and list the cracks to simulate.

    Returns the plan and the config with the file's sample count (a ``--samples`` prefix's draws
    are the full protocol's). Every refusal is one InputError line."""
    data = Path(data)
    if not 0.0 <= min_depth < max_depth <= 1.0:
        raise InputError(f"--min-depth {min_depth} / --max-depth {max_depth}: need 0 ≤ min < max ≤ 1 (a/h)")
    with open_dataset(data) as f:  # foreign, damaged or unfinished: one line from open_dataset
        a = f.attrs
        checks = (("protocol", a.get("config_toml"), config.text),
                  ("crankshaft file", a.get("crankshaft_toml"), Path(config.crankshaft_file).read_text(encoding="utf-8")),
                  ("engine file", a.get("engine_toml"), Path(config.engine_file).read_text(encoding="utf-8")))
        for what, theirs, ours in checks:
            if theirs != ours:
                raise InputError(f"--config {config.source}: its {what} is not the one that made {data}")
        config = dataclasses.replace(config, samples=int(a["n_samples"]))
        if a.get("config_sha256") != config.digest:
            raise InputError(f"--config {config.source}: not the protocol that made {data} (config digest differs)")
        status = read(f, "meta/status")
        cracked = read(f, "labels/crack_present") == 1
        depth = read(f, "labels/depth_ratio")
        index = read(f, "meta/crack_index_clean")
        in_file = Stored.of_file(a).signatures
        if in_file and "crack_signature" not in f:
            raise InputError(f"{data}: damaged dataset: made with --store-signatures, but crack_signature is missing")
    rows = np.flatnonzero((status == OK) & cracked & (depth > min_depth) & (depth <= max_depth))
    if rows.size == 0:
        raise InputError(f"{data}: no cracked sample with {min_depth} < a/h ≤ {max_depth}")
    plan = SignaturePlan(data, dataset_hash(data), float(min_depth), float(max_depth), rows, index[rows], in_file)
    return plan, config


def signatures_in_file(plan: SignaturePlan, window: int = 1024) -> np.ndarray:
    """The signatures of ``plan.rows`` as a ``--store-signatures`` file keeps them (crack_signature),
    read ``window`` file rows at a time (memory bounded whatever the rows). Each must be there: a
    cracked sample that ran has one wherever its spectrum has lines."""
    parts = []
    starts = np.unique(plan.rows // window) * window
    with open_dataset(plan.data) as f:
        for lo in starts:
            rows = plan.rows[np.searchsorted(plan.rows, lo): np.searchsorted(plan.rows, lo + window)]
            span = slice(int(lo), int(rows[-1]) + 1)
            part = read(f, "crack_signature", span)[rows - lo]
            lost = np.isfinite(read(f, "spectra", span)[rows - lo]) & ~np.isfinite(part)
            if lost.any():
                row = int(rows[np.flatnonzero(lost.any(axis=(1, 2)))[0]])
                raise InputError(f"{plan.data}: crack_signature of row {row} is missing where its spectrum has lines "
                                 "(a damaged file)")
            parts.append(part.astype(np.complex64, copy=False))
    return np.concatenate(parts)


def signature_block(config: DatasetConfig, rows: np.ndarray, stored_index: np.ndarray) -> np.ndarray:
    """The signatures of ``rows`` (runs in a worker), each checked against the file's crack index."""
    from threadpoolctl import threadpool_limits

    from .generate import sample_signature

    out = np.empty((rows.size, len(config.channels), config.half_orders), np.complex64)
    # One BLAS thread, as the generator: the same bits whatever the worker count.
    with threadpool_limits(1):
        for i, row in enumerate(rows):
            sig, index, steady = sample_signature(config, draw_sample(config, int(row)))
            ref = stored_index[i]
            dev = float(np.max(np.abs(index - ref) / np.maximum(np.abs(ref), 1e-30)))
            if not steady or dev > INDEX_TOLERANCE:
                raise InputError(f"row {int(row)}: not the file's sample (clean crack index off by {dev:.2g}, "
                                 f"steady {steady}): the file was made by another crankcrack or another protocol")
            out[i] = sig
    return out


def journal_path(out: Path) -> Path:
    return out.with_name(out.name + ".journal")


def _block_file(journal: Path, number: int) -> Path:
    return journal / f"block_{number:06d}.npy"


def _save_block(journal: Path, number: int, sigs: np.ndarray) -> None:
    with written_whole(_block_file(journal, number), durable=True) as partial, open(partial, "wb") as fh:
        np.save(fh, sigs)


def _journaled(journal: Path, plan: SignaturePlan) -> dict[int, np.ndarray]:
    """The journal's finished blocks (a block cut short by a crash is dropped and made again)."""
    found = {}
    for number in range(plan.n_blocks):
        path = _block_file(journal, number)
        if path.is_file():
            try:
                sigs = np.load(path, allow_pickle=False)
            except (OSError, ValueError):
                path.unlink()
                continue
            if sigs.shape[0] == plan.block(number).size:
                found[number] = sigs
    return found


def _numbered_block(number: int, config: DatasetConfig, rows: np.ndarray, stored_index: np.ndarray):
    return number, signature_block(config, rows, stored_index)


def _block_results(config: DatasetConfig, plan: SignaturePlan, todo: list[int], workers: int):
    """Yield (block number, signatures) as blocks finish."""
    jobs = ((n, config, plan.block(n), plan.stored_index[n * BLOCK: n * BLOCK + plan.block(n).size]) for n in todo)
    yield from spawned_results(_numbered_block, jobs, workers)


def make_signatures(data: str | Path, config: DatasetConfig, out: str | Path, min_depth: float = 0.0,
                    max_depth: float = 0.2, workers: int = 1, progress: bool = True) -> dict:
    """Write the signatures of ``data``'s cracked samples with min_depth < a/h ≤ max_depth to ``out``
    (or finish a killed run of the same command); returns a summary. One run at a time writes
    ``out`` (:func:`simulate.atomic.sole_writer`)."""
    if workers < 1:
        raise InputError(f"--workers {workers}: must be ≥ 1")
    with sole_writer(output_file(out)):
        return _make_signatures(data, config, Path(out), min_depth, max_depth, workers, progress)


def _make_signatures(data, config: DatasetConfig, out: Path, min_depth: float, max_depth: float, workers: int,
                     progress: bool) -> dict:
    from tqdm import tqdm

    plan, config = plan_signatures(data, config, min_depth, max_depth)
    journal = journal_path(out)
    summary = {"out": str(out), "data": str(data), "dataset_sha256": plan.dataset_sha256, "signatures": int(plan.rows.size),
               "min_depth": plan.min_depth, "max_depth": plan.max_depth, "read_from_file": plan.in_file}
    if not journal.is_dir() and out.exists():
        if _same_signatures(out, plan):
            return {**summary, "already_complete": True, "simulated_this_run": 0, "seconds": 0.0}
        raise InputError(f"--out {out}: exists (not these signatures of {data}); choose another file or delete it")
    if journal.is_dir():  # an unfinished run: it must be this one
        ident = journal / "plan.json"
        found = ident.read_text() if ident.is_file() else ""
        if found and found != plan.identity:
            raise InputError(f"{journal}: an unfinished run of another file or depth range is there; finish it with "
                             "its own command, or delete the folder")
        ident.write_text(plan.identity)
    started = time.perf_counter()
    if plan.in_file:  # made by `generate --store-signatures`: the same bits, read in seconds, no journal
        signatures, done = signatures_in_file(plan), plan.rows.size
    else:
        if not journal.is_dir():
            journal.mkdir()
            (journal / "plan.json").write_text(plan.identity)
        blocks = _journaled(journal, plan)
        todo = [n for n in range(plan.n_blocks) if n not in blocks]
        done = sum(plan.block(n).size for n in blocks)
        if progress and blocks:
            print(f"resuming: {done} signatures journaled", file=sys.stderr)
        bar = tqdm(total=plan.rows.size, initial=done, unit="sim", desc=f"signatures {out.name}", file=sys.stderr,
                   disable=not progress, smoothing=0.05, mininterval=1.0)
        try:
            for number, sigs in _block_results(config, plan, todo, workers):
                _save_block(journal, number, sigs)
                blocks[number] = sigs
                bar.update(sigs.shape[0])
        finally:
            bar.close()
        signatures = np.concatenate([blocks[n] for n in range(plan.n_blocks)])
    with written_whole(out, durable=True) as partial, open(partial, "wb") as fh:
        np.savez(fh, format=np.array(FORMAT), rows=plan.rows.astype(np.int64), signatures=signatures,
                 min_depth=np.array(plan.min_depth), max_depth=np.array(plan.max_depth), seed=np.array(-1),
                 dataset_sha256=np.array(plan.dataset_sha256))
    if journal.is_dir():
        shutil.rmtree(journal)
    return {**summary, "already_complete": False, "simulated_this_run": int(plan.rows.size - done),
            "seconds": time.perf_counter() - started}


def _same_signatures(path: Path, plan: SignaturePlan) -> bool:
    try:
        with np.load(path, allow_pickle=False) as z:
            min_depth = float(z["min_depth"]) if "min_depth" in z.files else 0.0  # files of the benchmark script it replaced
            return (str(z["dataset_sha256"]) == plan.dataset_sha256 and min_depth == plan.min_depth
                    and float(z["max_depth"]) == plan.max_depth and np.array_equal(z["rows"], plan.rows))
    except Exception:  # not an npz, or another one
        return False
