"""Issue 5's agreement grid: the fast solver and the reference at its default step, both against
the reference at half its default step (the converged truth of the issue's contract).

Grid: depth {0, 0.05, 0.2, 0.4} × rpm {600, 1500, 3000} × crack element {5, 16, 34} × harmonics
{40, all} (depth 0 once per rpm and harmonics). Per case and channel it prints the median relative
error over the half-order lines above 1e-3 of that channel's largest line, and the relative R_c
error, for the reference (default step) and the fast solver side by side, and whether the fast
one is within the reference's own error. The whole grid takes hours on 2 cores (the reference at
half step is the cost); ``--quick`` runs the 1500 rpm, 40-harmonic slice.

    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py [--quick] [--json OUT.json]
        [--truth reference|exact] [--truth-step-us 2.5] [--fast-step-us 10] [--pair-band 0.05] [--rpm RPM ...]
        [--only RPM,HARM,ELEMENT,DEPTH ...]

The whole grid against the reference at an eighth of its step, as two processes (≈ 45 min on 2 cores):

    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py --truth-step-us 0.625 --rpm 600 --json grid600.json &
    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py --truth-step-us 0.625 --rpm 1500 3000 --json gridhi.json
    python benchmarks/grid_summary.py grid600.json gridhi.json

Where the fast solver's error is as small as the truth's own (linear channels, shallow cracks),
"within the reference's error" is decided by the truth's error: rerun such a case with
``--only`` against a finer truth (``--truth-step-us 1.25``) to see which solver is off.

``--truth exact`` replaces the reference's refinement by the exact solution of the same model: the
fast solver's algorithm with nothing reduced — every mode of the 456-dof model in the basis (so
no static correction is left to make) and a 1.25 µs switch-detection grid with the switch-pair
probe — i.e. exact propagation of the full model between switches located on the exact g(t). It
is the limit the reference's step refinement tends to, reached without the refinement: on the
chattering webs, where the reference converges at an observed order of 0.16–0.73, it equals the
full model on a 0.3125 µs grid without the probe to 1.4e-10 (docs/fast_solver.md;
fast_self_convergence.py --exact-grids-us). It still shares the crack model,
the damping and ε with both solvers; it is a truth for the solvers, not for the physics.

    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py --truth exact --rpm 600 --json exact600.json &
    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py --truth exact --rpm 1500 3000 --json exacthi.json
    python benchmarks/grid_summary.py exact600.json exacthi.json

``--fast-step-us 2.5`` scores the fast solver on the switch grid that finds every switch of a
chattering web instead of its 10 µs default; ``--pair-band 0`` turns its switch-pair probe off
(the solver before 2026-12-24, which missed switch pairs inside its 10 µs steps).
"""

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import FastSettings, run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, run_simulation
from simulate.spectra import CHANNELS

from fast_self_convergence import exact_settings, line_errors  # noqa: E402  (the sibling study script)

DATA = Path(__file__).resolve().parents[1] / "data"


def errors(run, truth, ch):
    """(median relative error of the lines above 1e-3 of the truth's largest, relative R_c error)."""
    median = line_errors(run, truth, ch)[1]
    rc_t = truth.crack_index[ch]
    rc = float(abs(run.crack_index[ch] / rc_t - 1)) if rc_t > 0 else 0.0
    return median, rc


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", metavar="OUT.json")
    parser.add_argument("--truth", choices=("reference", "exact"), default="reference",
                        help="reference: the reference at --truth-step-us (the issue's truth); exact: the full "
                             "model propagated exactly (every mode, 1.25 µs switch grid)")
    parser.add_argument("--fast-step-us", type=float, default=None,
                        help="the fast solver's switch grid (default: FastSettings', 10 µs; 2.5 finds every "
                             "switch of a chattering web)")
    parser.add_argument("--pair-band", type=float, default=None, metavar="R",
                        help="the fast solver's switch-pair probe (FastSettings.pair_band_relative; default "
                             "0.05; 0: off, the solver before 2026-12-24)")
    parser.add_argument("--truth-step-us", type=float, default=2.5,
                        help="the reference truth's time step (default 2.5 µs, half the reference's default)")
    parser.add_argument("--rpm", type=float, nargs="+", metavar="RPM",
                        help="only the grid's cases at these speeds (of 600, 1500, 3000), e.g. to run the grid as two processes")
    parser.add_argument("--only", action="append", metavar="RPM,HARM,ELEMENT,DEPTH",
                        help="run only this case (repeatable), e.g. 600,40,5,0.05 or 1500,all,0,0")
    args = parser.parse_args()
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    rpms, harmonics = ((1500.0,), (40,)) if args.quick else ((600.0, 1500.0, 3000.0), (40, None))
    if args.rpm:
        if not set(args.rpm) <= set(rpms):
            parser.error(f"--rpm: the grid's speeds are {', '.join(f'{r:g}' for r in rpms)}")
        rpms = tuple(args.rpm)
    cases = []
    for rpm in rpms:
        for harm in harmonics:
            cases.append((rpm, harm, None, 0.0))
            for element in (5, 16, 34):
                for depth in (0.05, 0.2, 0.4):
                    cases.append((rpm, harm, element, depth))
    if args.only:  # a case that is OVER is rerun against a finer truth: which solver is off?
        cases = []
        for text in args.only:
            rpm, harm, element, depth = text.split(",")
            cases.append((float(rpm), None if harm == "all" else int(harm), int(element) or None, float(depth)))
    fast_settings = FastSettings() if args.fast_step_us is None else FastSettings(check_step_s=args.fast_step_us * 1e-6)
    if args.pair_band is not None:
        fast_settings = replace(fast_settings, pair_band_relative=args.pair_band)
    rows, passed = [], 0
    for rpm, harm, element, depth in cases:
        point = OperatingPoint(rpm, harmonics=harm)
        crack = Crack(element, depth) if element else None
        t = time.process_time()
        fast = run_fast(crank, engine, point, crack, fast=fast_settings)
        t_fast = time.process_time() - t
        t = time.process_time()
        ref = run_simulation(crank, engine, point, crack, SolverSettings())
        t_ref = time.process_time() - t
        t = time.process_time()
        if args.truth == "exact":
            truth = run_fast(crank, engine, point, crack, fast=exact_settings())
        else:
            truth = run_simulation(crank, engine, point, crack, SolverSettings(max_time_step_s=args.truth_step_us * 1e-6))
        t_truth = time.process_time() - t
        label = f"{rpm:5.0f} rpm, {'all' if harm is None else harm:>3} harmonics, " + (
            f"element {element:2d} a/h {depth:.2f}" if element else "no crack")
        truth_cycles = truth.cycles_simulated if args.truth == "exact" else 16
        print(f"{label}: reference {t_ref:.1f} s, fast {t_fast:.2f} s ({t_ref / t_fast:.0f}x), truth {t_truth:.1f} s, "
              f"fast cycles {fast.cycles_simulated}, switches/cycle fast "
              f"{fast.switch_times_s.size / fast.cycles_simulated:.0f} reference {ref.switch_times_s.size / 16:.0f} "
              f"truth {truth.switch_times_s.size / truth_cycles:.0f}", flush=True)
        ok_case = True
        row = {"rpm": rpm, "harmonics": harm, "element": element, "depth": depth, "truth": args.truth,
               "fast_step_s": fast_settings.check_step_s, "pair_band": fast_settings.pair_band_relative,
               "channels": {}}
        for ch in CHANNELS:
            (m_ref, rc_ref), (m_fast, rc_fast) = errors(ref, truth, ch), errors(fast, truth, ch)
            ok = m_fast <= m_ref and (rc_fast <= rc_ref or element is None)
            w_ref, w_fast = line_errors(ref, truth, ch)[0], line_errors(fast, truth, ch)[0]
            if ch in ("torsion", "axial"):
                ok = ok and w_fast < 0.01
            ok_case &= ok
            row["channels"][ch] = {"median_ref": m_ref, "median_fast": m_fast, "rc_ref": rc_ref,
                                   "rc_fast": rc_fast, "rc_truth": float(truth.crack_index[ch]),
                                   "worst_ref": w_ref, "worst_fast": w_fast, "ok": ok}
            rc_text = (f"R_c {rc_ref:.2e} ref | {rc_fast:.2e} fast (truth {truth.crack_index[ch]:.2e})" if element else
                       "R_c n/a (no crack: both are round-off)")
            print(f"    {ch:16s} median {m_ref:.2e} ref | {m_fast:.2e} fast   {rc_text}   worst line {w_ref:.1e} ref | "
                  f"{w_fast:.1e} fast  {'ok' if ok else 'OVER'}")
        passed += ok_case
        rows.append(row)
    print(f"{passed}/{len(cases)} cases with the fast solver within the reference's own error everywhere")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
