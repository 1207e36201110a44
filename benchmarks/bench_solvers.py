"""Reference vs fast solver: CPU seconds per simulation on the same cases, their ratio, where the
fast solver's time goes, and batch throughput on 2 cores for a dataset-like protocol (issue 5).
The fast solver is timed alone (its set-up paid by each case) and on a set-up shared by the cases
of one crankshaft and crack (a batch on one engine: speed sweeps, the agreement grid).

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
from simulate.fast import FastModelCache, FastSettings, run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, run_simulation

DATA = Path(__file__).resolve().parents[1] / "data"
PIN_SIDE_WEBS = (5, 7, 14, 16, 23, 25, 32, 34)


def cpu(fn, *args, **kwargs):
    t = time.process_time()
    out = fn(*args, **kwargs)
    return out, time.process_time() - t


def geomean(x):
    return float(np.exp(np.mean(np.log(x))))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--batch", type=int, default=40, help="cases in the throughput run")
    args = parser.parse_args()
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    run_fast(crank, engine, OperatingPoint(1500.0), Crack(16, 0.2))  # compile the kernels once
    # "alone": every set-up (assembly, eigensolution, reduction) paid by the case itself, as in a
    # dataset whose every sample is its own engine; "shared": the case run on its crankshaft and
    # crack's prepared set-up (FastModelCache), as in a batch on one engine — the set-up's own
    # cost is printed beside it, once per crankshaft and crack.
    print("case                                   reference s   fast s alone  ratio   fast s shared  ratio  "
          "set-up s   cycles")
    alone, shared, setups, caches = [], [], {}, {}
    for rpm, harm, crack in ((600.0, 40, Crack(16, 0.2)), (1500.0, 40, Crack(16, 0.2)),
                             (3000.0, 40, Crack(16, 0.2)), (1500.0, None, Crack(16, 0.2)),
                             (1500.0, 40, Crack(5, 0.2)), (1500.0, 40, None)):
        point = OperatingPoint(rpm, harmonics=harm)
        _, t_ref = cpu(run_simulation, crank, engine, point, crack, SolverSettings())
        fast, t_alone = cpu(run_fast, crank, engine, point, crack)
        if crack not in caches:  # the set-up, once per crankshaft and crack
            caches[crack] = FastModelCache()
            _, setups[crack] = cpu(caches[crack].get, crank, engine, crack, SolverSettings().damping,
                                   FastSettings().cutoff_hz)
        _, t_shared = cpu(run_fast, crank, engine, point, crack, cache=caches[crack])
        alone.append(t_ref / t_alone)
        shared.append(t_ref / t_shared)
        label = f"{rpm:5.0f} rpm {'all' if harm is None else harm:>3} harm " + (
            f"crack {crack.element}:{crack.depth_ratio:g}" if crack else "no crack")
        print(f"{label:38s} {t_ref:10.2f} {t_alone:12.3f} {t_ref / t_alone:6.0f}x {t_shared:13.4f} "
              f"{t_ref / t_shared:6.0f}x {setups[crack]:8.3f} {fast.cycles_simulated:8d}")
    print(f"geometric-mean speed-up: alone {geomean(alone):.0f}x, set-up shared {geomean(shared):.0f}x")

    # A speed sweep on one crankshaft and crack (a run-up's operating points), every set-up paid:
    # the same nine simulations by both solvers, totals and their ratio per simulation.
    crack = Crack(16, 0.2)
    points = [OperatingPoint(rpm, harmonics=40) for rpm in np.arange(600.0, 3001.0, 300.0)]
    t_ref = sum(cpu(run_simulation, crank, engine, p, crack, SolverSettings())[1] for p in points)
    cache = FastModelCache()
    t_fast = sum(cpu(run_fast, crank, engine, p, crack, cache=cache)[1] for p in points)
    print(f"speed sweep 600-3000 rpm, {len(points)} simulations, crack 16:0.2, 40 harmonics: reference "
          f"{t_ref / len(points):.2f} s, fast {t_fast / len(points):.4f} s per simulation (set-up included, "
          f"{cache.misses} computed), ratio {t_ref / t_fast:.0f}x")

    # Where the fast solver's time goes (one 1500 rpm case, all harmonics).
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    run_fast(crank, engine, OperatingPoint(1500.0, harmonics=None), Crack(16, 0.2))
    prof.disable()
    stats = pstats.Stats(prof)
    total = sum(v[3] for k, v in stats.stats.items() if k[2] == "run_fast")
    parts = {"prepare_fast_model": "set-up, of which:", "assemble_states": "  assembly, damping",
             "closed_modes": "  closed-state eigensolution", "reduce_model": "  reduction (corrections, Ritz)",
             "state_eigen": "  both states' eigendecompositions", "engine_load": "load",
             "state_space": "particular solutions", "advance_cycle": "cycles (compiled)",
             "_finish_lines": "line integrals"}
    print(f"fast solver, one simulation {total:.3f} s:")
    cumulative = {fn: sum(v[3] for k, v in stats.stats.items() if k[2] == fn) for fn in parts}
    cumulative["assemble_states"] -= cumulative["closed_modes"]  # the Rayleigh fit's eigensolution runs inside
    for fn, what in parts.items():
        print(f"    {what:36s} {cumulative[fn]:.3f} s")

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
