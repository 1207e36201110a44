"""The fast solver on the webs whose crack chatters: time, switches, how reproducible the lines are,
and what the mode cutoff does (issue 5's "what bounds it").

For each case: best-of-3 CPU seconds, switches, cycles; the change of every line (median and worst
over the lines above 1e-3 of each channel's largest) when the hysteresis ε moves by 1e-12 of itself
(a rounding-level perturbation: is the switching chaotic?); and with ``--cutoff``, the lines at
12 and 20 kHz against a 40 kHz reduction. ``--save FILE`` / ``--compare FILE`` store the lines and
compare another checkout's (run it with ``PYTHONPATH=<other checkout>`` to compare two solvers).

    OMP_NUM_THREADS=1 python benchmarks/fast_chatter_study.py [--cutoff] [--save A.npz | --compare A.npz]   (≈ 2 min)
"""

import argparse
import time
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import FastSettings, run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings

DATA = Path(__file__).resolve().parents[1] / "data"
# (rpm, harmonics, crack, hysteresis): the chattering webs at physics.md's ε and at the datasets'.
CASES = ((600.0, 40, Crack(16, 0.2), 1e-6), (3000.0, 40, Crack(16, 0.2), 1e-6), (1500.0, 40, Crack(5, 0.2), 1e-6),
         (1500.0, 40, Crack(34, 0.4), 1e-6), (1500.0, None, Crack(7, 0.4), 1e-6),
         (2200.0, None, Crack(25, 0.3), 1e-3), (900.0, None, Crack(14, 0.1), 1e-3))


def line_change(a: dict, b: dict) -> tuple[float, float]:
    """Largest over channels of the median and of the worst relative change of the lines."""
    med, worst = 0.0, 0.0
    for ch, x in a.items():
        big = x > 1e-3 * x.max()
        d = np.abs(b[ch][big] - x[big]) / x[big]
        med, worst = max(med, float(np.median(d))), max(worst, float(d.max()))
    return med, worst


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--cutoff", action="store_true", help="also the 12/20 kHz reductions against 40 kHz")
    parser.add_argument("--save", metavar="FILE.npz")
    parser.add_argument("--compare", metavar="FILE.npz")
    args = parser.parse_args()
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    run_fast(crank, engine, OperatingPoint(1500.0), Crack(16, 0.2))  # compile the kernels once
    other = dict(np.load(args.compare)) if args.compare else None
    saved = {}
    for rpm, harm, crack, eps in CASES:
        point = OperatingPoint(rpm, harmonics=harm)
        best, res = np.inf, None
        for _ in range(1 if crack.element == 7 else 3):  # web 7: ≈ 6 s a run
            t = time.process_time()
            res = run_fast(crank, engine, point, crack, SolverSettings(hysteresis_relative=eps))
            best = min(best, time.process_time() - t)
        nudged = run_fast(crank, engine, point, crack, SolverSettings(hysteresis_relative=eps * (1 + 1e-12)))
        label = f"{rpm:5.0f} rpm {'all' if harm is None else harm:>3} h, crack {crack.element}:{crack.depth_ratio:g}, ε {eps:g}"
        med, worst = line_change(res.half_orders, nudged.half_orders)
        text = (f"{label:38s} {best:7.3f} s  switches {res.switch_times_s.size:7d}  cycles "
                f"{res.cycles_simulated:2d}  lines under ε·(1+1e-12): median {med:.1e} worst {worst:.1e}")
        key = f"{rpm:g}_{harm}_{crack.element}_{crack.depth_ratio:g}_{eps:g}"
        for ch, x in res.half_orders.items():
            saved[f"{key}/{ch}"] = x
        if other is not None:
            theirs = {ch: other[f"{key}/{ch}"] for ch in res.half_orders}
            text += "  vs --compare: median %.1e worst %.1e" % line_change(theirs, res.half_orders)
        print(text, flush=True)
        if args.cutoff and crack.element != 7:
            runs = {hz: run_fast(crank, engine, point, crack, SolverSettings(hysteresis_relative=eps),
                                 FastSettings(cutoff_hz=hz)) for hz in (40000.0, 20000.0, 12000.0)}
            for hz in (20000.0, 12000.0):
                med, worst = line_change(runs[40000.0].half_orders, runs[hz].half_orders)
                rc = max(abs(runs[hz].crack_index[c] / runs[40000.0].crack_index[c] - 1) for c in res.crack_index)
                print(f"    cutoff {hz / 1e3:g} kHz vs 40 kHz: {runs[hz].reduced_size} vectors, lines median "
                      f"{med:.1e} worst {worst:.1e}, R_c ≤ {rc:.1e}")
    if args.save:
        np.savez(args.save, **saved)


if __name__ == "__main__":
    main()
