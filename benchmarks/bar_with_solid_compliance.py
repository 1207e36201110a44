"""Could any crack element pass the bar's modal check? The beam model with the solid's own C̄ (issue 4).

`benchmarks/solid_crack_compliance.py` measures the solid's static C̄ on (F_x, M_x, M_y, M_z).
Here the beam model of `crankcrack validate-crack --case bar` runs with its crack element's C̄
replaced, on those four loads, by the solid's measured values (diagonal as measured, couplings
with the solid's magnitude and the element's sign: the two use different axes at the crack), the
F_y, F_z rows kept from the element. Its modal drop ratios against the solid's are then what a
point crack compliance that is exact statically gives: the part of the modal check the crack
element cannot move. A ratio still off 1 there is the beam idealisation (a crack as a point
compliance between two Timoshenko half-bars), not the element.

    python benchmarks/bar_with_solid_compliance.py [--crack-model default] [--angles 45,0] [--shear-coefficient hutchinson]

With ``--shear-coefficient hutchinson`` the half-bars carry Hutchinson's Timoshenko coefficient,
which puts their intact bending frequencies within 0.2% of the solid's (Cowper's: 0.08–0.53%
low; `benchmarks/bar_shear_coefficient.py`).

Needs the cached static solves (benchmarks/solid_reference/compliance/) and modal solves
(benchmarks/solid_reference/mesh1, mesh1_phi0); a few seconds.
"""

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

import simulate.crack as cr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bar_entry_sensitivity import drop_ratios  # noqa: E402

REFERENCE = Path(__file__).resolve().parent / "solid_reference"
SOLID_INDEX = (cr.FX, cr.MX, cr.MY, cr.MZ)  # the compliance benchmark's load order
MODAL = {45.0: "validate_bar_exact_mesh1.json", 0.0: "validate_bar_phi0_exact_mesh1.json"}


def solid_c_bar(depth: float, angle_deg: float) -> np.ndarray:
    path = REFERENCE / "compliance" / f"compliance_a{depth:.3f}_phi{angle_deg:g}_L240_h10.00mm.json"
    if not path.exists():
        raise SystemExit(f"{path}: missing; run python benchmarks/solid_crack_compliance.py first")
    return np.array(json.loads(path.read_text())["c_bar"])


def with_solid_block(angle_deg: float):
    """C̄ transform: the element's, its (F_x, M_x, M_y, M_z) block replaced by the solid's."""
    def transform(flex, depth_ratio):
        solid = solid_c_bar(depth_ratio, angle_deg)
        for a, i in enumerate(SOLID_INDEX):
            for b, j in enumerate(SOLID_INDEX):
                if i == j:
                    flex[i, j] = solid[a, b]
                else:
                    flex[i, j] = np.copysign(abs(solid[a, b]), flex[i, j]) if flex[i, j] != 0 else 0.0
        return flex
    return transform


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--crack-model", default="default", choices=tuple(cr.CRACK_MODELS))
    parser.add_argument("--angles", default="45,0")
    parser.add_argument("--shear-coefficient", default="cowper", choices=("cowper", "hutchinson"))
    args = parser.parse_args()
    options = cr.CRACK_MODELS[args.crack_model]
    for angle in (float(a) for a in args.angles.split(",")):
        print(f"\n70 × 41 bar, {angle:g}° slot, {args.shear_coefficient} half-bars: beam drop ÷ solid drop, "
              f"{args.crack_model} element | the same beam model with the solid's static C̄ on F_x, M_x, M_y, M_z")
        modal = REFERENCE / MODAL[angle]
        options_at = replace(options, angle_deg=angle)
        element = drop_ratios(options_at, modal, shear_coefficient=args.shear_coefficient)
        solid = drop_ratios(options_at, modal, with_solid_block(angle), args.shear_coefficient)
        kinds = list(element[0][1])
        print(" a/h  " + "  ".join(f"{k:>18}" for k in kinds))
        for (depth, e), (_, s) in zip(element, solid):
            print(f"{depth:4.1f}  " + "  ".join(f"{e[k]:8.3f} | {s[k]:6.3f}" if k in e and k in s else f"{'—':>18}"
                                             for k in kinds))


if __name__ == "__main__":
    main()
