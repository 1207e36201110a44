"""Table of the inclined-crack mode-III factor used by the crack element (issue 4).

For each relative slant depth α/h of a 45° crack, the 2D anti-plane FE of the edge-cracked strip
(simulate.antiplane, quadratic triangles, 0.001 h slot) gives the added compliance under uniform
far shear; dividing by the strip model's (F_III at the projected depth, resolved traction c τ),
normalised by the same ratio for a perpendicular crack, gives κ_III(α/h). It prints the table
that simulate/crack.py carries as INCLINED_MODE3_FACTOR (≈ 10 s per depth):

    python benchmarks/antiplane_inclined_crack.py
"""

import argparse

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.antiplane import inclined_mode3_factor
from simulate.crack import INCLINED_MODE3_DEPTHS, INCLINED_MODE3_FACTOR

if __name__ == "__main__":
    # no options: --help prints the docstring instead of starting the study
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    print("a/h     kappa_III (FE)   table   fine mesh (half sizes)")
    for r, tab in zip(INCLINED_MODE3_DEPTHS, INCLINED_MODE3_FACTOR):
        k = inclined_mode3_factor(r)
        fine = inclined_mode3_factor(r, tip_ratio=0.625e-4, size_ratio=0.02) if r in (0.2, 0.8) else np.nan
        print(f"{r:5.2f}   {k:.4f}          {tab:.4f}  {fine:.4f}", flush=True)
