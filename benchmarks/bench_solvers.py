"""Reference vs fast solver: CPU seconds per simulation on the same cases, their ratio, where the
fast solver's time goes, and batch throughput on 2 cores for a dataset-like protocol (issue 5).

    OMP_NUM_THREADS=1 python benchmarks/bench_solvers.py [--batch N]

Both solvers produce the same outputs (the six channels' half-order spectra to the 240th line and
crack indices); the reference runs its default 16 cycles at 5 µs, the fast solver until steady.
"""

import argparse
import os
import time
from pathlib import Path

import numpy as np

from simulate.assembly import Crack
from simulate.batch import Case, simulate_batch
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, run_simulation

DATA = Path(__file__).resolve().parents[1] / "data"
PIN_SIDE_WEBS = (5, 7, 14, 16, 23, 25, 32, 34)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--batch", type=int, default=40, help="cases in the throughput run")
    args = parser.parse_args()
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    run_fast(crank, engine, OperatingPoint(1500.0), Crack(16, 0.2))  # compile the kernels once
    print("case                                   reference s   fast s   ratio   fast cycles")
    ratios = []
    for rpm, harm, crack in ((600.0, 40, Crack(16, 0.2)), (1500.0, 40, Crack(16, 0.2)),
                             (3000.0, 40, Crack(16, 0.2)), (1500.0, None, Crack(16, 0.2)),
                             (1500.0, 40, Crack(5, 0.2)), (1500.0, 40, None)):
        point = OperatingPoint(rpm, harmonics=harm)
        t = time.process_time()
        run_simulation(crank, engine, point, crack, SolverSettings())
        t_ref = time.process_time() - t
        t = time.process_time()
        fast = run_fast(crank, engine, point, crack)
        t_fast = time.process_time() - t
        ratios.append(t_ref / t_fast)
        label = f"{rpm:5.0f} rpm {'all' if harm is None else harm:>3} harm " + (
            f"crack {crack.element}:{crack.depth_ratio:g}" if crack else "no crack")
        print(f"{label:38s} {t_ref:10.2f} {t_fast:8.3f} {t_ref / t_fast:7.0f}x {fast.cycles_simulated:8d}")
    print(f"geometric-mean speed-up {np.exp(np.mean(np.log(ratios))):.0f}x")

    # Where the fast solver's time goes (one 1500 rpm case, all harmonics).
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    run_fast(crank, engine, OperatingPoint(1500.0, harmonics=None), Crack(16, 0.2))
    prof.disable()
    stats = pstats.Stats(prof)
    total = sum(v[3] for k, v in stats.stats.items() if k[2] == "run_fast")
    parts = {"assemble_run": "assembly, load, damping", "closed_modes": "closed-state eigensolution",
             "reduce_model": "reduction (corrections, Ritz)", "state_space": "state-space eigen + harmonics",
             "advance_cycle": "cycles (compiled)", "_finish_lines": "line integrals"}
    print(f"fast solver, one simulation {total:.3f} s:")
    for fn, what in parts.items():
        t = sum(v[3] for k, v in stats.stats.items() if k[2] == fn)
        print(f"    {what:34s} {t:.3f} s")

    # Throughput: a dataset-like protocol on 2 worker processes.
    rng = np.random.default_rng(0)

    def protocol():
        for _ in range(args.batch):
            healthy = rng.random() < 0.3
            crack = None if healthy else Crack(int(rng.choice(PIN_SIDE_WEBS)), float(rng.uniform(0.02, 0.5)))
            yield Case(crank, engine, OperatingPoint(float(rng.uniform(600, 3000)), harmonics=None), crack)

    workers = min(2, os.cpu_count() or 1)
    t = time.perf_counter()
    results = list(simulate_batch(protocol(), workers=workers, chunk_size=4))
    wall = time.perf_counter() - t
    print(f"batch: {len(results)} simulations on {workers} processes in {wall:.1f} s = "
          f"{3600 * len(results) / wall:,.0f} simulations/hour; steady {sum(r.steady for r in results)}/"
          f"{len(results)}; mean cycles {np.mean([r.cycles for r in results]):.1f}, "
          f"mean switches/simulation {np.mean([r.switches for r in results]):.0f}")


if __name__ == "__main__":
    main()
