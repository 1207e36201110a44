"""Cost of the reference breathing-crack solver on the paper crankshaft (issue: reference solver).

Measures, in one run: µs per time step per degree of freedom of the compiled HHT-α loop and of the
pure-Python/LAPACK loop it is tested against (the baseline), their ratio, and seconds per
simulation at the default step (5 µs) and length (16 cycles at 1500 rpm: 256,000 steps, 456 dof).
Target ≤ 0.1 µs/step/DOF. Single-threaded BLAS, as on a laptop core.

    python benchmarks/bench_transient.py
"""

import argparse
import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import simulate  # noqa: E402, F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np  # noqa: E402

from simulate.assembly import Crack  # noqa: E402
from simulate.crankshaft import load_crankshaft  # noqa: E402
from simulate.engine import load_engine  # noqa: E402
from simulate.loads import OperatingPoint  # noqa: E402
from simulate.simulation import SolverSettings, prepare, run_simulation, time_grid  # noqa: E402
from simulate.transient import breathing_transient  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data"


def main():
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    point, settings = OperatingPoint(1500.0), SolverSettings()
    run = prepare(crank, engine, point, Crack(16, 0.2), settings)
    dt, per_cycle = time_grid(point, settings)
    n_dof = run.model.n_dof
    out = np.array(list(run.output_dofs.values()))

    def timed(compiled, steps):
        t0 = time.perf_counter()
        r = breathing_transient(run.system, run.load, run.u0, np.zeros_like(run.u0), dt, steps,
                                run.switch, outputs=out, compiled=compiled)
        return time.perf_counter() - t0, r

    timed(True, 100)  # compile / load the numba cache outside the timing
    steps = per_cycle  # one engine cycle: the switches of a cycle included
    t_fast, _ = timed(True, steps)
    t_ref, _ = timed(False, steps // 4)
    us_fast = t_fast / steps / n_dof * 1e6
    us_ref = t_ref / (steps // 4) / n_dof * 1e6
    print(f"paper crankshaft, crack 16:0.2, 1500 rpm, {n_dof} dof, dt = {dt * 1e6:.2f} µs")
    print(f"compiled HHT-α loop : {us_fast:.4f} µs/step/DOF ({t_fast / steps * 1e6:.1f} µs/step)")
    print(f"python reference    : {us_ref:.4f} µs/step/DOF ({t_ref / (steps // 4) * 1e6:.1f} µs/step)")
    print(f"ratio reference/compiled: {us_ref / us_fast:.1f}×   target ≤ 0.1 µs/step/DOF: "
          f"{'PASS' if us_fast <= 0.1 else 'FAIL'}")
    t0 = time.perf_counter()
    result = run_simulation(crank, engine, point, Crack(16, 0.2), settings)
    total = time.perf_counter() - t0
    n_steps = settings.cycles * per_cycle
    print(f"one default simulation ({settings.cycles} cycles, {n_steps} steps, "
          f"{result.switch_times_s.size} switches): {total:.2f} s "
          f"(whole pipeline: assembly, damping, steady-state ε_g, integration, spectra)")


if __name__ == "__main__":
    # no options: --help prints the docstring instead of starting the study
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
