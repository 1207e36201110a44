"""Issue 5's agreement grid: the fast solver and the reference at its default step, both against
the reference at half its default step (the converged truth of the issue's contract).

Grid: depth {0, 0.05, 0.2, 0.4} × rpm {600, 1500, 3000} × crack element {5, 16, 34} × harmonics
{40, all} (depth 0 once per rpm and harmonics). Per case and channel it prints the median relative
error over the half-order lines above 1e-3 of that channel's largest line, and the relative R_c
error, for the reference (default step) and the fast solver side by side, and whether the fast
one is within the reference's own error. The whole grid takes hours on 2 cores (the reference at
half step is the cost); ``--quick`` runs the 1500 rpm, 40-harmonic slice.

    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py [--quick] [--json OUT.json]
        [--truth-step-us 2.5] [--rpm RPM ...] [--only RPM,HARM,ELEMENT,DEPTH ...]

The whole grid against the reference at an eighth of its step, as two processes (≈ 45 min on 2 cores):

    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py --truth-step-us 0.625 --rpm 600 --json grid600.json &
    OMP_NUM_THREADS=1 python benchmarks/fast_vs_reference.py --truth-step-us 0.625 --rpm 1500 3000 --json gridhi.json
    python benchmarks/grid_summary.py grid600.json gridhi.json

Where the fast solver's error is as small as the truth's own (linear channels, shallow cracks),
"within the reference's error" is decided by the truth's error: rerun such a case with
``--only`` against a finer truth (``--truth-step-us 1.25``) to see which solver is off.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import run_fast
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, run_simulation
from simulate.spectra import CHANNELS

DATA = Path(__file__).resolve().parents[1] / "data"


def errors(run, truth, ch):
    t = truth.half_orders[ch][1:]
    big = t > 1e-3 * t.max()
    median = float(np.median(np.abs(run.half_orders[ch][1:][big] / t[big] - 1)))
    rc_t = truth.crack_index[ch]
    rc = float(abs(run.crack_index[ch] / rc_t - 1)) if rc_t > 0 else 0.0
    return median, rc


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", metavar="OUT.json")
    parser.add_argument("--truth-step-us", type=float, default=2.5,
                        help="the truth's time step (default 2.5 µs, half the reference's default)")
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
    rows, passed = [], 0
    for rpm, harm, element, depth in cases:
        point = OperatingPoint(rpm, harmonics=harm)
        crack = Crack(element, depth) if element else None
        t = time.process_time()
        fast = run_fast(crank, engine, point, crack)
        t_fast = time.process_time() - t
        t = time.process_time()
        ref = run_simulation(crank, engine, point, crack, SolverSettings())
        t_ref = time.process_time() - t
        truth = run_simulation(crank, engine, point, crack, SolverSettings(max_time_step_s=args.truth_step_us * 1e-6))
        label = f"{rpm:5.0f} rpm, {'all' if harm is None else harm:>3} harmonics, " + (
            f"element {element:2d} a/h {depth:.2f}" if element else "no crack")
        print(f"{label}: reference {t_ref:.1f} s, fast {t_fast:.2f} s ({t_ref / t_fast:.0f}x), "
              f"fast cycles {fast.cycles_simulated}, switches/cycle fast "
              f"{fast.switch_times_s.size / fast.cycles_simulated:.0f} reference {ref.switch_times_s.size / 16:.0f}")
        ok_case = True
        row = {"rpm": rpm, "harmonics": harm, "element": element, "depth": depth, "channels": {}}
        for ch in CHANNELS:
            (m_ref, rc_ref), (m_fast, rc_fast) = errors(ref, truth, ch), errors(fast, truth, ch)
            ok = m_fast <= m_ref and (rc_fast <= rc_ref or element is None)
            if ch in ("torsion", "axial"):
                t_lines = truth.half_orders[ch][1:]
                big = t_lines > 1e-3 * t_lines.max()
                ok = ok and bool(np.all(np.abs(fast.half_orders[ch][1:][big] / t_lines[big] - 1) < 0.01))
            ok_case &= ok
            row["channels"][ch] = {"median_ref": m_ref, "median_fast": m_fast, "rc_ref": rc_ref,
                                   "rc_fast": rc_fast, "rc_truth": float(truth.crack_index[ch]), "ok": ok}
            rc_text = (f"R_c {rc_ref:.2e} ref | {rc_fast:.2e} fast (truth {truth.crack_index[ch]:.2e})" if element else
                       "R_c n/a (no crack: both are round-off)")
            print(f"    {ch:16s} median {m_ref:.2e} ref | {m_fast:.2e} fast   {rc_text}  {'ok' if ok else 'OVER'}")
        passed += ok_case
        rows.append(row)
    print(f"{passed}/{len(cases)} cases with the fast solver within the reference's own error everywhere")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
