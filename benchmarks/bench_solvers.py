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

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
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


def lapack_floor(crank, engine, crack, repeats: int = 5) -> dict:
    """CPU seconds of the dense eigensolutions in one fast set-up (the closed modes of the full
    model up to the cutoff; both states' 2r-state eig and inverse), each the median of repeats."""
    import math

    import scipy.linalg as sla

    model = FastModelCache().get(crank, engine, crack, SolverSettings().damping, FastSettings().cutoff_hz)
    k, m = model.states.stiffness[0].toarray(), model.states.mass.toarray()
    red = model.setup.reduced
    r = red.basis.shape[1]
    cutoff = (2 * math.pi * FastSettings().cutoff_hz) ** 2
    blocks = [np.block([[np.zeros((r, r)), np.eye(r)], [-red.stiffness[s], -red.damping[s]]]) for s in (0, 1)]

    def median_cpu(fn):
        return float(np.median([cpu(fn)[1] for _ in range(repeats)]))

    modes = median_cpu(lambda: sla.eigh(k, m, subset_by_value=(-np.inf, cutoff)))
    state = median_cpu(lambda: [np.linalg.inv(sla.eig(a)[1]) for a in blocks])
    return {"n_dof": k.shape[0], "states": 2 * r, "modes": modes, "state": state, "total": modes + state}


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
    # "no probe": alone again with the switch-pair probe off (FastSettings.pair_band_relative = 0,
    # the solver before 2026-12-24, which misses switch pairs on a chattering web): what the probe
    # costs. (Finding those switches with a 2.5 µs grid instead cost 52x -> 42x in this table.)
    print("case                                   reference s   fast s alone  ratio   fast s shared  ratio  "
          "set-up s   cycles  alone, no probe  ratio")
    alone, shared, unprobed, setups, caches, floor_cases = [], [], [], {}, {}, []
    for rpm, harm, crack in ((600.0, 40, Crack(16, 0.2)), (1500.0, 40, Crack(16, 0.2)),
                             (3000.0, 40, Crack(16, 0.2)), (1500.0, None, Crack(16, 0.2)),
                             (1500.0, 40, Crack(5, 0.2)), (1500.0, 40, None)):
        point = OperatingPoint(rpm, harmonics=harm)
        _, t_ref = cpu(run_simulation, crank, engine, point, crack, SolverSettings())
        fast, t_alone = cpu(run_fast, crank, engine, point, crack)
        _, t_unprobed = cpu(run_fast, crank, engine, point, crack, fast=FastSettings(pair_band_relative=0.0))
        unprobed.append(t_ref / t_unprobed)
        if crack not in caches:  # the set-up, once per crankshaft and crack
            caches[crack] = FastModelCache()
            _, setups[crack] = cpu(caches[crack].get, crank, engine, crack, SolverSettings().damping,
                                   FastSettings().cutoff_hz)
        _, t_shared = cpu(run_fast, crank, engine, point, crack, cache=caches[crack])
        alone.append(t_ref / t_alone)
        if harm == 40 and crack == Crack(16, 0.2):
            floor_cases.append((rpm, t_ref, t_shared))
        shared.append(t_ref / t_shared)
        label = f"{rpm:5.0f} rpm {'all' if harm is None else harm:>3} harm " + (
            f"crack {crack.element}:{crack.depth_ratio:g}" if crack else "no crack")
        print(f"{label:38s} {t_ref:10.2f} {t_alone:12.3f} {t_ref / t_alone:6.0f}x {t_shared:13.4f} "
              f"{t_ref / t_shared:6.0f}x {setups[crack]:8.3f} {fast.cycles_simulated:8d} {t_unprobed:15.3f} "
              f"{t_ref / t_unprobed:6.0f}x")
    print(f"geometric-mean speed-up: alone {geomean(alone):.0f}x, set-up shared {geomean(shared):.0f}x, "
          f"alone without the pair probe {geomean(unprobed):.0f}x")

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

    # What bounds a simulation that pays its own set-up: the dense eigensolutions an exact
    # per-engine set-up cannot skip — the closed state's generalized eigenproblem of the full model
    # (modes up to the cutoff) and both crack states' 2r-state eigendecompositions with V⁻¹ —
    # timed alone on this model, plus the per-operating-point work of the shared column.
    floor = lapack_floor(crank, engine, Crack(16, 0.2))
    print(f"dense eigensolutions of one set-up, timed alone: {floor['total']:.3f} s (full model "
          f"{floor['n_dof']} dof, modes to the cutoff: {floor['modes']:.3f} s; two {floor['states']}-state "
          f"eigendecompositions and inverses: {floor['state']:.3f} s)")
    for (rpm, t_ref_case, t_point) in floor_cases:
        print(f"    {rpm:5.0f} rpm, 40 harm, crack 16:0.2: an isolated simulation needs at least "
              f"{floor['total'] + t_point:.3f} s (the eigensolutions + {t_point:.4f} s of per-operating-point "
              f"work): at most {t_ref_case / (floor['total'] + t_point):.0f}x, with assembly and reduction free")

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
