"""The hysteresis band and the cost of chatter (fast solver, issue 5).

Web 7 chatters under the paper's rotation indicator. For ε_g = 1e-6 (physics.md §5.4) … 1e-3 of
max|g|, prints CPU seconds, switches per cycle and each channel's R_c change against ε = 1e-6.

    OMP_NUM_THREADS=1 python benchmarks/hysteresis_study.py [--crack 7:0.2] [--rpm 1500]
"""

import argparse
import time
from pathlib import Path

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings

DATA = Path(__file__).resolve().parents[1] / "data"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--crack", default="7:0.2", metavar="ELEMENT:DEPTH")
    parser.add_argument("--rpm", type=float, default=1500.0)
    args = parser.parse_args()
    element, depth = args.crack.split(":")
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    point, crack = OperatingPoint(args.rpm, harmonics=None), Crack(int(element), float(depth))
    run_fast(crank, engine, OperatingPoint(3000.0), None)  # compile once
    base = None
    for eps in (1e-6, 1e-5, 1e-4, 1e-3):
        t = time.process_time()
        r = run_fast(crank, engine, point, crack, SolverSettings(hysteresis_relative=eps))
        cpu = time.process_time() - t
        base = base or r
        change = "  ".join(f"{ch} {r.crack_index[ch] / base.crack_index[ch] - 1:+.3f}" for ch in r.crack_index)
        print(f"eps {eps:g}: {cpu:.2f} s, {r.switch_times_s.size / r.cycles_simulated:.0f} switches/cycle, "
              f"steady {r.steady}; R_c change {change}")


if __name__ == "__main__":
    main()
