"""Issue 4: the crack's torsion compliance C̄_MxMx measured on 3D solids, tabulated for the element.

The strip model's torsion compliance (anti-plane strips with the St Venant tractions, modes II and
III, plus the shear-induced mode I of a slant crack) is 11–32% short of the solid's, and the
shortfall is not a strip-level error: per 5 mm of front it is 5% at the centre of a shallow crack
but 50% at the short sides, and it grows with depth at the centre too
(`benchmarks/solid_crack_compliance.py`). The free strips cannot see it: the torque the cracked
faces shed near the short sides (τ_xz) must come back as shear flow through the ligament of every
strip. There is no handbook solution for that redistribution, so the element takes it from the
solid, as Bachschmid, Pennacchi & Tanzi ("Cracked Rotors", Springer 2010, ch. 5) take a round
shaft's crack compliance from 3D FE: R_T = C̄_MxMx(solid) ÷ C̄_MxMx(strip model) on a grid of
width/thickness w/h, relative depth a_r = α/h and slant angle, and `strip_torsion = "solid"` scales
the torsion kernels by it (simulate.crack.TORSION_SOLID_FACTORS_*).

Each case is the compliance benchmark's bar (gmsh, C3D10, CalculiX), h = 41 mm, w = (w/h)·h,
length max(240 mm, 3.4·max(w, h)) so that the crack sits ≥ 1.7 section widths from the clamp and
the rigid end plate, loaded by a unit torque M_x alone, slot removed and kept on one mesh:
C̄_MxMx = θ_x(cracked) − θ_x(intact).

    python benchmarks/torsion_crack_table.py [--ratios 1,1.5,2,3,4] [--depths ...] [--angles 45,0]
        [--mesh-factor 1] [--crack-mesh-factor 1] [--length-factor 1] [--richardson P] [--workdir DIR]

≈ 20–90 s per case on 2 cores (the widest bars are the slowest); solves cached in DIR as JSON.
It prints R_T per (angle, w/h, a_r) and the rows to paste into simulate/crack.py.
"""

import argparse
import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from solid_crack_compliance import _plate_motions, _write_static  # noqa: E402

from simulate.crack import CrackModelOptions, crack_flexibility, MX  # noqa: E402
from simulate.sections import Material  # noqa: E402
from simulate.solid import SolidMesh, _bar_with_slot, require_tools  # noqa: E402

THICKNESS_M = 0.041
RATIOS = (1.0, 1.5, 2.0, 3.0, 4.0)
DEPTHS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)


def bar_length(width_m: float, thickness_m: float, length_factor: float = 1.0) -> float:
    return length_factor * max(0.24, 3.4 * max(width_m, thickness_m))


def solid_torsion_compliance(ratio: float, depth: float, angle_deg: float, workdir: Path,
                             mesh: SolidMesh = SolidMesh(), length_factor: float = 1.0) -> float:
    """C̄_MxMx (rad/(N m)) of the solid bar with a w/h = ``ratio`` section, cracked − intact."""
    h = THICKNESS_M
    w = ratio * h
    length = bar_length(w, h, length_factor)
    material = Material()
    key = dict(ratio=ratio, depth=depth, angle_deg=angle_deg, length_m=length, width_m=w, thickness_m=h,
               mesh=mesh.key(), material=[material.youngs_modulus_pa, material.poisson_ratio])
    tip = "" if math.isclose(mesh.tip_size_m / mesh.size_m, 0.04, rel_tol=1e-9) else f"_tip{mesh.tip_size_m * 1e3:.3f}mm"
    run = f"torsion_r{ratio:g}_a{depth:.3f}_phi{angle_deg:g}_L{length * 1e3:.0f}_{mesh.tag()}{tip}"
    cache = workdir / f"{run}.json"
    saved = json.loads(cache.read_text()) if cache.exists() else {}
    if saved.get("key") == key:
        return float(saved["c_mx_mx"])
    coords, tets, in_bar = _bar_with_slot(length, w, h, depth, mesh, angle_deg)
    theta = {}
    for name, mask in (("cracked", in_bar), ("intact", np.ones_like(in_bar))):
        _write_static(workdir / f"{run}_{name}.inp", coords, tets[mask], material, length, loads=("M_x",))
        env = dict(os.environ, OMP_NUM_THREADS=str(os.cpu_count() or 1))
        proc = subprocess.run(["ccx", "-i", f"{run}_{name}"], cwd=workdir, capture_output=True, text=True,
                              env=env)
        dat = workdir / f"{run}_{name}.dat"
        if proc.returncode != 0 or not dat.exists():
            raise RuntimeError(f"CalculiX failed on {run}_{name}: {(proc.stdout + proc.stderr)[-300:]}")
        n = coords.shape[0]
        theta[name] = float(_plate_motions(dat, n, n + 1)[0, 1])  # θ_x under the unit M_x
        for scratch in (".frd", ".inp"):  # ~10 MB each; the JSON keeps the result
            (workdir / f"{run}_{name}{scratch}").unlink(missing_ok=True)
    value = theta["cracked"] - theta["intact"]
    cache.write_text(json.dumps({"key": key, "c_mx_mx": value, "theta_intact": theta["intact"],
                                 "nodes": int(np.unique(tets).size)}))
    return value


def strip_torsion_compliance(ratio: float, depth: float, angle_deg: float) -> float:
    """The strip model's C̄_MxMx (exact tractions, no torsion factor) for the same section."""
    h = THICKNESS_M
    flex = crack_flexibility(ratio * h, h, depth, Material(), -1, 1, CrackModelOptions(angle_deg=angle_deg))
    return float(flex[MX, MX])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ratios", default=",".join(f"{r:g}" for r in RATIOS))
    parser.add_argument("--depths", default=",".join(f"{d:g}" for d in DEPTHS))
    parser.add_argument("--angles", default="45,0")
    parser.add_argument("--mesh-factor", type=float, default=1.0, help="refine every mesh size")
    parser.add_argument("--crack-mesh-factor", type=float, default=1.0,
                        help="refine the slot's tip and face sizes once more (convergence of shallow cracks)")
    parser.add_argument("--length-factor", type=float, default=1.0)
    parser.add_argument("--richardson", type=float, default=None, metavar="P",
                        help="solve on the slot mesh and on one twice as fine and print the "
                             "extrapolation C₂ + (C₂ − C₁)/(2^P − 1) (P = 1.43 measured, see docs/validation.md)")
    parser.add_argument("--workdir", default="benchmarks/solid_reference/torsion")
    args = parser.parse_args()
    require_tools()
    workdir = Path(args.workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    base = SolidMesh().refined(args.mesh_factor)
    mesh = replace(base, tip_size_m=base.tip_size_m / args.crack_mesh_factor,
                   face_size_m=base.face_size_m / args.crack_mesh_factor)
    ratios = [float(r) for r in args.ratios.split(",")]
    depths = [float(d) for d in args.depths.split(",")]
    for angle in (float(a) for a in args.angles.split(",")):
        how = "" if args.richardson is None else f", extrapolated from slot meshes 1× and 2× (P = {args.richardson:g})"
        print(f"\nslant angle {angle:g}°: R_T = C̄_MxMx solid ÷ strip model (solid C̄ in rad/(N m)){how}", flush=True)
        print(f"{'w/h':>5} " + " ".join(f"{'a_r ' + format(d, 'g'):>18}" for d in depths), flush=True)
        table = []
        for ratio in ratios:
            row, cells = [], []
            for depth in depths:
                solid = solid_torsion_compliance(ratio, depth, angle, workdir, mesh, args.length_factor)
                if args.richardson is not None:
                    finer = replace(mesh, tip_size_m=mesh.tip_size_m / 2, face_size_m=mesh.face_size_m / 2)
                    fine = solid_torsion_compliance(ratio, depth, angle, workdir, finer, args.length_factor)
                    solid = fine + (fine - solid) / (2**args.richardson - 1)
                r_t = solid / strip_torsion_compliance(ratio, depth, angle)
                row.append(r_t)
                cells.append(f"{r_t:.4f} of {solid:.2e}")
            table.append(row)
            print(f"{ratio:>5g} " + " ".join(f"{c:>18}" for c in cells), flush=True)
        print(f"rows for simulate/crack.py (w/h {ratios}, a_r {depths}):")
        print("np.array([" + ",\n          ".join("[" + ", ".join(f"{v:.4f}" for v in row) + "]" for row in table)
              + "])")


if __name__ == "__main__":
    main()
