"""Dataset generation speed (issue 6): simulations per hour on this machine, bytes per sample, and
where the time goes (set-up, time stepping, spectra, writing), with the reference solver on the
same first sample as the baseline.

    OMP_NUM_THREADS=1 python benchmarks/bench_generate.py [--config data/configs/realistic.toml]
        [--samples 96] [--workers 2] [--profile 24]

Target (issue 5/6): ≥ 20,000 simulations per hour on 2 cores for realistic.toml.
"""

import argparse
import cProfile
import pstats
import re
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import h5py
import numpy as np

from simulate.dataset import create, write_chunk
from simulate.generate import _save_chunk, generate, simulate_chunk, simulate_sample
from simulate.protocol import draw_sample, load_config, sample_case
from simulate.simulation import run_simulation

ROOT = Path(__file__).resolve().parents[1]

# Which functions' cumulative time makes up each stage of one sample.
STAGES = {
    "set-up: scatter, assembly, loads": ("sample_case", "assemble_states", "engine_load"),
    "set-up: modes, reduction, state space": ("closed_modes", "reduce_model", "state_eigen", "state_space"),
    "time stepping (settle + analysed cycle)": ("advance_cycle",),
    "spectra: exact lines, noise": ("_finish_lines", "_line_spectra", "add_noise", "_channel_signals"),
}


def sized_config(path: Path, samples: int, folder: Path) -> Path:
    text = path.read_text()
    text = re.sub(r"^samples = \d+", f"samples = {samples}", text, flags=re.M)
    text = text.replace('"../crankshafts/', f'"{(path.parent.parent / "crankshafts").resolve()}/')
    out = folder / path.name
    out.write_text(text)
    return out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic.toml"))
    parser.add_argument("--samples", type=int, default=96)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--profile", type=int, default=24, help="samples profiled in this process")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        config = load_config(sized_config(Path(args.config), args.samples, tmp))
        simulate_chunk(config, 0)  # numba kernels compiled/loaded, calibration caches warm

        # 1. Throughput: the real command path, --workers N.
        out = tmp / "bench.h5"
        summary = generate(config, out, workers=args.workers, progress=False)
        rate = args.samples / summary["seconds"] * 3600
        with h5py.File(out, "r") as f:
            cpu = f["meta/cpu_seconds"][:]
            element = f["labels/crack_element"][:]
            switches = f["meta/switches"][:]
            spectra_bytes = f["spectra"].id.get_storage_size()
        print(f"{Path(args.config).name}: {args.samples} samples, {args.workers} workers: "
              f"{summary['seconds']:.1f} s wall, {rate:,.0f} simulations per hour (target 20,000)")
        print(f"file: {summary['bytes_per_sample'] / 1e3:.2f} kB per sample "
              f"(spectra {spectra_bytes / args.samples / 1e3:.2f} kB compressed; "
              f"{4 * len(config.channels) * config.half_orders / 1e3:.2f} kB raw float32)")
        print(f"CPU per sample: mean {cpu.mean():.3f} s, median {np.median(cpu):.3f} s; by web "
              "(0 = healthy): " + ", ".join(
                  f"{e}: {cpu[element == e].mean():.2f} s/{int(switches[element == e].mean())} sw"
                  for e in sorted(set(element))))

        # 2. Where the time goes, in this process, on the first samples.
        draws = [draw_sample(config, i) for i in range(min(args.profile, args.samples))]
        prof = cProfile.Profile()
        t0 = time.process_time()
        prof.enable()
        rows = [simulate_sample(config, d) for d in draws]
        prof.disable()
        total = time.process_time() - t0
        stats = pstats.Stats(prof).stats
        cumulative = defaultdict(float)
        for (_, _, name), (_, _, _, ct, _) in stats.items():
            cumulative[name] += ct
        print(f"\nwhere the time goes ({len(draws)} samples, {total / len(draws):.3f} s CPU each):")
        accounted = 0.0
        for stage, names in STAGES.items():
            t = sum(cumulative.get(n, 0.0) for n in names)
            if "assemble_states" in names:  # the eigensolution runs inside it (Rayleigh fit)
                t -= cumulative.get("closed_modes", 0.0)
            accounted += t
            print(f"  {stage:42s} {t / len(draws):7.3f} s  {100 * t / total:5.1f}%")
        # Writing: the same chunk arrays to the journal and to an HDF5 file.
        arrays = simulate_chunk(config, 0)[1]
        journal = tmp / "journal"
        journal.mkdir()
        create(tmp / "w.h5", config, False)
        t0 = time.perf_counter()
        reps = 20
        with h5py.File(tmp / "w.h5", "r+") as f:
            for _ in range(reps):
                _save_chunk(journal, 0, arrays)
                write_chunk(f, config, 0, arrays)
        write_s = (time.perf_counter() - t0) / reps / len(config.chunk(0))
        print(f"  {'write: journal + HDF5 (wall)':42s} {write_s:7.4f} s  {100 * write_s / (total / len(draws)):5.1f}%")
        print(f"  {'other (draws, Python glue)':42s} {(total - accounted) / len(draws):7.3f} s")

        # 3. Baseline: the reference solver (HHT-α at 5 µs, 16 cycles) on the same first sample.
        case = sample_case(config, draws[0])
        t0 = time.process_time()
        run_simulation(case.crankshaft, case.engine, case.point, case.crack, case.settings)
        t_ref = time.process_time() - t0
        t_fast = rows[0]["meta/cpu_seconds"]
        print(f"\nbaseline, sample 0 ({'crack ' + str(draws[0].element) + f':{draws[0].depth_ratio:.2f}' if draws[0].cracked else 'healthy'}, "
              f"{draws[0].rpm:.0f} rpm): reference {t_ref:.1f} s, fast {t_fast:.2f} s, ratio {t_ref / t_fast:.0f}x")


if __name__ == "__main__":
    main()
