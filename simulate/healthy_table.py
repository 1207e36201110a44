"""The nominal healthy engine's lines over speed and load: a physics baseline for the classifier.

A dataset protocol describes one engine type. Its *nominal* engine (no cylinder scatter, bearings,
damping, dashpots and sections as drawn, no crack, no noise) has half-order lines that move with
speed (resonances fixed in Hz sweep across the orders) and with load (the gas forces). A network
has to learn that dependence from examples before it can see a shallow crack against it; this
module simulates it once instead, on a grid, so that a sample's lines can be read *relative to the
healthy engine at its own speed and load* (learn.data.model_inputs). The classifier study of issue
7 measured what that buys (docs/classifier.md, "A physics baseline as input").

The grid is geometric in speed (``rpm_step`` relative; the tachometer's own error in the protocols
is ±0.5%) and uniform in peak pressure; lines are stored as log10 amplitudes and read by linear
interpolation in log speed and in pressure. The load is not measured in service, so
:meth:`HealthyTable.fit_pressure` finds it from the sample's own in-band lines (k ≤ 40), in
amplitude, each channel weighted by its own power, so the strong lines decide (a line under the
noise floor has a log residual of any size).

    crankcrack healthy-table data/configs/realistic_union.toml --out runs/healthy_union.npz --workers 2
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .atomic import output_file, written_whole
from .errors import InputError
from .workers import exit_with_parent

FORMAT = "crankcrack-healthy-table"
VERSION = 1
FIT_LINES = 40  # the paper's in-band lines: they carry the load, not the crack
FIT_STEP_MPA = 0.05  # resolution of the pressure fit


@dataclass(frozen=True, eq=False)
class HealthyTable:
    """log10 line amplitudes of the nominal healthy engine, (speeds, pressures, channels, K)."""

    rpm: np.ndarray  # geometric grid
    pressure_mpa: np.ndarray  # uniform grid
    log_lines: np.ndarray  # float32; NaN above a sample's band (protocols with spectra.max_hz)
    channels: tuple[str, ...]
    protocol_sha256: str  # of the crankshaft, engine and crack/solver settings it was made from

    @property
    def sha256(self) -> str:
        h = hashlib.sha256(self.protocol_sha256.encode())
        for a in (self.rpm, self.pressure_mpa, self.log_lines):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def at_rpm(self, rpm: np.ndarray) -> np.ndarray:
        """(n, pressures, channels, K) at each speed; speeds outside the grid are an InputError."""
        rpm = np.asarray(rpm, float)
        lo, hi = self.rpm[0], self.rpm[-1]
        if not (np.all(np.isfinite(rpm)) and rpm.min() >= lo * (1 - 1e-9) and rpm.max() <= hi * (1 + 1e-9)):
            raise InputError(f"rpm {rpm.min():.6g}–{rpm.max():.6g}: outside the healthy table's {lo:.6g}–{hi:.6g} rpm")
        u = (np.log(rpm) - math.log(lo)) / math.log(self.rpm[1] / lo)
        i = np.clip(np.floor(u).astype(int), 0, self.rpm.size - 2)
        w = (u - i).astype(np.float32)[:, None, None, None]
        return (1 - w) * self.log_lines[i] + w * self.log_lines[i + 1]

    def _pressure_weights(self, pressure_mpa: np.ndarray):
        p = np.clip(np.asarray(pressure_mpa, float), self.pressure_mpa[0], self.pressure_mpa[-1])
        j = np.clip(np.searchsorted(self.pressure_mpa, p, side="right") - 1, 0, self.pressure_mpa.size - 2)
        w = (p - self.pressure_mpa[j]) / (self.pressure_mpa[j + 1] - self.pressure_mpa[j])
        return j, w.astype(np.float32)

    def fit_pressure(self, log_x: np.ndarray, at_rpm: np.ndarray) -> np.ndarray:
        """The peak pressure (MPa, on a 0.05-MPa grid) whose lines k ≤ 40 best match each sample's
        (``log_x`` (n, channels, K) log10 amplitudes; ``at_rpm`` = :meth:`at_rpm` of its speeds)."""
        fine = np.arange(self.pressure_mpa[0], self.pressure_mpa[-1] + 1e-9, FIT_STEP_MPA)
        j, w = self._pressure_weights(fine)
        low = at_rpm[..., :FIT_LINES]
        cand = 10.0 ** ((1 - w)[None, :, None, None] * low[:, j] + w[None, :, None, None] * low[:, j + 1])
        seen = 10.0 ** log_x[:, None, :, :FIT_LINES]
        err = np.nansum(np.nansum((cand - seen) ** 2, axis=3) / np.nansum(cand ** 2, axis=3), axis=2)
        return fine[np.argmin(err, axis=1)]

    def lines(self, rpm: np.ndarray, pressure_mpa: np.ndarray | None = None,
              log_x: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(log10 healthy lines (n, channels, K), pressures used): at the given pressures, or at
        those fitted to ``log_x``. Works 500 samples at a time (the grid slice is (n, P, c, K))."""
        rpm = np.atleast_1d(np.asarray(rpm, float))
        out = np.empty((rpm.size, *self.log_lines.shape[2:]), np.float32)
        used = np.empty(rpm.size)
        for start in range(0, rpm.size, 500):
            s = slice(start, start + 500)
            grid = self.at_rpm(rpm[s])
            p = self.fit_pressure(log_x[s], grid) if pressure_mpa is None else np.atleast_1d(pressure_mpa)[s]
            j, w = self._pressure_weights(p)
            n = np.arange(grid.shape[0])
            out[s] = (1 - w)[:, None, None] * grid[n, j] + w[:, None, None] * grid[n, j + 1]
            used[s] = p
        return out, used


def _protocol_hash(config) -> str:
    """What a protocol's nominal engine depends on (a simulate.protocol.DatasetConfig)."""
    h = hashlib.sha256()
    for part in (Path(config.crankshaft_file).read_bytes(), Path(config.engine_file).read_bytes(),
                 repr((config.channels, config.half_orders, config.max_hz, config.min_half_orders,
                       config.harmonics, config.hysteresis_relative, config.steady_tolerance)).encode()):
        h.update(hashlib.sha256(part).digest())
    return h.hexdigest()


MAX_TABLE_POINTS = 100_000  # the default grid is a few thousand


def _grid(config, rpm_step: float, pressure_step_mpa: float) -> tuple[np.ndarray, np.ndarray]:
    lo = config.rpm_range[0] * (1 - config.rpm_jitter) * (1 - rpm_step)
    hi = config.rpm_range[1] * (1 + config.rpm_jitter) * (1 + rpm_step)
    n = int(math.ceil(math.log(hi / lo) / math.log1p(rpm_step))) + 1
    p_lo, p_hi = (x / 1e6 for x in config.peak_pressure_range_pa)
    m = max(2, int(math.ceil((p_hi - p_lo) / pressure_step_mpa - 1e-9)) + 1)
    if n * m > MAX_TABLE_POINTS:  # before the grid is built: each point is a simulation
        raise InputError(f"healthy table: rpm step {rpm_step:g} × pressure step {pressure_step_mpa:g} MPa make "
                         f"{n:,} × {m:,} = {n * m:,} simulations; at most {MAX_TABLE_POINTS:,} (about 3 hours on 2 cores)")
    return lo * (1 + rpm_step) ** np.arange(n), np.linspace(p_lo, p_lo + (m - 1) * pressure_step_mpa, m)


@functools.lru_cache(maxsize=1)
def _nominal_set_ups():
    """One set-up cache per process: the grid's points share the nominal engine, so its assembly,
    eigensolution and reduction are made once; the lines are bit for bit those of a set-up made
    per point (simulate.fast.FastModelCache)."""
    from .fast import FastModelCache

    return FastModelCache(size=2)


def nominal_lines(config, rpm: float, pressure_mpa: float) -> np.ndarray:
    """One nominal healthy simulation (fast solver, no crack element): lines (channels, K), NaN
    above the protocol's band at that speed."""
    from .fast import run_fast
    from .protocol import band_lines, draw_sample, sample_case

    draw = draw_sample(config, 0)
    p = pressure_mpa * 1e6
    nominal = replace(draw, cracked=False, depth_ratio=0.0, rpm=rpm, rpm_measured=rpm, peak_pressure_pa=p,
                      cylinder_peak_pressure_pa=(p,) * len(draw.cylinder_peak_pressure_pa),
                      cylinder_peak_angle_deg=(config.engine.peak_pressure_angle_deg,) * len(draw.cylinder_peak_angle_deg),
                      weak_cylinder=0, misfire_cylinder=0,
                      bearing_stiffness_factors=(1.0,) * len(draw.bearing_stiffness_factors),
                      damping_factor=1.0, dashpot_factor=1.0,
                      section_factors=((1.0, 1.0, 1.0),) * len(draw.section_factors))
    case = sample_case(config, nominal)
    r = run_fast(case.crankshaft, case.engine, case.point, None, case.settings, config.fast_settings,
                 _nominal_set_ups())
    n_band = band_lines(config.half_orders, config.max_hz, rpm, config.min_half_orders)
    out = np.full((len(config.channels), config.half_orders), np.nan)
    for i, c in enumerate(config.channels):
        out[i, :n_band] = r.half_orders[c][1:n_band + 1]
    return out


@functools.lru_cache(maxsize=4)
def _worker_config(source: str):
    """A worker reads the protocol once, not once per grid point."""
    from .protocol import load_config

    return load_config(source)


def _job(args):
    source, rpm, p = args
    return nominal_lines(_worker_config(source), rpm, p)


def build_healthy_table(config, rpm_step: float = 0.005, pressure_step_mpa: float = 0.25, workers: int = 1,
                        progress: bool = True) -> HealthyTable:
    """Simulate the protocol's nominal healthy engine on the grid (speeds × pressures runs)."""
    if not 0 < rpm_step <= 0.1:
        raise InputError(f"healthy table: rpm step {rpm_step}: must be in (0, 0.1] (relative)")
    if not 0 < pressure_step_mpa <= 5.0:
        raise InputError(f"healthy table: pressure step {pressure_step_mpa} MPa: must be in (0, 5]")
    rpm, pressure = _grid(config, rpm_step, pressure_step_mpa)
    jobs = [(config.source, float(r), float(p)) for r in rpm for p in pressure]
    from tqdm import tqdm

    bar = tqdm(total=len(jobs), desc="healthy table", unit="sim", disable=not progress)
    if workers > 1:
        from multiprocessing import get_context

        with get_context("spawn").Pool(workers, initializer=exit_with_parent, initargs=(os.getpid(),)) as pool:
            lines = []
            for v in pool.imap(_job, jobs, chunksize=8):
                lines.append(v)
                bar.update()
    else:
        lines = []
        for _, r, p in jobs:
            lines.append(nominal_lines(config, r, p))
            bar.update()
    bar.close()
    arr = np.array(lines).reshape(rpm.size, pressure.size, len(config.channels), config.half_orders)
    log_lines = np.log10(np.maximum(arr, 1e-300)).astype(np.float32)
    return HealthyTable(rpm, pressure, log_lines, tuple(config.channels), _protocol_hash(config))


def save_table(table: HealthyTable, path: str | Path) -> None:
    """Write whole (a killed run leaves no file that looks complete) into an existing folder."""
    with written_whole(output_file(path)) as partial, open(partial, "wb") as fh:
        np.savez_compressed(fh, format=np.array(FORMAT), version=np.array(VERSION), rpm=table.rpm,
                            pressure_mpa=table.pressure_mpa, log_lines=table.log_lines,
                            channels=np.array(table.channels), protocol_sha256=np.array(table.protocol_sha256))


def load_table(path: str | Path, what: str = "healthy table") -> HealthyTable:
    """A table written by :func:`save_table`; one-line InputError for anything else."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} {path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as f:
            if str(f["format"]) != FORMAT:
                raise KeyError
            version = int(f["version"])
            if version != VERSION:
                raise InputError(f"{what} {path}: version {version}, this crankcrack reads {VERSION}")
            table = HealthyTable(f["rpm"], f["pressure_mpa"], f["log_lines"],
                                 tuple(str(c) for c in f["channels"]), str(f["protocol_sha256"]))
    except InputError:
        raise
    except Exception:  # not an npz, or an npz of something else
        raise InputError(f"{what} {path}: not a crankcrack healthy table (make one with `crankcrack healthy-table`)") from None
    if (table.log_lines.ndim != 4 or table.log_lines.shape[:2] != (table.rpm.size, table.pressure_mpa.size)
            or table.log_lines.shape[2] != len(table.channels) or table.rpm.size < 2 or table.pressure_mpa.size < 2):
        raise InputError(f"{what} {path}: inconsistent array shapes (damaged file)")
    return table
