"""Tables of the plane-strain strip factors used by the "restrained" crack element (issue 4).

For each relative slant depth α/h of a 45° crack, and each depth of a perpendicular one, the 2D
plane-strain FE of the edge-cracked strip (simulate.inplane, quadratic triangles, 0.001 h slot,
ν = 0.3) gives the crack's added tension and bending compliances; divided by the strip model's
(§3.5's mode I + II handbook kernels at the projected depth, simulate.crack.strip_inplane_compliance)
they are R_N(α/h) and R_M(α/h). It prints the tables simulate/crack.py carries as
STRIP_INPLANE_FACTORS_45 and STRIP_INPLANE_FACTORS_0 beside the FE (≈ 20 s per depth; one depth
again on a mesh twice as fine):

    python benchmarks/inplane_inclined_crack.py
"""

import argparse

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

import simulate.crack as cr
from simulate.inplane import strip_inplane_factors

if __name__ == "__main__":
    # no options: --help prints the docstring instead of starting the study
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    for angle, depths, table, name in ((45.0, cr.INCLINED_MODE3_DEPTHS, cr.STRIP_INPLANE_FACTORS_45, "45"),
                                       (0.0, cr.STRIP_INPLANE_DEPTHS_0, cr.STRIP_INPLANE_FACTORS_0, "0")):
        print(f"{angle:g}°: a/h   R_N (FE)  R_M (FE)   table R_N  R_M", flush=True)
        rows = []
        for i, r in enumerate(depths):
            rn, rm = strip_inplane_factors(float(r), angle)
            rows.append((rn, rm))
            tab = (np.nan, np.nan) if table is None else table[:, i]
            print(f"      {r:6.4f}  {rn:.4f}    {rm:.4f}     {tab[0]:.4f}     {tab[1]:.4f}", flush=True)
        fine = strip_inplane_factors(0.4, angle, tip_ratio=0.625e-4, size_ratio=0.02)
        print(f"      mesh twice as fine at a/h = 0.4: R_N {fine[0]:.4f}, R_M {fine[1]:.4f}")
        print(f"STRIP_INPLANE_FACTORS_{name} = np.array([[" + ", ".join(f"{a:.4f}" for a, _ in rows) + "],\n"
              "                                      [" + ", ".join(f"{b:.4f}" for _, b in rows) + "]])",
              flush=True)
