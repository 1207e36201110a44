"""The fast solver's two approximations, measured against the exact solution of the same model:
which one sets its error on the webs that chatter, and what removing it costs.

The fast solver reduces the model (closed-state modes up to ``cutoff_hz``, the rest through static
corrections) and locates switches on a grid (``check_step_s``: two crossings inside one grid step
are missed). With every mode in the basis and a fine grid nothing is approximated: the run is the
exact propagation of the full 456-dof model between switches located on the exact g(t) — the limit
of the reference's step refinement (`fast_vs_reference.py --truth exact`). For each case this runs
the settings below, and prints CPU seconds, switches a cycle, and against the exact run: the worst
relative error of the torsion and axial lines above 1e-3 of their largest (issue 5's 1% clause),
the largest median line error and the largest R_c error over the six channels.

    default    20 kHz, 10 µs with the switch-pair probe (FastSettings(); with --config, the
               protocol's own settings, whose probe is off unless the config asks)
    no probe   20 kHz, 10 µs, pair probe off (the solver before 2026-12-24: misses switch pairs);
               with --config, "probe" instead: the protocol's settings with the probe on
    grid       20 kHz, 2.5 µs (from 2.5 µs down the 20 kHz model's lines stop moving)
    40k        40 kHz, 2.5 µs
    80k        80 kHz, 2.5 µs
    160k       160 kHz, 2.5 µs
    160k/10us  160 kHz on the protocol's or the default grid (10 µs) with the pair probe: with it
               a higher cutoff needs no finer grid
    exact      every mode, 1.25 µs with the pair probe (the truth; it equals the full model on a
               0.3125 µs grid without the probe to 1.4e-10: --exact-grids-us)

The hysteresis ε (physics.md §5.4) is part of the model both solvers solve and stays at its default.

    OMP_NUM_THREADS=1 python benchmarks/fast_self_convergence.py [--only RPM,HARM,ELEMENT,DEPTH ...]
        [--json OUT.json]     # default: issue 5's grid cases on webs 5 and 34 at 1500 rpm, ≈ 12 min
    OMP_NUM_THREADS=1 python benchmarks/fast_self_convergence.py --config data/configs/realistic_union_intact.toml
        [--rows 0:16]         # a dataset protocol's samples, on its channels and band, ≈ 10 min
    OMP_NUM_THREADS=1 python benchmarks/fast_self_convergence.py --only 3000,40,5,0.2 --exact-grids-us 2.5,1.25,0.625,0.3125
                              # is the exact solution converged in its grid? ≈ 4 min
"""

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import FastSettings, run_fast
from simulate.loads import OperatingPoint
from simulate.spectra import CHANNELS

DATA = Path(__file__).resolve().parents[1] / "data"
DEFAULT = FastSettings()


EXACT_CUTOFF_HZ = 1e9  # above every mode of the model: the basis is the whole model
EXACT_GRID_S = 1.25e-6  # with the pair probe, the full model on a 0.3125 µs grid without it (--exact-grids-us)


def exact_settings(base: FastSettings = DEFAULT, grid_s: float = EXACT_GRID_S) -> FastSettings:
    """Nothing reduced, every switch found: the exact solution of the model the reference solves.
    Its grid keeps the switch-pair probe (``base``'s): the full model's MHz modes make pairs that
    even a 0.625 µs grid misses (web 5 a/h 0.2 at 3,000 rpm: 874.9 switches a cycle at 1.25 and
    0.625 µs, 876.3 at 0.3125 µs), and the 1.25 µs grid with the probe equals the 0.3125 µs grid
    without it to 1.4e-10 (--exact-grids-us prints both)."""
    return replace(base, cutoff_hz=EXACT_CUTOFF_HZ, check_step_s=grid_s)


def variants(base: FastSettings) -> dict:
    """The settings compared, from a case's own (the solver's defaults, or a protocol's)."""
    other = ({"no probe": replace(base, pair_band_relative=0.0)} if base.pair_band_relative > 0 else
             {"probe": replace(base, pair_band_relative=FastSettings.pair_band_relative)})
    return {"default": base, **other, "grid": replace(base, check_step_s=2.5e-6),
            "40k": replace(base, cutoff_hz=40000.0, check_step_s=2.5e-6),
            "80k": replace(base, cutoff_hz=80000.0, check_step_s=2.5e-6),
            "160k": replace(base, cutoff_hz=160000.0, check_step_s=2.5e-6),
            "160k/10us": replace(base, cutoff_hz=160000.0, pair_band_relative=FastSettings.pair_band_relative),
            "exact": exact_settings(base)}


ONE_PERCENT = ("torsion", "axial")  # issue 5: "torsion and axial lines agree within 1%"


def line_errors(run, truth, ch, band: int | None = None) -> tuple[float, float]:
    """(worst, median) relative error of the lines k = 1..band above 1e-3 of the truth's largest."""
    t = truth.half_orders[ch][1:][:band]
    big = t > 1e-3 * t.max()
    d = np.abs(run.half_orders[ch][1:][:band][big] / t[big] - 1.0)
    return float(d.max()), float(np.median(d))


def rc_error(run, truth, ch) -> float:
    rc = truth.crack_index[ch]
    return float(abs(run.crack_index[ch] / rc - 1.0)) if rc > 0 else 0.0


def grid_cases(only) -> list[dict]:
    """Issue 5's grid cases on the paper crankshaft (its six channels, the whole band)."""
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    if only:
        picked = [(float(r), h, int(e), float(d)) for r, h, e, d in (text.split(",") for text in only)]
    else:
        picked = [(1500.0, harm, element, depth) for harm in ("40", "all") for element in (5, 34)
                  for depth in (0.05, 0.2, 0.4)]
    return [{"label": f"{rpm:5.0f} rpm, {harm:>3} harmonics, element {element:2d} a/h {depth:.2f}",
             "key": {"rpm": rpm, "harmonics": harm, "element": element, "depth": depth},
             "args": (crank, engine, OperatingPoint(rpm, harmonics=None if harm == "all" else int(harm)),
                      Crack(element, depth), None),
             "base": DEFAULT, "band": None, "channels": CHANNELS} for rpm, harm, element, depth in picked]


def protocol_cases(config_path: str, rows: list[int]) -> list[dict]:
    """Samples of a dataset protocol, as `crankcrack generate` simulates them (its own engine,
    tolerances, ε and solver settings), scored on its channels and its band."""
    from simulate.protocol import band_lines, draw_sample, load_config, sample_case

    config = load_config(config_path)
    cases = []
    for row in rows:
        draw = draw_sample(config, row)
        case = sample_case(config, draw)
        cases.append({"label": f"{Path(config_path).name} row {row}: " + (
                          f"web {draw.element} a/h {draw.depth_ratio:.3f}" if draw.cracked else "healthy")
                      + f", {draw.rpm:.0f} rpm",
                      "key": {"config": config_path, "row": row},
                      "args": (case.crankshaft, case.engine, case.point, case.crack, case.settings),
                      "base": config.fast_settings, "channels": config.channels,
                      "band": band_lines(config.half_orders, config.max_hz, draw.rpm, config.min_half_orders)})
    return cases


def exact_grid_study(cases: list[dict], grids: list[float]) -> None:
    """The exact solution (every mode) on several switch grids without the pair probe, and the
    truth (EXACT_GRID_S with it), against the finest grid: switches a cycle and the worst relative
    change of each channel's lines."""
    for case in cases:
        print(case["label"], flush=True)
        runs = {}
        settings = {f"grid {step * 1e6:6.3f} µs, no probe":
                    replace(exact_settings(case["base"], step), pair_band_relative=0.0)
                    for step in sorted(grids, reverse=True)}
        settings[f"the truth: grid {EXACT_GRID_S * 1e6:.3f} µs, probe"] = exact_settings(case["base"])
        for name, fast in settings.items():
            t = time.process_time()
            runs[name] = run_fast(*case["args"], fast=fast)
            print(f"    full model, {name}: {time.process_time() - t:6.1f} s, "
                  f"{runs[name].switch_times_s.size / runs[name].cycles_simulated:.1f} switches/cycle", flush=True)
        finest = runs[list(settings)[len(grids) - 1]]
        for name, run in runs.items():
            print(f"    {name} against the finest grid, worst line change: " + "  ".join(
                f"{ch} {line_errors(run, finest, ch)[0]:.1e}" for ch in case["channels"]))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", action="append", metavar="RPM,HARM,ELEMENT,DEPTH",
                        help="run only this case (repeatable), e.g. 1500,40,34,0.4 or 600,all,5,0.2")
    parser.add_argument("--config", metavar="PROTOCOL.toml",
                        help="instead: samples of this dataset protocol, with its own settings as 'default'")
    parser.add_argument("--rows", default="0:16", metavar="A:B", help="with --config: the sample rows (default 0:16)")
    parser.add_argument("--exact-grids-us", metavar="G1,G2,...",
                        help="instead: is the exact solution itself converged? The full model on these switch "
                             "grids (µs), each case's lines against the finest, e.g. 5,2.5,1.25,0.625")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    if args.exact_grids_us:
        exact_grid_study(grid_cases(args.only), [float(g) * 1e-6 for g in args.exact_grids_us.split(",")])
        return
    if args.config:
        a, b = (int(x) for x in args.rows.split(":"))
        cases = protocol_cases(args.config, list(range(a, b)))
    else:
        cases = grid_cases(args.only)
    rows = []
    for case in cases:
        runs, seconds = {}, {}
        for name, fast in variants(case["base"]).items():
            t = time.process_time()
            runs[name] = run_fast(*case["args"], fast=fast)
            seconds[name] = time.process_time() - t
        truth = runs["exact"]
        print(case["label"], flush=True)
        row = {**case["key"], "variants": {}}
        for name, run in runs.items():
            err = {ch: line_errors(run, truth, ch, case["band"]) for ch in case["channels"]}
            entry = {"cpu_s": seconds[name], "switches_per_cycle": run.switch_times_s.size / run.cycles_simulated,
                     "cycles": run.cycles_simulated, "basis": run.reduced_size,
                     "worst_torsion": err["torsion"][0], "worst_axial": err["axial"][0],
                     "median_max": max(e[1] for e in err.values()),
                     "rc_max": max(rc_error(run, truth, ch) for ch in case["channels"])}
            row["variants"][name] = entry
            flag = "" if name == "exact" else ("  within 1%" if max(entry["worst_torsion"], entry["worst_axial"]) < 0.01
                                               else "  OVER 1%")
            print(f"    {name:9s} {entry['cpu_s']:6.2f} s, basis {entry['basis']:3d}, "
                  f"{entry['switches_per_cycle']:6.0f} switches/cycle: worst line torsion {entry['worst_torsion']:.1e} "
                  f"axial {entry['worst_axial']:.1e}, median ≤ {entry['median_max']:.1e}, "
                  f"R_c ≤ {entry['rc_max']:.1e}{flag}", flush=True)
        rows.append(row)
    for name in (rows[0]["variants"] if rows else ()):
        if name != "exact":
            n = sum(max(r["variants"][name]["worst_torsion"], r["variants"][name]["worst_axial"]) < 0.01 for r in rows)
            cpu = np.mean([r["variants"][name]["cpu_s"] for r in rows])
            median = max(r["variants"][name]["median_max"] for r in rows)
            rc = max(r["variants"][name]["rc_max"] for r in rows)
            print(f"{name:9s}: torsion and axial within 1% of the exact solution in {n}/{len(rows)} cases; "
                  f"largest median line error {median:.1e}, largest R_c error {rc:.1e}; mean {cpu:.2f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
