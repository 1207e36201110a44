"""Which cracks never open? Switches per cycle over speed × peak pressure (issue 7 study).

1.5% of the cracked samples of the 30 dB acceptance set never switch in any analysed cycle, all
above 2,100 rpm (`benchmarks/model_metrics.py`, last line): their spectrum is the healthy
engine's, and no method can find or size them. This maps where that happens, on the protocol's
nominal engine (identical cylinders at the nominal peak angle, every tolerance 1, no misfire),
with the generator's solver and settings: the switches per engine cycle of a crack of depth
``--depth`` at each web, speed and peak cylinder pressure (2 = a crack that opens and closes once
a cycle, hundreds = chatter, 0 = never opens).

``--threshold``: instead, per web and depth, the peak pressure p* below which the crack never
opens (bisection to ~0.03 MPa) at three speeds, and p*/(rpm/2100)² — constant if an Ω² load
(centrifugal and reciprocating inertia) holds the crack shut against the gas force, which grows
with p.

    OMP_NUM_THREADS=1 python benchmarks/crack_opening_map.py [--webs 5,7,14,16,23,25,32,34] [--depth 0.3]
    OMP_NUM_THREADS=1 python benchmarks/crack_opening_map.py --threshold [--webs 7,14] [--depths 0.05,0.3,0.5]

Result (docs/classifier.md, "Cracks that never open"; 2 min): webs 7, 14, 25, 32 never open below
p* ≈ 2.6–2.8 MPa × (rpm/2100)² (p*/(rpm/2100)² 2.64 / 2.60 / 2.51 at 2,100 / 2,550 / 3,000 rpm for
web 7; the same to the digit at a/h 0.05, 0.3 and 0.5: whether a crack opens is decided in the
closed state, which does not depend on the depth); webs 5 and 34 open down to 3 MPa up to
2,400 rpm; webs 16 and 23 open at every point of the map.
"""

import argparse
from dataclasses import replace
from pathlib import Path

from simulate.generate import sample_lines
from simulate.protocol import band_lines, draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[1]
RPMS = (1500, 1800, 2100, 2400, 2700, 3000)
PRESSURES_MPA = (3.0, 4.0, 5.0, 6.0, 7.0)


def nominal_draw(config, element: int, depth: float, rpm: float, peak_mpa: float):
    """A cracked draw of the protocol's nominal engine at one operating point."""
    base = draw_sample(config, 0)
    return replace(base, cracked=True, element=element, web_index=list(config.webs).index(element),
                   depth_ratio=depth, rpm=rpm, rpm_measured=rpm, peak_pressure_pa=peak_mpa * 1e6,
                   cylinder_peak_pressure_pa=(peak_mpa * 1e6,) * len(base.cylinder_peak_pressure_pa),
                   cylinder_peak_angle_deg=(config.engine.peak_pressure_angle_deg,) * len(base.cylinder_peak_angle_deg),
                   weak_cylinder=0, misfire_cylinder=0,
                   bearing_stiffness_factors=(1.0,) * len(base.bearing_stiffness_factors), damping_factor=1.0,
                   dashpot_factor=1.0, section_factors=((1.0, 1.0, 1.0),) * len(base.section_factors))


def switches_per_cycle(config, draw) -> float:
    """Switches per engine cycle of the analysed cycles, as the generator simulates the draw."""
    n = band_lines(config.half_orders, config.max_hz, draw.rpm, config.min_half_orders)
    r = sample_lines(config, sample_case(config, draw), n)[0]
    return r.switch_times_s.size / max(int(r.cycles_simulated), 1)


def opening_pressure(config, element: int, depth: float, rpm: float, lo: float = 2.5, hi: float = 9.0,
                     steps: int = 8) -> float:
    """The peak pressure (MPa) below which the crack never opens, by bisection on [lo, hi]
    (the combustion model's calibration fails below ~2.5 MPa); ``lo`` itself if it opens even there."""
    if switches_per_cycle(config, nominal_draw(config, element, depth, rpm, lo)) > 0:
        return lo
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if switches_per_cycle(config, nominal_draw(config, element, depth, rpm, mid)) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_intact_snr30.toml"))
    p.add_argument("--webs", default=None, help="comma-separated web elements (default: the protocol's)")
    p.add_argument("--depth", type=float, default=0.3)
    p.add_argument("--threshold", action="store_true", help="the opening pressure p* instead of the map")
    p.add_argument("--depths", default="0.05,0.3,0.5", help="with --threshold")
    args = p.parse_args()
    config = load_config(args.config)
    webs = [int(w) for w in args.webs.split(",")] if args.webs else list(config.webs)
    if args.threshold:
        for element in webs:
            for depth in (float(d) for d in args.depths.split(",")):
                out = [(rpm, opening_pressure(config, element, depth, rpm)) for rpm in (2100, 2550, 3000)]
                print(f"web {element:2d} a/h {depth:.2f}: p* " + ", ".join(("≤ " if q == 2.5 else "") + f"{q:.2f} MPa at {r}"
                                                                        for r, q in out)
                      + "; p*/(rpm/2100)² " + ", ".join(f"{q / (r / 2100) ** 2:.2f}" for r, q in out), flush=True)
        return
    for element in webs:
        print(f"web {element}, a/h {args.depth}: switches per cycle; rows rpm, columns peak pressure "
              + " / ".join(f"{q:g}" for q in PRESSURES_MPA) + " MPa")
        for rpm in RPMS:
            row = [switches_per_cycle(config, nominal_draw(config, element, args.depth, rpm, q)) for q in PRESSURES_MPA]
            print(f"  {rpm:5d}: " + "  ".join(f"{x:7.1f}" for x in row), flush=True)


if __name__ == "__main__":
    main()
