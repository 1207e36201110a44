"""What the fast solver's steady-state tolerance costs and changes (the protocols' 1e-3, physics.md §7).

For the cracked samples among the first N of a protocol, runs the fast solver at a tight
tolerance (1e-9, the reference answer) and at 1e-3 and 1e-4, and prints the mean cycles, CPU per
simulation, and the worst channel's median relative line error (lines above 1e-3 of the channel's
largest) against the tight run.

    OMP_NUM_THREADS=1 python benchmarks/steady_tolerance_study.py [--config data/configs/realistic.toml] [--samples 60]
"""

import argparse
import time
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from threadpoolctl import threadpool_limits

from simulate.fast import FastSettings, run_fast
from simulate.protocol import draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[1]
TOLERANCES = (1e-3, 1e-4)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic.toml"))
    parser.add_argument("--samples", type=int, default=60)
    args = parser.parse_args()
    config = load_config(args.config)
    errors = {t: [] for t in TOLERANCES}
    cycles = {t: [] for t in TOLERANCES + (1e-9,)}
    cpu = dict.fromkeys(TOLERANCES, 0.0)
    with threadpool_limits(1):
        for i in range(args.samples):
            draw = draw_sample(config, i)
            if not draw.cracked:
                continue
            case = sample_case(config, draw)
            tight = run_fast(case.crankshaft, case.engine, case.point, case.crack, case.settings,
                             FastSettings(max_cycles=60, steady_tolerance=1e-9))
            cycles[1e-9].append(tight.cycles_simulated)
            for tol in TOLERANCES:
                t0 = time.process_time()
                run = run_fast(case.crankshaft, case.engine, case.point, case.crack, case.settings,
                               FastSettings(max_cycles=config.max_cycles, steady_tolerance=tol))
                cpu[tol] += time.process_time() - t0
                cycles[tol].append(run.cycles_simulated)
                worst = 0.0
                for ch in config.channels:
                    got, ref = run.half_orders[ch][1:], tight.half_orders[ch][1:]
                    big = ref > 1e-3 * ref.max()
                    worst = max(worst, float(np.median(np.abs(got[big] - ref[big]) / ref[big])))
                errors[tol].append(worst)
    for tol in TOLERANCES:
        e = np.array(errors[tol])
        print(f"tolerance {tol:g}: {e.size} cracked samples, mean cycles {np.mean(cycles[tol]):.2f} "
              f"(1e-9: {np.mean(cycles[1e-9]):.2f}), CPU {cpu[tol] / e.size:.3f} s per simulation; "
              f"worst-channel median line error: median {np.median(e):.1e}, max {e.max():.1e}")


if __name__ == "__main__":
    main()
