"""The paper's §7 observations, reproduced: crack in element 16, 1500 rpm, 40 harmonics.

Depths 0, 2, 4, 10, 20, 40 % at the default step (5 µs, HHT α = −0.3) and length (16 cycles,
last 10 analysed). Prints R_c per channel, checks (1) R_c < 1e-4 without a crack, (2) R_c rising
strictly with depth in every channel, (3) in-band lines (≤ 500 Hz, k ≤ 40) of torsion, axial and
bending-y changing by < 10 % for depths up to 20 %, measured against the channel's largest line.

The element is ``--crack-model`` (default: physics.md's linearized form, whose R_c physics.md
T7.3 tabulates; ``default`` is crankcrack's default element).

    python benchmarks/paper_section7.py [--cycles 16] [--crack-model linearized|default|paper] [--json]
"""

import argparse
import json
import sys
import time
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, run_simulation
from simulate.spectra import CHANNELS

DATA = Path(__file__).resolve().parents[1] / "data"
DEPTHS = (0.0, 0.02, 0.04, 0.10, 0.20, 0.40)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cycles", type=int, default=16)
    parser.add_argument("--crack-model", choices=("linearized", "default", "paper"), default="linearized")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    from simulate.crack import CRACK_MODELS

    options = CRACK_MODELS[args.crack_model]
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    settings = SolverSettings(cycles=args.cycles, discard_cycles=min(6, args.cycles - 2))
    results = {}
    for depth in DEPTHS:
        t0 = time.perf_counter()
        results[depth] = run_simulation(crank, engine, OperatingPoint(1500.0, harmonics=40),
                                        Crack(16, depth, options), settings)
        print(f"depth {depth:4.2f}: {time.perf_counter() - t0:5.1f} s, "
              f"{results[depth].switch_times_s.size} switches, steady={results[depth].steady}",
              file=sys.stderr)
    rc = {c: [results[d].crack_index[c] for d in DEPTHS] for c in CHANNELS}
    checks = {"rc_below_1e-4_at_depth_0": all(rc[c][0] < 1e-4 for c in CHANNELS),
              "rc_rising_strictly": all(np.all(np.diff(rc[c]) > 0) for c in CHANNELS)}
    in_band = {}
    for c in ("torsion", "axial", "bending_y"):
        base = results[0.0].half_orders[c][1:41]
        in_band[c] = {d: float(np.max(np.abs(results[d].half_orders[c][1:41] - base)) / base.max())
                      for d in DEPTHS[1:]}
    checks["in_band_change_below_10pct_up_to_20pct"] = all(
        v < 0.10 for c in in_band for d, v in in_band[c].items() if d <= 0.20)
    if args.json:
        print(json.dumps({"depths": DEPTHS, "crack_index": rc, "in_band_max_change": in_band, "checks": checks}))
        return 0 if all(checks.values()) else 1
    print(f"{'depth':>6} " + " ".join(f"{c:>16}" for c in CHANNELS))
    for i, d in enumerate(DEPTHS):
        print(f"{d:>6.2f} " + " ".join(f"{rc[c][i]:>16.4e}" for c in CHANNELS))
    print("\nlargest in-band change (k ≤ 40) relative to the channel's largest line:")
    for c, row in in_band.items():
        print(f"  {c:<10} " + "  ".join(f"{d:.2f}: {v * 100:5.2f}%" for d, v in row.items()))
    print()
    for name, ok in checks.items():
        print(f"{'PASS' if ok else 'FAIL'}  {name}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
