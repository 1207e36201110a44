"""Crack signatures of the paper §7 setting with each crack-element form (issue 4, deliverable 4).

Crack in element 16, 1500 rpm, 40 harmonics; R_c per channel for the default element
("restrained" + the 3D solids' torsion compliance), the "exact" one (the strip model with exact
torsion/shear tractions and the inclined-crack mode-III factor, the default until 2026-12-18),
the "restrained" one (exact + the FE strip and the 3D strip-rotation restraint), physics.md
§3.3's linearized tractions and the paper-literal form, and each form's change against the default. The fast solver
runs them (it agrees with the reference, benchmarks/fast_vs_reference.py); ``--reference`` uses
the reference solver (8 cycles, 6 discarded).

    python benchmarks/crack_model_signatures.py [--reference]
"""

import argparse
import sys
from pathlib import Path

from simulate.assembly import Crack
from simulate.crack import CRACK_MODELS
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.loads import OperatingPoint
from simulate.fast import run_fast
from simulate.simulation import SolverSettings, run_simulation
from simulate.spectra import CHANNELS

DATA = Path(__file__).resolve().parents[1] / "data"
DEPTHS = (0.02, 0.1, 0.2, 0.4)
MODELS = ("default", "exact", "restrained", "linearized", "paper")


def main():
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    settings = SolverSettings(cycles=8, discard_cycles=6)
    reference = "--reference" in sys.argv
    rc = {}
    for name in MODELS:
        for d in DEPTHS:
            crack = Crack(16, d, CRACK_MODELS[name])
            r = (run_simulation(crank, engine, OperatingPoint(1500.0), crack, settings) if reference
                 else run_fast(crank, engine, OperatingPoint(1500.0), crack))
            rc[name, d] = r.crack_index
            print(f"{name:>15} {d:.2f}: {r.switch_times_s.size} switches, steady={r.steady}", file=sys.stderr)
    print(f"{'model':>15} {'depth':>5} " + " ".join(f"{c:>16}" for c in CHANNELS))
    for name in MODELS:
        for d in DEPTHS:
            cells = []
            for c in CHANNELS:
                v = rc[name, d][c]
                cells.append(f"{v:>9.3e}" + ("" if name == "default" else f" {100 * (v / rc['default', d][c] - 1):+5.0f}%"))
            print(f"{name:>15} {d:>5.2f} " + " ".join(f"{x:>16}" for x in cells))


if __name__ == "__main__":
    # --help prints the docstring instead of starting the study; main() reads --reference itself
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reference", action="store_true", help="the reference solver instead of the fast one")
    p.parse_args()
    main()
