"""Where the reference converges, and where the fast solver sits (issue 5's yardstick, examined).

Runs the reference solver at 5, 2.5, 1.25 and 0.625 µs (10 cycles, 6 discarded) and the fast
solver at its default and a 2.5 µs switch grid, for one crack, and prints each channel's R_c and
switches per cycle, and the median / max line error of every run against the finest reference.

    OMP_NUM_THREADS=1 python benchmarks/reference_convergence.py --crack 16:0.4 [--rpm 1500]
    OMP_NUM_THREADS=1 python benchmarks/reference_convergence.py --crack 7:0.2
    OMP_NUM_THREADS=1 python benchmarks/reference_convergence.py --crack 5:0.4 --rpm 600 --steps-us 2.5,1.25,0.625,0.3125
(≈ 4 minutes each on one core; the last ≈ 5.) ``--steps-us``: the reference's steps, finest last.

``--richardson``: the yardstick is the first-order Richardson extrapolation 2·L(h) − L(2h) of the two
finest references' line amplitudes L (the steps must halve), and the observed order of
convergence log₂(|L(4h) − L(2h)| / |L(2h) − L(h)|) of the three finest is printed per channel
(median over the lines), so the assumption behind it can be checked:

    OMP_NUM_THREADS=1 python benchmarks/reference_convergence.py --crack 5:0.4 --rpm 600 --steps-us 1.25,0.625,0.3125 --richardson
"""

import argparse
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import FastSettings, run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, run_simulation
from simulate.spectra import CHANNELS

DATA = Path(__file__).resolve().parents[1] / "data"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--crack", default="16:0.4", metavar="ELEMENT:DEPTH")
    parser.add_argument("--rpm", type=float, default=1500.0)
    parser.add_argument("--steps-us", default="5,2.5,1.25,0.625", metavar="DT,DT,...",
                        help="reference time steps in µs, finest last (the yardstick)")
    parser.add_argument("--richardson", action="store_true",
                        help="yardstick: 2·L(h) − L(2h) of the two finest steps (they must halve)")
    args = parser.parse_args()
    steps = [float(v) * 1e-6 for v in args.steps_us.split(",")]
    if args.richardson and (len(steps) < 3 or not all(
            abs(a - 2 * b) <= 1e-9 * a for a, b in zip(steps[-3:-1], steps[-2:]))):
        parser.error("--richardson needs at least three steps, each half the one before (e.g. 1.25,0.625,0.3125)")
    element, depth = args.crack.split(":")
    crack = Crack(int(element), float(depth))
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    point = OperatingPoint(args.rpm)
    runs = {}
    for dt in steps:
        runs[f"reference {dt * 1e6:g} µs"] = run_simulation(
            crank, engine, point, crack, SolverSettings(max_time_step_s=dt, cycles=10, discard_cycles=6))
    runs["fast"] = run_fast(crank, engine, point, crack)
    runs["fast, 2.5 µs grid"] = run_fast(crank, engine, point, crack, None, FastSettings(check_step_s=2.5e-6))
    finest = runs[f"reference {steps[-1] * 1e6:g} µs"]
    print(f"crack {args.crack}, {args.rpm:g} rpm, 40 harmonics")
    for name, r in runs.items():
        cycles = r.cycles_simulated or r.settings.cycles
        print(f"{name:20s} switches/cycle {r.switch_times_s.size / cycles:8.0f}")
    for ch in CHANNELS:
        print(f"R_c {ch:16s} " + "  ".join(f"{name}: {r.crack_index[ch]:.4e}" for name, r in runs.items()))
    yardstick = {ch: finest.half_orders[ch] for ch in CHANNELS}
    label = "finest"
    if args.richardson:
        fine, mid, coarse = (runs[f"reference {dt * 1e6:g} µs"].half_orders for dt in steps[:-4:-1])
        yardstick = {ch: 2 * fine[ch] - mid[ch] for ch in CHANNELS}
        label = "Richardson"
        for ch in CHANNELS:
            t = fine[ch][1:]
            big = t > 1e-3 * t.max()
            ratio = np.abs(coarse[ch][1:][big] - mid[ch][1:][big]) / np.maximum(
                np.abs(mid[ch][1:][big] - fine[ch][1:][big]), 1e-300)
            print(f"observed order {ch:16s} median {np.median(np.log2(ratio)):.2f} "
                  f"(quartiles {np.percentile(np.log2(ratio), 25):.2f} / {np.percentile(np.log2(ratio), 75):.2f})")
    for ch in CHANNELS:
        t = yardstick[ch][1:]
        big = t > 1e-3 * t.max()
        cells = []
        for name, r in runs.items():
            err = np.abs(r.half_orders[ch][1:][big] / t[big] - 1)
            cells.append(f"{name}: {np.median(err):.1e}/{err.max():.1e}")
        print(f"lines vs {label} {ch:16s} (median/max) " + "  ".join(cells))


if __name__ == "__main__":
    main()
