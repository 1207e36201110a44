"""Issue 4, x–y bending: is the crack element's excess (beam drop / solid drop 1.15, 1.27 at a/h 0.3,
0.4 on the 70 × 41 bar; 1.04 at 0.4 on 100 × 25) the strip model's free strip rotation under M_z?

Under M_z each strip of the front carries N(y) ∝ y, and the pin-loaded strip factor F₁ lets it
rotate freely about the width axis; the rest of the bar resists that antisymmetric rotation
pattern. Line-spring-type estimate: per unit width the strip's (N, m) compliance C (modes I + II
from F₁, F₂, F_II, as the element's kernels) is condensed with the rotational compliance of the two
half-bars for ψ_x = g·y at the crack, from a plate strip (Kirchhoff: closed form; Mindlin: 1D FE
in x of the fields g, p, f of ψ_x = g(x)y, ψ_y = p(x), w = f(x)y, checked against the closed form):
C̄_MZMZ's mode-I+II part × (1 − C_Nm²/((C_mm + 2c_side)·C_NN)). Result: it over-corrects (to
0.64–0.81 at 0.4); see the note of issue 4.

``solid3d`` takes c_side from 3D elasticity instead of a plate theory (w/h = 1.7 is no plate): a
C3D10 half-bar (gmsh + CalculiX, 5 section sizes long, clamped at the far end) loaded on its end
face by the self-equilibrated traction t_x = m(y)·12z/h³ of the strip moments m(y) = y (consistent
nodal forces, degree-4 face quadrature); c_side = work / ∫m² dy, on two meshes. It is only 11%
softer than the Mindlin plate and still over-corrects (2026-12-17, seventh session): the strip
rotation restraint is not what makes the element too soft under M_z.

``table`` prints the dimensionless F(w/h) = c_side·E h³/w of the 3D half-bar that
simulate/crack.py carries as ROTATION_RESTRAINT_F (the "restrained" crack model; ≈ 1 min a ratio).

    python benchmarks/xy_rotation_restraint.py [mindlin|kirchhoff|solid3d|table]
"""

import argparse
import json
import math
import sys
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

import simulate.crack as cr
from simulate.validation import BarCase, bar_beam_modes, first_of_each_kind

def side_compliance(w, h, E, nu, L=0.2, n=600, kappa=5 / 6, kirchhoff=False):
    """Rotation compliance (per unit width) of a half strip x in [0,L], width w, thickness h, for the
    edge rotation pattern psi_x = g0*y at x=0 (Mindlin plate, fields g, p, f; 1D FE, linear
    elements, one-point rule on the shear-type terms)."""
    D = E * h**3 / (12 * (1 - nu**2)); G = E / (2 * (1 + nu)); S = kappa * G * h
    if kirchhoff: S *= 1e6
    J = w**3 / 12
    le = L / n
    ndof = 3 * (n + 1)
    K = np.zeros((ndof, ndof))
    # B rows at midpoint: [g', g, p', p, f', f] in terms of element dofs (g1,p1,f1,g2,p2,f2)
    for e in range(n):
        idx = np.array([3*e, 3*e+1, 3*e+2, 3*e+3, 3*e+4, 3*e+5])
        def d(i):  # derivative row of field i
            r = np.zeros(6); r[i] = -1/le; r[3+i] = 1/le; return r
        def v(i):
            r = np.zeros(6); r[i] = 0.5; r[3+i] = 0.5; return r
        g_, p_, f_ = 0, 1, 2
        ke = D * J * np.outer(d(g_), d(g_)) * le
        b = v(g_) + d(p_); ke += D * (1 - nu) / 2 * w * np.outer(b, b) * le
        b = d(f_) + v(g_); ke += S * J * np.outer(b, b) * le
        b = v(f_) + v(p_); ke += S * w * np.outer(b, b) * le
        K[np.ix_(idx, idx)] += ke
    # impose g(0)=1: partition
    fixed = [0]; free = [i for i in range(ndof) if i not in fixed]
    Kff = K[np.ix_(free, free)]; Kfc = K[np.ix_(free, fixed)]
    u = np.zeros(ndof); u[0] = 1.0
    u[free] = -np.linalg.solve(Kff, Kfc[:, 0])
    k_star = u @ K @ u  # = 2U for g0 = 1
    return J / k_star



def solid_side_compliance(w, h, E, nu, refine=1.0, workdir="runs/xy_restraint"):
    """c_side of a C3D10 half-bar (3D elasticity) for the strip-moment pattern m(y) = y at its end."""
    import os
    import subprocess

    import gmsh

    from simulate.solid import c3d10_mesh

    lx, size, fine = 5 * max(w, h), min(w, h) / 4 / refine, min(w, h) / 12 / refine
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addBox(0, -w / 2, -h / 2, lx, w, h)
        gmsh.model.occ.synchronize()
        field = gmsh.model.mesh.field
        field.add("MathEval", 1)  # fine at the loaded end, coarse beyond two thicknesses
        field.setString(1, "F", f"{fine} + ({size} - {fine}) * Min(1, x / {2 * h})")
        field.setAsBackgroundMesh(1)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.model.mesh.generate(3)
        coords, (tets,) = c3d10_mesh()
    finally:
        gmsh.finalize()
    # C3D10 faces: corners, then the mid-edge nodes of edges (c0-c1, c1-c2, c2-c0)
    faces = [((0, 1, 2), (4, 5, 6)), ((0, 3, 1), (7, 8, 4)), ((1, 3, 2), (8, 9, 5)), ((2, 3, 0), (9, 7, 6))]
    a, b, wa, wb = 0.445948490915965, 0.091576213509771, 0.223381589678011, 0.109951743655322
    rule = [(a, a, wa), (a, 1 - 2 * a, wa), (1 - 2 * a, a, wa), (b, b, wb), (b, 1 - 2 * b, wb), (1 - 2 * b, b, wb)]
    loads = {}
    for t in tets:
        for corner, mid in faces:
            face = [t[i] for i in corner] + [t[i] for i in mid]
            if np.any(np.abs(coords[face, 0]) > 1e-12):
                continue
            p = coords[face][:, 1:]
            area = 0.5 * abs((p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[2, 0] - p[0, 0]) * (p[1, 1] - p[0, 1]))
            for l1, l2, wq in rule:
                l3 = 1 - l1 - l2
                shape = np.array([l1 * (2 * l1 - 1), l2 * (2 * l2 - 1), l3 * (2 * l3 - 1),
                                  4 * l1 * l2, 4 * l2 * l3, 4 * l3 * l1])
                y, z = shape @ p
                for n, v in zip(face, shape):
                    loads[n] = loads.get(n, 0.0) + wq * area * v * y * 12 * z / h**3
    os.makedirs(workdir, exist_ok=True)
    used = np.unique(tets)
    with open(f"{workdir}/half_bar.inp", "w") as f:
        f.write("*NODE\n" + "".join(f"{i + 1},{coords[i, 0]:.12g},{coords[i, 1]:.12g},{coords[i, 2]:.12g}\n"
                                    for i in used))
        f.write("*ELEMENT, TYPE=C3D10, ELSET=S\n"
                + "".join(f"{k}," + ",".join(str(n + 1) for n in t) + "\n" for k, t in enumerate(tets, 1)))
        f.write("*NSET, NSET=FAR\n" + "".join(f"{i + 1}\n" for i in used if coords[i, 0] > lx - 1e-12))
        f.write("*NSET, NSET=END\n" + "".join(f"{n + 1}\n" for n in loads))
        f.write(f"*MATERIAL, NAME=M\n*ELASTIC\n{E},{nu}\n*SOLID SECTION, ELSET=S, MATERIAL=M\n"
                "*BOUNDARY\nFAR,1,3\n*STEP\n*STATIC\n*CLOAD\n")
        f.write("".join(f"{n + 1},1,{v:.10e}\n" for n, v in loads.items()))  # ccx: ≤ 20 characters a field
        f.write("*NODE PRINT, NSET=END\nU\n*END STEP\n")
    subprocess.run(["ccx", "-i", "half_bar"], cwd=workdir, capture_output=True, check=True,
                   env=dict(os.environ, OMP_NUM_THREADS=str(os.cpu_count() or 1)))
    text = open(f"{workdir}/half_bar.dat").read().split("displacements")[1]
    u = {int(r[0]) - 1: float(r[1]) for r in (line.split() for line in text.splitlines()[1:])
         if len(r) == 4 and r[0].isdigit()}
    return sum(v * u[n] for n, v in loads.items()) / (w**3 / 12), int(used.size)


orig = cr.crack_flexibility

def strip_c(h, depth_ratio, mat, sf=-1, sl=1, angle=45.0, n=60):
    """Per-unit-width 2x2 compliance of the strip for (N, m), modes I+II (pin-loaded SENT)."""
    phi = math.radians(angle); c, s_ = math.cos(phi), math.sin(phi); sig = sf * sl
    e_p = mat.youngs_modulus_pa / (1 - mat.poisson_ratio**2)
    alpha = depth_ratio * h
    aq, aw = np.polynomial.legendre.leggauss(n); aq = (aq + 1) * alpha / 2; aw = aw * alpha / 2
    C = np.zeros((2, 2))
    for a, wa in zip(aq, aw):
        s = a * c / h
        f1, f2, fii = (float(cr.CORRECTIONS[k](s)) for k in ("1", "2", "II"))
        r = math.sqrt(math.pi * a)
        kI = np.array([c * c / h * f1, 6 * c * c * sf / h**2 * f2]) * r
        kII = np.array([-sig * c * s_ / h * fii, -6 * sig * c * s_ * sf / h**2 * fii]) * r
        C += 2 / e_p * wa * (np.outer(kI, kI) + np.outer(kII, kII))
    return C

MODE = sys.argv[1] if len(sys.argv) > 1 else "mindlin"

def patched(w, h, depth_ratio, material, mouth_sign=-1, lean_sign=1, options=cr.CrackModelOptions()):
    flex = orig(w, h, depth_ratio, material, mouth_sign, lean_sign, options)
    if depth_ratio <= 0: return flex
    C = strip_c(h, depth_ratio, material, mouth_sign, lean_sign, options.angle_deg)
    nu, E = material.poisson_ratio, material.youngs_modulus_pa
    if MODE == "kirchhoff":
        c_side = w * (1 - nu**2) / (E * h**3 * math.sqrt((1 - nu) / 6))  # closed form, λ² = 24(1−ν)/w²
    elif MODE == "solid3d":
        c_side = SOLID_SIDE[(w, h)]
    else:
        c_side = side_compliance(w, h, E, nu)
    fac = 1.0 - C[0, 1]**2 / (C[1, 1] + 2 * c_side) / C[0, 0]
    iz = h * w**3 / 12
    free = (h / iz)**2 * w**3 / 12 * C[0, 0]
    flex = flex.copy()
    flex[cr.MZ, cr.MZ] -= free * (1 - fac)
    patched.last = (fac, free / orig(w, h, depth_ratio, material, mouth_sign, lean_sign, options)[cr.MZ, cr.MZ])
    return flex

SOLID_SIDE = {}


def print_table():
    from simulate.crack import ROTATION_RESTRAINT_F, ROTATION_RESTRAINT_RATIOS

    h, e_mod = 0.04, 210e9
    values = []
    print("w/h     F (3D half-bar)   table   nodes")
    for r, tab in zip(ROTATION_RESTRAINT_RATIOS, ROTATION_RESTRAINT_F):
        c, n = solid_side_compliance(r * h, h, e_mod, 0.3)
        values.append(c * e_mod * h**3 / (r * h))
        print(f"{r:5.2f}   {values[-1]:.4f}            {tab:.4f}  {n}", flush=True)
    print("ROTATION_RESTRAINT_F = np.array([" + ", ".join(f"{v:.4f}" for v in values) + "])")


def main():
    if MODE == "table":
        return print_table()
    cr.crack_flexibility = patched
    if MODE == "solid3d":
        for w, h in ((0.070, 0.041), (0.100, 0.025)):
            coarse, n1 = solid_side_compliance(w, h, 210e9, 0.3)
            fine, n2 = solid_side_compliance(w, h, 210e9, 0.3, refine=1.5)
            SOLID_SIDE[(w, h)] = fine
            print(f"{w * 1e3:g}x{h * 1e3:g}: c_side 3D {coarse:.4e} ({n1} nodes) → {fine:.4e} ({n2} nodes); "
                  f"Mindlin {side_compliance(w, h, 210e9, 0.3):.4e}, Kirchhoff "
                  f"{w * (1 - 0.09) / (210e9 * h**3 * math.sqrt(0.7 / 6)):.4e}")
    for tag, (w, h, fname) in {"70x41": (0.070, 0.041, "validate_bar_exact_mesh1.json"),
                               "100x25": (0.100, 0.025, "validate_bar100x25_exact_mesh1.json")}.items():
        solid = json.load(open(Path(__file__).parent / "solid_reference" / fname))
        case = BarCase(width_m=w, thickness_m=h)
        base = first_of_each_kind(*bar_beam_modes(case, 0.0))
        for row in solid["rows"]:
            d = row["depth_ratio"]
            if d == 0: continue
            b = first_of_each_kind(*bar_beam_modes(case, d))
            for m in row["modes"]:
                if m["kind"] != "bending_xy": continue
                drop = 100 * (1 - b["bending_xy"] / base["bending_xy"])
                print(tag, d, "fac %.3f" % patched.last[0], "I-share %.3f" % patched.last[1],
                      "old ratio %.3f" % (m["beam_drop_pct"] / m["solid_drop_pct"]),
                      "new ratio %.3f" % (drop / m["solid_drop_pct"]))


if __name__ == "__main__":
    # --help prints the docstring instead of starting the study; MODE above reads the same argument
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mode", nargs="?", default="mindlin", choices=("mindlin", "kirchhoff", "solid3d", "table"))
    p.parse_args()
    main()
