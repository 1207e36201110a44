"""Why the bar's axial drop missed with Cowper's coefficient: the half-bars' bending modes (issue 4).

The crack in the 400 × 70 × 41 mm bar is almost a hinge in (F_x, M_y) (C̄_FxMy² ≈ C̄_FxFx C̄_MyMy,
`benchmarks/solid_crack_compliance.py`), so the axial mode's drop depends on how stiffly the two
half-bars resist the crack's rotation at 6.46 kHz — and the third x–z bending mode sits 3.4%
below the axial mode there (solid: 6240 and 6455 Hz). That dynamic rotational stiffness is set
by the half-bars' Timoshenko shear coefficient, not by the crack element. This scales the x–z
shear coefficient k_z of the beam model (half-bars and the crack element's uncracked part) and
prints, beside the intact x–z bending frequencies' errors against the CalculiX solid, the default
element's axial drop ratio; Hutchinson's coefficient (`rectangle_section(..., "hutchinson")`) is
the last line. The crack element is the same on every line.

    python benchmarks/bar_shear_coefficient.py [--crack-model default]

Needs the committed solid results (benchmarks/solid_reference/mesh1, mesh1_phi0); a few seconds.
"""

import argparse
import json
from dataclasses import replace
from pathlib import Path

import sys

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

import simulate.crack as cr
import simulate.validation as validation
from simulate.sections import cowper_shear_factor_rectangle, rectangle_section
from simulate.validation import BarCase, bar_beam_modes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bar_entry_sensitivity import drop_ratios  # noqa: E402

REFERENCE = Path(__file__).resolve().parent / "solid_reference"
CASES = {45.0: ("mesh1", "validate_bar_default_mesh1.json"), 0.0: ("mesh1_phi0", "validate_bar_phi0_default_mesh1.json")}


def intact_solid_bending_xz(folder: str) -> np.ndarray:
    path = next((REFERENCE / folder).glob("*_a0.000_*.json"))
    modes = json.loads(path.read_text())["modes"][0]
    return np.array([f for f, k in zip(modes["frequencies_hz"], modes["kinds"]) if k == "bending_xz"][:4])


def with_shear_factor_z(k_z: float | None):
    """A rectangle_section whose x–z shear coefficient is k_z (None: Hutchinson's, both axes)."""
    def section(width_m, thickness_m, poisson_ratio, shear_coefficient="cowper"):
        if k_z is None:
            return rectangle_section(width_m, thickness_m, poisson_ratio, "hutchinson")
        return replace(rectangle_section(width_m, thickness_m, poisson_ratio), shear_factor_z=k_z)
    return section


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--crack-model", default="default", choices=tuple(cr.CRACK_MODELS))
    args = parser.parse_args()
    cowper = cowper_shear_factor_rectangle(0.3)
    lines = [(f"k_z = {f:.2f} × Cowper", f * cowper) for f in (0.90, 0.95, 1.00, 1.05)] + [("Hutchinson", None)]
    for angle, (folder, name) in CASES.items():
        solid_xz = intact_solid_bending_xz(folder)
        depths = [r["depth_ratio"] for r in json.loads((REFERENCE / name).read_text())["rows"][1:]]
        options = replace(cr.CRACK_MODELS[args.crack_model], angle_deg=angle)
        print(f"\n70 × 41 bar, {angle:g}° slot, {args.crack_model} element: intact x–z bending modes 1–4, "
              "beam ÷ solid − 1 (%) | axial drop ratio at a/h " + " / ".join(f"{d:g}" for d in depths))
        original = validation.rectangle_section, cr.rectangle_section
        try:
            for label, k_z in lines:
                validation.rectangle_section = cr.rectangle_section = with_shear_factor_z(k_z)
                f, kinds = bar_beam_modes(BarCase(), 0.0, options, count=16)
                beam_xz = np.array([x for x, k in zip(f, kinds) if k == "bending_xz"][:4])
                errors = " ".join(f"{e:+.2f}" for e in 100 * (beam_xz / solid_xz - 1))
                axial = [by_kind.get("axial") for _, by_kind in drop_ratios(options, REFERENCE / name)]
                ratios = " / ".join("—" if r is None else f"{r:.2f}" for r in axial)
                print(f"  {label:<20} {errors}  |  {ratios}")
        finally:
            validation.rectangle_section, cr.rectangle_section = original


if __name__ == "__main__":
    main()
