"""How each modal drop ratio of the bar check responds to one entry of the crack's C̄ (issue 4).

The beam model of `crankcrack validate-crack --case bar` with one entry (and its symmetric
partner) of the crack element's flexibility multiplied by a factor, against the cached solid
drops of `benchmarks/solid_reference/mesh1`. It shows which entries a mode's drop actually
measures: the axial mode's drop, for instance, moves far more with the F_x–M_y coupling than
with C̄_FxFx itself.

    python benchmarks/bar_entry_sensitivity.py [--crack-model restrained] [--entry FX,MY] [--factor 1.1]
"""

import argparse
import json
from pathlib import Path

import simulate.crack as cr
from simulate.validation import BarCase, bar_beam_modes, first_of_each_kind

NAMES = {"FX": cr.FX, "FY": cr.FY, "FZ": cr.FZ, "MX": cr.MX, "MY": cr.MY, "MZ": cr.MZ}
SOLID = Path(__file__).resolve().parent / "solid_reference" / "validate_bar_exact_mesh1.json"


def drop_ratios(options, solid_json: Path = SOLID, transform=None,
                shear_coefficient: str = "cowper") -> list[tuple[float, dict]]:
    """Per depth of ``solid_json``'s rows, beam drop ÷ solid drop per mode kind, the crack
    element's C̄ passed through ``transform(flex, depth_ratio)`` (None: as the element gives it),
    the half-bars' Timoshenko coefficient ``shear_coefficient``."""
    original = cr.crack_flexibility

    def patched(width_m, thickness_m, depth_ratio, *args, **kwargs):
        flex = original(width_m, thickness_m, depth_ratio, *args, **kwargs)
        return flex if transform is None or depth_ratio <= 0 else transform(flex.copy(), depth_ratio)

    cr.crack_flexibility = patched
    try:
        rows = json.loads(solid_json.read_text())["rows"]
        case = BarCase()
        base = first_of_each_kind(*bar_beam_modes(case, 0.0, options, shear_coefficient=shear_coefficient))
        out = []
        for row in rows[1:]:
            beam = first_of_each_kind(*bar_beam_modes(case, row["depth_ratio"], options,
                                                      shear_coefficient=shear_coefficient))
            out.append((row["depth_ratio"], {m["kind"]: 100 * (1 - beam[m["kind"]] / base[m["kind"]]) / m["solid_drop_pct"]
                                             for m in row["modes"] if m["solid_drop_pct"]}))
        return out
    finally:
        cr.crack_flexibility = original


def ratios(options, scale=None) -> list[str]:
    """Beam drop ÷ solid drop per depth and mode kind, C̄ entry (i, j) scaled by ``scale``."""
    def scaled(flex, depth_ratio):
        (i, j), factor = scale
        flex[i, j] *= factor
        if i != j:
            flex[j, i] *= factor
        return flex

    rows = drop_ratios(options, SOLID, None if scale is None else scaled)
    return [f"{depth:.1f}  " + "  ".join(f"{kind} {value:.2f}" for kind, value in by_kind.items())
            for depth, by_kind in rows]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--crack-model", default="restrained", choices=tuple(cr.CRACK_MODELS))
    parser.add_argument("--entry", default="FX,MY", help="two of FX, FY, FZ, MX, MY, MZ")
    parser.add_argument("--factor", type=float, default=1.1)
    args = parser.parse_args()
    i, j = (NAMES[k.strip().upper()] for k in args.entry.split(","))
    options = cr.CRACK_MODELS[args.crack_model]
    print(f"{args.crack_model} element, beam drop ÷ solid drop (70 × 41 bar, 45° slot)")
    print("\n".join(ratios(options)))
    print(f"with C̄[{args.entry}] × {args.factor:g}")
    print("\n".join(ratios(options, ((i, j), args.factor))))


if __name__ == "__main__":
    main()
