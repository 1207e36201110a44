"""What a physics baseline buys the detector (issue 7 study): the classical residual-energy detector.

`crankcrack healthy-table` tabulates a protocol's nominal healthy engine over speed and load
(simulate/healthy_table.py); `crankcrack train --healthy-table` feeds the classifier each
sample's lines relative to it (docs/classifier.md, "A physics baseline as input"). This script is the
detector the table allows without any learning: the residual energy
T = Σ (A − A_table)² / σ² over every line carried (σ² the sample's noise variance per line, as
the generator drew it), thresholded at 1% false alarms on the file's healthy engines, with the
table read at the true or the reported speed and at the true or the fitted pressure. On a
nominal engine (the no-nuisance protocol) it shows what the tachometer's ±0.5% costs a detector
that does not fit the speed; on the union protocol, how far the engine-to-engine nuisances move
a healthy engine from the nominal one against the noise.

    crankcrack healthy-table data/configs/realistic_union.toml --out runs/healthy_union.npz --workers 2
    OMP_NUM_THREADS=1 python benchmarks/healthy_baseline_study.py runs/healthy_union.npz TEST.h5 [TEST2.h5 ...]
"""

import argparse
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import h5py
import numpy as np

from learn.data import read_table
from simulate.healthy_table import load_table

BANDS = (0.02, 0.05, 0.08, 0.10, 0.15, 0.20)


def energy_detector(table_path, paths):
    table = load_table(table_path)
    for path in paths:
        t = read_table(path)
        with h5py.File(path, "r") as f:
            amplitude = f["spectra"][:][t.index].astype(np.float64)
            rpm_reported, rpm_true = f["params/rpm_measured"][:][t.index], f["params/rpm"][:][t.index]
            pressure = f["params/peak_pressure_mpa"][:][t.index]
            variance = (f["params/noise_line_rms"][:][t.index] ** 2 / 2)[:, :, None]
        x = np.log10(np.maximum(amplitude, 1e-300)).astype(np.float32)
        print(f"{Path(path).name}: POD at 1% false alarms on its {int((~t.cracked).sum())} healthy engines, "
              f"a/h bands {' / '.join(f'{lo:g}–{hi:g}' for lo, hi in zip(BANDS[:-1], BANDS[1:]))}")
        for label, rpm, p in (("true speed, true pressure", rpm_true, pressure),
                              ("true speed, fitted pressure", rpm_true, None),
                              ("reported speed, fitted pressure", rpm_reported, None)):
            healthy, used = table.lines(rpm, p, log_x=x)
            if p is None:
                label += f" (|fitted − true| median {np.median(np.abs(used - pressure)):.2f} MPa)"
            T = np.nansum((amplitude - 10.0 ** healthy.astype(np.float64)) ** 2 / variance, axis=(1, 2))
            thr = np.quantile(T[~t.cracked], 0.99)
            pod = [float((T[m] > thr).mean()) for m in
                   (t.cracked & (t.depth >= lo) & (t.depth < hi) for lo, hi in zip(BANDS[:-1], BANDS[1:]))]
            print(f"  {label:58s} {' / '.join(f'{v:.2f}' for v in pod)}   (healthy T median {np.median(T[~t.cracked]):.0f})")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("table", help="a `crankcrack healthy-table` file of the tests' protocol")
    p.add_argument("tests", nargs="+", help="dataset files (with params/noise_line_rms)")
    a = p.parse_args()
    energy_detector(a.table, a.tests)


if __name__ == "__main__":
    main()
