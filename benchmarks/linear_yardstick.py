"""How good is issue 5's yardstick? On the uncracked engine the exact answer is known.

Without a crack the system is linear: its periodic steady state is the frequency-domain solution
of the full model (:func:`simulate.harmonic.linear_steady_state`, physics.md T5.3). Against it, per
rotating channel, this prints the worst and median relative error over the half-order lines above
1e-3 of the channel's largest of the fast solver and of the reference at its default step and at
half of it (the truth of ``benchmarks/fast_vs_reference.py``), all harmonics excited.

    OMP_NUM_THREADS=1 python benchmarks/linear_yardstick.py [--rpm 1500 3000]   (≈ 1 min)
"""

import argparse
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import run_fast
from simulate.harmonic import linear_steady_state
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, assemble_run, run_simulation
from simulate.spectra import ROTATING_CHANNELS

DATA = Path(__file__).resolve().parents[1] / "data"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rpm", type=float, nargs="+", default=[1500.0, 3000.0])
    args = parser.parse_args()
    files = (load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml"),
             load_engine(DATA / "engines" / "paper_engine.toml"))
    for rpm in args.rpm:
        point = OperatingPoint(rpm, harmonics=None)
        run = assemble_run(*files, point, None)
        sel = np.array([run.output_dofs[c] for c in ROTATING_CHANNELS])
        exact = linear_steady_state(run.mass, run.stiffness[0], run.damping[0], run.load, run.rigid,
                                    select=sel).acceleration_amplitudes()  # (harmonics, channels)
        runs = {"fast": run_fast(*files, point, None)}
        for dt in (5e-6, 2.5e-6):
            runs[f"reference {dt * 1e6:g} µs"] = run_simulation(*files, point, None, SolverSettings(max_time_step_s=dt))
        print(f"{rpm:g} rpm, all harmonics, no crack: error against the frequency-domain steady state (worst / median)")
        for i, ch in enumerate(ROTATING_CHANNELS):
            n = min(exact.shape[0], runs["fast"].half_orders[ch].size - 1)
            e = exact[:n, i]
            big = e > 1e-3 * e.max()
            cells = []
            for name, r in runs.items():
                err = np.abs(r.half_orders[ch][1: n + 1][big] / e[big] - 1)
                cells.append(f"{name} {err.max():.1e} / {np.median(err):.1e}")
            print(f"  {ch:10s} " + "   ".join(cells))


if __name__ == "__main__":
    main()
