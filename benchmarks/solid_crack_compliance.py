"""Issue 4: the crack's added flexibility C̄ measured directly on the solid, entry by entry.

The modal comparison (`crankcrack validate-crack`) sees C̄ only through frequency drops, each a
mix of entries. Here a slotted bar (the same gmsh geometry and C3D10 mesh as the modal check)
is clamped at x = 0 and loaded at x = L through a rigid end plate (CalculiX *RIGID BODY) by unit
F_x, M_x, M_y and M_z, once with the slot's material removed and once with it kept, on the same
mesh. These four end loads reach the crack section unchanged (no lever arm), so the difference
of the end-plate compliances is the solid's C̄ on (F_x, M_x, M_y, M_z): the crack's own
flexibility, free of the mesh error of the uncracked bar and of the clamp's and plate's end
effects (both models carry them alike). It is printed beside the crack element's C̄ (every
crack model) as a ratio element ÷ solid, per entry.

Sign conventions: the solid's end loads are in global axes at the free end x = L; the element's
C̄ is in its crack frame with the loads at the cracked end (physics.md §3.7). Diagonal entries
agree whatever the convention; for the couplings the magnitude is compared and the sign printed.

    python benchmarks/solid_crack_compliance.py [--depths 0.2,0.4] [--angles 45,0] [--workdir DIR]

≈ 1 minute per (depth, angle) on 2 cores; the solves are cached in DIR as JSON.
"""

import argparse
import json
import math
import os
import re
import subprocess
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.crack import CRACK_MODELS, crack_flexibility, crack_flexibility_along_front, torsion_stresses
from simulate.sections import Material
from simulate.solid import SolidMesh, _bar_with_slot, require_tools

LOADS = ("F_x", "M_x", "M_y", "M_z")
C_BAR_INDEX = {"F_x": 0, "M_x": 3, "M_y": 4, "M_z": 5}  # crack-frame order (F_x, F_y, F_z, M_x, M_y, M_z)


def _write_static(path: Path, coords, tets, material: Material, length_m: float, faces=(), loads=LOADS) -> None:
    """C3D10 bar, clamped at x = 0, a rigid end plate at x = L loaded by one unit load per step
    (``loads``, a subset of LOADS in order); the displacements of the end plate and of the nodes
    ``faces`` (the slot's faces) printed."""
    used = np.unique(tets)
    n_max = int(coords.shape[0])
    ref, rot = n_max + 1, n_max + 2  # the plate's reference and rotation nodes (1-based)
    fixed = [int(i) for i in used if coords[i, 0] < 1e-9]
    loaded = [int(i) for i in used if coords[i, 0] > length_m - 1e-9]
    with open(path, "w") as f:
        f.write("*HEADING\ncrankcrack crack compliance\n*NODE\n")
        for i in used:
            x, y, z = coords[i]
            f.write(f"{i + 1},{x:.12g},{y:.12g},{z:.12g}\n")
        f.write(f"{ref},{length_m:.12g},0,0\n{rot},{length_m:.12g},0,0\n")
        f.write("*ELEMENT, TYPE=C3D10, ELSET=SOLID\n")
        for k, t in enumerate(tets, start=1):
            f.write(f"{k}," + ",".join(str(n + 1) for n in t) + "\n")
        sets = [("FIXED", fixed), ("LOADED", loaded), ("PLATE", [ref - 1, rot - 1])]
        if len(faces):
            sets.append(("SLOT", [int(i) for i in faces]))
        for name, nodes in sets:
            f.write(f"*NSET, NSET={name}\n")
            for i in range(0, len(nodes), 12):
                f.write(",".join(str(n + 1) for n in nodes[i:i + 12]) + "\n")
        f.write(f"*MATERIAL, NAME=STEEL\n*ELASTIC\n{material.youngs_modulus_pa:.8g},{material.poisson_ratio}\n"
                f"*SOLID SECTION, ELSET=SOLID, MATERIAL=STEEL\n"
                f"*RIGID BODY, NSET=LOADED, REF NODE={ref}, ROT NODE={rot}\n"
                "*BOUNDARY\nFIXED,1,3\n")
        where = dict(zip(LOADS, ((ref, 1), (rot, 1), (rot, 2), (rot, 3))))  # F_x, M_x, M_y, M_z
        for node, dof in (where[load] for load in loads):
            f.write(f"*STEP\n*STATIC\n*CLOAD, OP=NEW\n{node},{dof},1.0\n*NODE PRINT, NSET=PLATE\nU\n"
                    + ("*NODE PRINT, NSET=SLOT\nU\n" if len(faces) else "") + "*END STEP\n")


def _printed(dat: Path, nset: str) -> list[dict[int, list[float]]]:
    """Per step, node (0-based) → (u_x, u_y, u_z) of the set ``nset`` printed in the .dat file."""
    out = []
    for block in re.split(rf"displacements \(vx,vy,vz\) for set {nset}\b", dat.read_text())[1:]:
        rows = {}
        for r in (line.split() for line in block.splitlines()[1:]):
            if len(r) != 4 or not r[0].isdigit():
                if rows:
                    break
                continue
            rows[int(r[0]) - 1] = [float(v) for v in r[1:4]]
        out.append(rows)
    return out


def _plate_motions(dat: Path, ref: int, rot: int) -> np.ndarray:
    """(step, [u_x, θ_x, θ_y, θ_z]) of the end plate from the .dat file (ref, rot 0-based)."""
    return np.array([[rows[ref][0], *rows[rot]] for rows in _printed(dat, "PLATE")])


Y_BINS = 14  # equal bins of the front for the work densities


def _section_stress(load: str, y, z, width_m, thickness_m) -> tuple:
    """(σ_xx, τ_xy, τ_xz) of the uncracked bar under a unit ``load`` (beam theory, physics.md §3.3;
    St Venant torsion), at section points (y, z)."""
    w, h = width_m, thickness_m
    zero = np.zeros_like(y)
    if load == "F_x":
        return zero + 1 / (w * h), zero, zero
    if load == "M_y":
        return z / (w * h**3 / 12), zero, zero
    if load == "M_z":
        return -y / (h * w**3 / 12), zero, zero
    txy, txz = torsion_stresses(y, z, w, h)
    return zero, txy, txz


def crack_face_work(coords, disp_steps, depth, angle_deg, length_m, width_m, thickness_m, slot_width_m):
    """C̄_kl = ∫ t⁰_k · [u]_l dA over the crack plane, split along the front and by component.

    t⁰_k = σ⁰_k n is the uncracked traction of unit load k on the crack plane, [u]_l = u₊ − u₋ the
    jump of the faces under load l (+ the side n points to): Betti between the uncracked field and
    the crack's perturbation field. Returns work[k, l, component, y-bin] with components (normal,
    along the front, in-plane across the front = the element's modes I, III, II) and the bin edges.
    """
    from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

    phi = math.radians(angle_deg)
    alpha = depth * thickness_m
    mouth = np.array([length_m / 2, 0.0, -thickness_m / 2])
    e_depth = np.array([math.sin(phi), 0.0, math.cos(phi)])
    normal = np.array([math.cos(phi), 0.0, -math.sin(phi)])
    nodes = np.array(sorted(disp_steps[0]))
    rel = coords[nodes] - mouth
    zeta, side, y = rel @ e_depth, rel @ normal, coords[nodes, 1]
    keep = (np.abs(side) > 0.45 * slot_width_m) & (zeta < alpha + 0.5 * slot_width_m)
    y_grid = np.linspace(-width_m / 2, width_m / 2, 8 * Y_BINS + 1)
    z_grid = np.linspace(0.0, alpha, 161)
    yy, zz = np.meshgrid(y_grid, z_grid, indexing="ij")
    # uncracked tractions on the crack plane (section coordinates of each grid point)
    z_sec = -thickness_m / 2 + zz * math.cos(phi)
    tractions = []
    for load in LOADS:
        sxx, txy, txz = _section_stress(load, yy, z_sec, width_m, thickness_m)
        tractions.append(np.stack([sxx * normal[0] + txz * normal[2], txy * normal[0], txz * normal[0]], -1))
    jumps = []
    for rows in disp_steps:
        u = np.array([rows[n] for n in nodes])
        per_face = []
        for mask in (keep & (side > 0), keep & (side < 0)):
            pts = np.column_stack([y[mask], zeta[mask]])
            lin, near = LinearNDInterpolator(pts, u[mask]), NearestNDInterpolator(pts, u[mask])
            q = np.column_stack([yy.ravel(), zz.ravel()])
            val = lin(q)
            bad = np.isnan(val[:, 0])
            val[bad] = near(q[bad])
            per_face.append(val.reshape(yy.shape + (3,)))
        jumps.append(per_face[0] - per_face[1])
    across = e_depth  # in the crack plane, normal to the front
    front = np.array([0.0, 1.0, 0.0])
    edges = np.linspace(-width_m / 2, width_m / 2, Y_BINS + 1)
    work = np.zeros((4, 4, 3, Y_BINS))
    for k in range(4):
        for l in range(4):
            for c, axis in enumerate((normal, front, across)):
                dens = (tractions[k] @ axis) * (jumps[l] @ axis)  # (n_y, n_z)
                along = np.trapezoid(dens, z_grid, axis=1)  # per metre of front
                for b in range(Y_BINS):
                    sel = slice(8 * b, 8 * b + 9)
                    work[k, l, c, b] = np.trapezoid(along[sel], y_grid[sel])
    return work, edges


def solid_compliance(depth: float, angle_deg: float, workdir: Path, length_m: float = 0.24,
                     width_m: float = 0.07, thickness_m: float = 0.041,
                     mesh: SolidMesh = SolidMesh()) -> tuple[np.ndarray, np.ndarray]:
    """The solid's C̄ on (F_x, M_x, M_y, M_z), 4×4, from cracked − intact end-plate compliances,
    and its crack-face work split (:func:`crack_face_work`)."""
    material = Material()
    key = dict(depth=depth, angle_deg=angle_deg, length_m=length_m, width_m=width_m, thickness_m=thickness_m,
               mesh=mesh.key(), material=[material.youngs_modulus_pa, material.poisson_ratio], bins=Y_BINS)
    cache = workdir / f"compliance_a{depth:.3f}_phi{angle_deg:g}_L{length_m * 1e3:g}_{mesh.tag()}.json"
    saved = json.loads(cache.read_text()) if cache.exists() else {}
    if saved.get("key") == key:
        return np.array(saved["c_bar"]), np.array(saved["face_work"])
    coords, tets, in_bar = _bar_with_slot(length_m, width_m, thickness_m, depth, mesh, angle_deg)
    faces = np.intersect1d(np.unique(tets[in_bar]), np.unique(tets[~in_bar]))
    compliance = {}
    for name, mask in (("cracked", in_bar), ("intact", np.ones_like(in_bar))):
        run = f"compliance_a{depth:.3f}_phi{angle_deg:g}_{name}"
        _write_static(workdir / f"{run}.inp", coords, tets[mask], material, length_m,
                      faces if name == "cracked" else ())
        env = dict(os.environ, OMP_NUM_THREADS=str(os.cpu_count() or 1))
        proc = subprocess.run(["ccx", "-i", run], cwd=workdir, capture_output=True, text=True, env=env)
        dat = workdir / f"{run}.dat"
        if proc.returncode != 0 or not dat.exists():
            raise RuntimeError(f"CalculiX failed on {run}: {(proc.stdout + proc.stderr)[-300:]}")
        n_max = coords.shape[0]
        compliance[name] = _plate_motions(dat, n_max, n_max + 1).T  # column j: response to load j
        if name == "cracked":
            work, _ = crack_face_work(coords, _printed(dat, "SLOT"), depth, angle_deg, length_m, width_m,
                                      thickness_m, mesh.slot_width_m)
    c_bar = compliance["cracked"] - compliance["intact"]
    c_bar = 0.5 * (c_bar + c_bar.T)  # Maxwell–Betti: symmetric up to the solver's rounding
    cache.write_text(json.dumps({"key": key, "c_bar": c_bar.tolist(), "face_work": work.tolist(),
                                 "intact": compliance["intact"].tolist()}))
    return c_bar, work


def element_compliance(depth: float, angle_deg: float, model: str, width_m=0.07, thickness_m=0.041) -> np.ndarray:
    from dataclasses import replace

    options = replace(CRACK_MODELS[model], angle_deg=angle_deg)
    full = crack_flexibility(width_m, thickness_m, depth, Material(), -1, 1, options)
    idx = [C_BAR_INDEX[k] for k in LOADS]
    return full[np.ix_(idx, idx)]


def element_along_front(depth: float, angle_deg: float, model: str, edges: np.ndarray,
                        width_m=0.07, thickness_m=0.041) -> np.ndarray:
    """The element's C̄ per (load k, load l, component, y-bin), components ordered as the solid's
    (normal = mode I, along the front = mode III, across = mode II)."""
    from dataclasses import replace

    options = replace(CRACK_MODELS[model], angle_deg=angle_deg)
    y, density = crack_flexibility_along_front(width_m, thickness_m, depth, Material(), -1, 1, options,
                                               n_width=280)
    weights = np.polynomial.legendre.leggauss(280)[1] * width_m / 2
    idx = [C_BAR_INDEX[k] for k in LOADS]
    out = np.zeros((4, 4, 3, edges.size - 1))
    for c, mode in enumerate((0, 2, 1)):
        for b in range(edges.size - 1):
            sel = (y >= edges[b]) & (y < edges[b + 1])
            block = np.einsum("y,ykl->kl", weights[sel], density[mode][sel])
            out[:, :, c, b] = block[np.ix_(idx, idx)]
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--depths", default="0.1,0.2,0.3,0.4")
    parser.add_argument("--angles", default="45,0")
    parser.add_argument("--mesh-factor", type=float, default=1.0)
    parser.add_argument("--workdir", default="benchmarks/solid_reference/compliance")
    args = parser.parse_args()
    require_tools()
    workdir = Path(args.workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    mesh = SolidMesh().refined(args.mesh_factor)
    pairs = [(i, j) for i in range(4) for j in range(i, 4)]
    depths = [float(d) for d in args.depths.split(",")]
    for angle in (float(a) for a in args.angles.split(",")):
        models = ("exact", "restrained", "default", "linearized") if angle in (0.0, 45.0) else ("linearized",)
        print(f"\nslant angle {angle:g}°: element C̄ ÷ solid C̄ (crack model {' | '.join(models)}); "
              "solid C̄ in m/N, rad/(N m), 1/N")
        print(f"{'a/h':>5} " + " ".join(f"{LOADS[i] + '·' + LOADS[j]:>24}" for i, j in pairs))
        works = {}
        for depth in depths:
            solid, works[depth] = solid_compliance(depth, angle, workdir, mesh=mesh)
            element = {m: element_compliance(depth, angle, m) for m in models}  # once per model, not per cell
            cells = []
            for i, j in pairs:
                s = solid[i, j]
                if i != j and abs(s) < 1e-3 * math.sqrt(abs(solid[i, i] * solid[j, j])):
                    cells.append(f"{'(' + format(s, '.2e') + ' ≈ 0)':>24}")
                    continue
                ratios = " | ".join(f"{element[m][i, j] / s:+.2f}" for m in models)
                cells.append(f"{ratios + ' of ' + format(s, '.2e'):>24}")
            print(f"{depth:>5.2f} " + " ".join(cells))
            face = works[depth].sum(axis=(2, 3))
            print(f"{'':>5} crack-face work ÷ end-plate C̄ (diagonal, the measurement's own check): "
                  + "  ".join(f"{LOADS[i]} {face[i, i] / solid[i, i]:.3f}" for i in range(4)))
        edges = np.linspace(-0.035, 0.035, Y_BINS + 1)
        for load in ("M_x", "M_z", "F_x"):
            i = LOADS.index(load)
            print(f"\n{angle:g}°, C̄ {load}·{load} by component (solid crack-face work | exact element, free strips): "
                  "normal (mode I), along the front (III), across the front (II); then element ÷ solid "
                  f"per {70 / Y_BINS:g} mm of front, from the side y = −35 mm to the centre")
            for depth in depths:
                sw = works[depth][i, i]
                ew = element_along_front(depth, angle, "exact", edges)[i, i]
                comps = "  ".join(f"{name} {sw[c].sum():.2e} | {ew[c].sum():.2e}"
                                  for c, name in enumerate(("I", "III", "II")))
                half = Y_BINS // 2
                sol_bins = 0.5 * (sw.sum(0)[:half] + sw.sum(0)[::-1][:half])  # mirror halves averaged
                el_bins = 0.5 * (ew.sum(0)[:half] + ew.sum(0)[::-1][:half])
                per_bin = " ".join(f"{e / s_:.2f}" for e, s_ in zip(el_bins, sol_bins))
                print(f"{depth:>5.2f}  {comps}   per bin: {per_bin}")


if __name__ == "__main__":
    main()
