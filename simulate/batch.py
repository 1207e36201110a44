"""Batches of simulations: many cases in, channel spectra out, in order, with bounded memory.

:func:`simulate_batch` takes any iterable of :class:`Case` (a generator is fine: cases are drawn
only as workers free up) and yields one :class:`CaseResult` per case, in the cases' order. Cases
run in chunks of ``chunk_size`` on a pool of ``workers`` processes (``workers=1``: in this
process); at most two chunks per worker are in flight, so memory does not grow with the batch.
Each case runs the fast solver (:func:`simulate.fast.run_fast`) or the reference one; in the fast
one, consecutive cases of a chunk that differ only in their operating point share the set-up
(assembly, eigensolution, reduction: :class:`simulate.fast.FastModelCache`), with the same bits.
"""

from __future__ import annotations

import itertools
import os
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Iterable, Iterator

import numpy as np

from .assembly import Crack
from .crankshaft import Crankshaft
from .engine import Engine
from .fast import FastModelCache, FastSettings, run_fast
from .loads import OperatingPoint
from .simulation import SolverSettings, run_simulation
from .spectra import CHANNELS
from .workers import exit_with_parent


@dataclass(frozen=True)
class Case:
    """One simulation: the crankshaft and engine, the operating point, the crack (or none)."""

    crankshaft: Crankshaft
    engine: Engine
    point: OperatingPoint
    crack: Crack | None = None
    settings: SolverSettings = field(default_factory=SolverSettings)  # damping, hysteresis


@dataclass(frozen=True, eq=False)
class CaseResult:
    """What a batch keeps of a simulation: spectra, crack indices, solver facts (signals on request)."""

    index: int
    half_orders: np.ndarray  # (n_channels, band + 1), channels in spectra.CHANNELS order
    crack_index: np.ndarray  # (n_channels,)
    steady: bool
    cycles: int
    switches: int
    signals: np.ndarray | None = None  # (n_channels, n_samples) of the analysed cycle(s)
    signal_step_s: float | None = None


def _run_one(index: int, case: Case, solver: str, fast: FastSettings, keep_signals: bool,
             cache: FastModelCache | None = None) -> CaseResult:
    if solver == "fast":
        r = run_fast(case.crankshaft, case.engine, case.point, case.crack, case.settings, fast, cache)
    else:
        r = run_simulation(case.crankshaft, case.engine, case.point, case.crack, case.settings)
    return CaseResult(
        index=index,
        half_orders=np.array([r.half_orders[c] for c in CHANNELS]),
        crack_index=np.array([r.crack_index[c] for c in CHANNELS]),
        steady=r.steady,
        cycles=r.cycles_simulated or r.settings.cycles,
        switches=int(r.switch_times_s.size),
        signals=np.array([r.signals[c] for c in CHANNELS]) if keep_signals else None,
        signal_step_s=r.time_step_s if keep_signals else None)


def _run_chunk(chunk: list[tuple[int, Case]], solver: str, fast: FastSettings,
               keep_signals: bool) -> list[CaseResult]:
    cache = FastModelCache()  # cases of a chunk on one crankshaft, engine and crack share the set-up
    return [_run_one(i, case, solver, fast, keep_signals, cache) for i, case in chunk]


def simulate_batch(cases: Iterable[Case], solver: str = "fast", fast: FastSettings = FastSettings(),
                   workers: int = 1, chunk_size: int = 16, keep_signals: bool = False) -> Iterator[CaseResult]:
    """Yield the result of every case, in order (see the module docstring)."""
    if solver not in ("fast", "reference"):
        raise ValueError(f"solver = {solver!r}: must be 'fast' or 'reference'")
    if workers < 1 or chunk_size < 1:
        raise ValueError(f"workers = {workers}, chunk_size = {chunk_size}: both must be ≥ 1")
    numbered = enumerate(cases)
    chunks = iter(lambda: list(itertools.islice(numbered, chunk_size)), [])
    if workers == 1:
        for chunk in chunks:
            yield from _run_chunk(chunk, solver, fast, keep_signals)
        return
    with ProcessPoolExecutor(max_workers=workers, initializer=exit_with_parent, initargs=(os.getpid(),)) as pool:
        pending: deque = deque()
        for chunk in itertools.islice(chunks, 2 * workers):
            pending.append(pool.submit(_run_chunk, chunk, solver, fast, keep_signals))
        while pending:
            done = pending.popleft().result()
            nxt = next(chunks, None)
            if nxt is not None:
                pending.append(pool.submit(_run_chunk, nxt, solver, fast, keep_signals))
            yield from done
