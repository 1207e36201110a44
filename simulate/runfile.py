"""The HDF5 file of one simulation (`crankcrack simulate --out RUN.h5`).

Self-describing: schema name and version, package version, every input as an attribute with its
SI unit in the name, time signals and spectra with units, half-order axis as a dimension scale.
Written to a temporary file and renamed at the end, so a killed run never leaves a file that
looks complete; ``complete = True`` is the last attribute written.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import h5py
import numpy as np

from .atomic import output_file, written_whole
from .errors import InputError
from .simulation import SimulationResult
from .spectra import CHANNEL_UNITS, CHANNELS

RUN_SCHEMA = "crankcrack.run"
RUN_SCHEMA_VERSION = 1


def package_version() -> str:
    try:
        return metadata.version("crankcrack")
    except metadata.PackageNotFoundError:  # running from a source tree without install
        return "0+unknown"


def write_run(path: str | Path, result: SimulationResult, crankshaft_name: str, engine_name: str,
              extra_attrs: dict | None = None) -> Path:
    """Write a simulation to ``path`` atomically; returns the path."""
    path = output_file(path)
    with written_whole(path) as partial:
        with h5py.File(partial, "w") as f:
            f.attrs["schema"] = RUN_SCHEMA
            f.attrs["schema_version"] = RUN_SCHEMA_VERSION
            f.attrs["crankcrack_version"] = package_version()
            f.attrs["crankshaft"] = crankshaft_name
            f.attrs["engine"] = engine_name
            f.attrs["complete"] = False
            for key, value in {**result.parameters(), **(extra_attrs or {})}.items():
                f.attrs[key] = value
            f.attrs["steady_state"] = result.steady
            t = f.create_dataset("time_s", data=result.time_s)
            t.attrs["units"] = "s"
            sig = f.create_group("signals")
            for c in CHANNELS:
                d = sig.create_dataset(c, data=result.signals[c], compression="gzip", shuffle=True)
                d.attrs["units"] = CHANNEL_UNITS[c]
                d.attrs["frame"] = "fixed" if c.endswith("_fixed") else "rotating"
            spec = f.create_group("spectra")
            k = np.arange(next(iter(result.half_orders.values())).size)
            axis = spec.create_dataset("half_order", data=k)
            axis.attrs["description"] = "k: line at k·(rpm/120) Hz"
            axis.make_scale("half_order")
            freq = spec.create_dataset("frequency_hz", data=k * result.half_order_hz)
            freq.attrs["units"] = "Hz"
            for c in CHANNELS:
                d = spec.create_dataset(c, data=result.half_orders[c])
                d.attrs["units"] = CHANNEL_UNITS[c]
                d.attrs["crack_index"] = result.crack_index[c]
                d.attrs["steady_state_error"] = result.steady_state_error[c]
                d.dims[0].attach_scale(axis)
            f.create_dataset("switch_times_s", data=result.switch_times_s).attrs["units"] = "s"
            f.attrs["complete"] = True
    return path


def read_run(path: str | Path) -> h5py.File:
    """Open a run file for reading after checking that it is a complete crankcrack run."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable HDF5 file ({exc})") from None
    if f.attrs.get("schema") != RUN_SCHEMA:
        f.close()
        raise InputError(f"{path}: not a crankcrack run file (schema attribute missing or foreign)")
    if f.attrs.get("schema_version") != RUN_SCHEMA_VERSION or not f.attrs.get("complete", False):
        f.close()
        raise InputError(f"{path}: incomplete run file or unsupported schema version")
    return f
