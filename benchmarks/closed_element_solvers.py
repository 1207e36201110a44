"""The crack element's two closed forms (crack option closed_element) through both solvers:
issue 5's fast-vs-reference case and physics.md T7.4's step halving (docs/datasets.md, "Datasets").

For each form, the paper crankshaft at 1,500 rpm, 40 harmonics:
- element 16, a/h = 0.4, the default crack model: R_c per channel from the reference solver at
  10 / 5 / 2.5 / 1.25 µs (8 cycles, 6 discarded) and from the fast solver;
- element 16, a/h = 0.2: issue 5's test case — the median line error (lines above 1e-3 of the
  channel's largest) of the fast solver and of the reference at its default step, both against
  the reference at half its default step.

    OMP_NUM_THREADS=1 python benchmarks/closed_element_solvers.py      # ~2 min
"""

import argparse
from dataclasses import replace
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.assembly import Crack
from simulate.crack import CrackModelOptions
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, run_simulation

ROOT = Path(__file__).resolve().parents[1]
STEPS = (1e-5, 5e-6, 2.5e-6, 1.25e-6)


def main():
    files = (load_crankshaft(ROOT / "data" / "crankshafts" / "paper_4cyl.toml"),
             load_engine(ROOT / "data" / "engines" / "paper_engine.toml"))
    point = OperatingPoint(1500.0)
    for form in ("paper", "intact"):
        options = replace(CrackModelOptions(), closed_element=form)
        crack = Crack(16, 0.4, options)
        runs = {dt: run_simulation(*files, point, crack, SolverSettings(cycles=8, discard_cycles=6, max_time_step_s=dt))
                for dt in STEPS}
        fast = run_fast(*files, point, crack)
        print(f"{form} form, element 16, a/h 0.4: R_c at {' / '.join(f'{dt * 1e6:g}' for dt in STEPS)} µs | fast")
        for ch in ("torsion", "axial", "bending_y", "bending_z"):
            print(f"  {ch:10s} {' / '.join(f'{runs[dt].crack_index[ch]:.4f}' for dt in STEPS)} | {fast.crack_index[ch]:.4f}")
        crack = Crack(16, 0.2, options)
        fast = run_fast(*files, point, crack)
        ref = run_simulation(*files, point, crack, SolverSettings(cycles=10, discard_cycles=6))
        half = run_simulation(*files, point, crack, SolverSettings(cycles=10, discard_cycles=6, max_time_step_s=2.5e-6))
        print(f"{form} form, element 16, a/h 0.2: median line error against the half-step reference, fast | reference")
        for ch in half.half_orders:
            truth = half.half_orders[ch][1:]
            big = truth > 1e-3 * truth.max()

            def median_error(r):
                return float(np.median(np.abs(r.half_orders[ch][1:][big] / truth[big] - 1)))

            print(f"  {ch:16s} {median_error(fast):.2e} | {median_error(ref):.2e}")


if __name__ == "__main__":
    # no options: --help prints the docstring instead of starting the study
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
