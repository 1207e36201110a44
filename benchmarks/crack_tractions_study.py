"""Study (issue 4, work in progress): crack flexibility with the true torsion and shear tractions.

The paper's crack element (physics.md §3.3–3.5) loads every strip of the crack front with the
beam-theory stress *at the mouth*, uniform over the crack depth. The solid check
(`crankcrack validate-crack`) shows its torsion compliance about 2.5× too large. This study builds
the Gram matrix C̄ = (2/E') ∫∫ Σ_M m_M K_M K_Mᵀ da dy with, for the loads F_y, F_z, M_x:

* crack-face tractions from the exact St Venant torsion field (Prandtl series) and parabolic shear
  (F_y across the width, F_z through the depth), resolved on the 45° plane as in §3.4;
* SIFs K = F_M(s)·(2/√(πa))∫p/√(1−x²/a²)dx: the half-space anti-plane kernel (exact by
  reflection) scaled by the strip's uniform-load factor — what `CrackModelOptions(tractions="exact")`
  ships (simulate.crack.crack_flexibility_exact); variant "exact strip (FE)" replaces the mode-III
  part by an FE solution of the anti-plane edge-cracked strip, variant "mouth" keeps the mouth
  value through the depth;

and, in variant "shear+torsion", the paper's kernels unchanged for F_x, M_y, M_z (whose depth
profiles the strip solutions already treat exactly); variant "all" uses the new tractions for
every load. It prints beam-drop ÷ solid-drop ratios against the committed CalculiX results
(benchmarks/solid_reference). Not yet good enough to become the default: see the output.

    python benchmarks/crack_tractions_study.py
"""

import argparse
import json
import math
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

import simulate.crack as crack
from simulate.crack import FX, FY, FZ, MX, MY, MZ, correction_f1, correction_f2, correction_fii, correction_fiii
from simulate.sections import st_venant_beta
from simulate.validation import BarCase, bar_beam_modes, first_of_each_kind

REFERENCE = Path(__file__).resolve().parent / "solid_reference" / "validate_bar_exact_mesh1.json"
ODD = np.arange(1, 400, 2.0)
TH, TW = np.polynomial.legendre.leggauss(24)
TH, TW = (TH + 1) * math.pi / 4, TW * math.pi / 4  # x = a sin θ on [0, π/2]


def torsion_field(y, z, w, h):
    """(τ_xy, τ_xz) per unit torque in a w (y) × h (z) rectangle, w ≥ h (Prandtl series)."""
    jt = st_venant_beta(w / h) * w * h**3
    y, z, n = np.asarray(y, float)[..., None], np.asarray(z, float)[..., None], ODD
    sign = np.where(((n - 1) / 2) % 2 == 0, 1.0, -1.0)
    e1 = np.exp(-n * math.pi * (w / 2 - np.abs(y)) / h)
    e2 = np.exp(-n * math.pi * (w / 2 + np.abs(y)) / h)
    den = 1 + np.exp(-n * math.pi * w / h)
    ch, sh = (e1 + e2) / den, np.sign(y) * (e1 - e2) / den
    c = 8 * h**2 / math.pi**3 / jt
    txy = (-c * sign / n**3 * (1 - ch) * (n * math.pi / h) * np.sin(n * math.pi * z / h)).sum(-1)
    txz = (c * sign / n**3 * (n * math.pi / h) * sh * np.cos(n * math.pi * z / h)).sum(-1)
    return txy, txz


def improved_flexibility(w, h, depth, mat, sf=-1, sl=1, variant="shear+torsion", ny=40, na=24,
                         mode3_depth="half-space kernel", include_mode3=True):
    """C̄ of the study. ``mode3_depth="mouth"`` keeps the exact across-width distribution of the
    mode-III traction but takes its mouth value through the depth (the paper's depth treatment)."""
    nu = mat.poisson_ratio
    e_prime, m3 = mat.youngs_modulus_pa / (1 - nu * nu), 1 / (1 - nu)
    c = s_ = math.sqrt(0.5)
    sig = sf * sl
    area, iy, iz = w * h, w * h**3 / 12, h * w**3 / 12
    yq, yw = np.polynomial.legendre.leggauss(ny)
    yq, yw = yq * w / 2, yw * w / 2
    aq, aw = np.polynomial.legendre.leggauss(na)
    aq, aw = (aq + 1) * depth * h / 2, aw * depth * h / 2
    new = {FY, FZ, MX} if variant == "shear+torsion" else set(range(6))
    result = np.zeros((6, 6))
    for a, wa in zip(aq, aw):
        s = a * c / h
        f1, f2, fii, fiii = (float(f(s)) for f in (correction_f1, correction_f2, correction_fii, correction_fiii))

        def tractions(x):
            zeta = x * c
            z = sf * (h / 2 - zeta)
            yy = yq[:, None] * np.ones_like(x)[None, :]
            zz = np.ones_like(yq)[:, None] * z[None, :]
            sxx, txy, txz = (np.zeros((6,) + yy.shape) for _ in range(3))
            sxx[FX], sxx[MY], sxx[MZ] = 1 / area, zz / iy, -yy / iz
            txy[FY] = 1.5 / area * (1 - (2 * yy / w) ** 2)
            txz[FZ] = 1.5 / area * (1 - (2 * zz / h) ** 2)
            txy[MX], txz[MX] = torsion_field(yy, zz, w, h)
            return (c * c * sxx + 2 * sig * c * s_ * txz, -sig * c * s_ * sxx + (c * c - s_ * s_) * txz,
                    c * txy)

        x = a * np.sin(TH)
        mid, mouth = tractions(x), tractions(np.array([0.0]))

        def mirror(p, f_strip):  # half-space anti-plane kernel scaled by the strip factor
            return f_strip * (2 / math.pi) * np.tensordot(p, TW, ([-1], [0]))

        root = math.sqrt(math.pi * a)
        k_new = [mirror(mid[0], f1) * root,
                 mirror(mid[1], fii) * root,
                 fiii * (mouth[2][..., 0] if mode3_depth == "mouth"
                         else (2 / math.pi) * np.tensordot(mid[2], TW, ([-1], [0]))) * root]
        # The paper's kernels (§3.5) for the σ_xx loads: mouth value, strip solutions.
        k_old = [np.zeros((6, ny)) for _ in range(3)]
        k_old[0][FX] = c * c / area * f1
        k_old[0][MY] = 6 * c * c * sf / (w * h * h) * f2
        k_old[0][MZ] = -c * c * yq / iz * f1
        k_old[1][FX] = -sig * c * s_ / area * fii
        k_old[1][MY] = -6 * sig * c * s_ * sf / (w * h * h) * fii
        k_old[1][MZ] = sig * c * s_ * yq / iz * fii
        for mode, weight in zip(range(3), (1.0, 1.0, m3)):
            if mode == 2 and not include_mode3:
                continue
            k = np.array([k_new[mode][i] if i in new else k_old[mode][i] * root for i in range(6)])
            result += 2 / e_prime * weight * wa * np.einsum("ky,ly,y->kl", k, k, yw)
    return result


def antiplane_strip_operator(h, d, mu, nz=60, nx=90):
    """Bilinear FE of the 2D anti-plane edge-cracked strip (half domain ξ ≥ 0, by antisymmetry).

    Strip 0 ≤ ζ ≤ h with free faces; crack on ξ = 0 for ζ ≤ d carrying the crack-face traction,
    ligament u = 0; the far end ξ = 3h is free (the perturbation decays; a fixed end would add a
    load path). Returns (nodal loads of a traction profile, energy matrix F_k·u_l = full-domain
    complementary energy ½∫p·COD per pair, face ζ values). Checked against the exact F_III.
    """
    import scipy.sparse as sparse
    import scipy.sparse.linalg as sla

    t = np.linspace(0, 1, nz + 1)
    zs = np.unique(np.concatenate([d * (1 - (1 - t) ** 2), d + (h - d) * t**2]))
    xs = 3 * h * np.linspace(0, 1, nx + 1) ** 2.2
    nzp = zs.size
    rows, cols, vals = [], [], []
    for i in range(xs.size - 1):
        for j in range(nzp - 1):
            a = (zs[j + 1] - zs[j]) / (xs[i + 1] - xs[i])
            b = 1 / a
            ke = mu / 6 * np.array([[2 * a + 2 * b, -2 * a + b, -a - b, a - 2 * b],
                                    [-2 * a + b, 2 * a + 2 * b, a - 2 * b, -a - b],
                                    [-a - b, a - 2 * b, 2 * a + 2 * b, -2 * a + b],
                                    [a - 2 * b, -a - b, -2 * a + b, 2 * a + 2 * b]])
            nodes = [i * nzp + j, (i + 1) * nzp + j, (i + 1) * nzp + j + 1, i * nzp + j + 1]
            for p in range(4):
                rows += nodes
                cols += [nodes[p]] * 4
                vals += list(ke[:, p])
    n = xs.size * nzp
    k = sparse.csr_matrix((vals, (rows, cols)), shape=(n, n))
    fixed = [j for j in range(nzp) if zs[j] > d + 1e-15]
    free = np.setdiff1d(np.arange(n), fixed)
    lu = sla.splu(k[free][:, free].tocsc())
    zf = zs[zs <= d + 1e-15]
    fpos = np.searchsorted(free, np.arange(zf.size))

    def loads(pz):  # pz: (..., n_face) traction at the face nodes → consistent nodal loads
        f = np.zeros_like(pz)
        seg = np.diff(zf)
        f[..., :-1] += seg * (2 * pz[..., :-1] + pz[..., 1:]) / 6
        f[..., 1:] += seg * (pz[..., :-1] + 2 * pz[..., 1:]) / 6
        return f

    def energy(f):
        rhs = np.zeros((free.size, f.shape[0]))
        rhs[fpos] = f.T
        return f @ lu.solve(rhs)[fpos]

    return loads, energy, zf


def fe_mode3_flexibility(w, h, depth, mat, sf=-1, ny=40):
    """Mode-III part of C̄ for F_y and M_x from the exact strip problem (crack depth α cos φ)."""
    d = depth * h * math.sqrt(0.5)
    loads, energy, zf = antiplane_strip_operator(h, d, mat.shear_modulus_pa)
    yq, yw = np.polynomial.legendre.leggauss(ny)
    yq, yw = yq * w / 2, yw * w / 2
    z = sf * (h / 2 - zf)
    out = np.zeros((6, 6))
    for y, wy in zip(yq, yw):
        p = np.zeros((6, zf.size))
        p[FY] = 1.5 / (w * h) * (1 - (2 * y / w) ** 2)
        p[MX] = torsion_field(np.full_like(z, y), z, w, h)[0]
        out += 2 * wy * energy(loads(p))  # U = ½ C Q² → C = 2 × energy per unit load
    return out


def main():
    bar = BarCase()
    solid = json.loads(REFERENCE.read_text())
    base = first_of_each_kind(*bar_beam_modes(bar, 0.0))
    original = crack.crack_flexibility
    try:
        for variant, depth_rule in (("paper form", None), ("shear+torsion", "half-space kernel"),
                                    ("shear+torsion", "mouth"), ("all", "half-space kernel"),
                                    ("shear+torsion", "exact strip (FE)")):
            if depth_rule == "exact strip (FE)":
                crack.crack_flexibility = (
                    lambda w, h, d, m, sf=-1, sl=1, options=None:
                    improved_flexibility(w, h, d, m, sf, sl, "shear+torsion", include_mode3=False)
                    + fe_mode3_flexibility(w, h, d, m, sf) if d > 0 else original(w, h, d, m))
                variant = f"{variant}, mode III through the depth: {depth_rule}"
            elif variant != "paper form":
                crack.crack_flexibility = (
                    lambda w, h, d, m, sf=-1, sl=1, options=None, v=variant, r=depth_rule:
                    improved_flexibility(w, h, d, m, sf, sl, v, mode3_depth=r) if d > 0 else original(w, h, d, m))
                variant = f"{variant}, mode III through the depth: {depth_rule}"
            print(f"{variant}: beam drop ÷ solid drop (frequency error) at a/h = 0.1 … 0.4")
            for row in solid["rows"][1:]:
                beam = first_of_each_kind(*bar_beam_modes(bar, row["depth_ratio"]))
                cells = []
                for m in row["modes"]:
                    drop = 100 * (1 - beam[m["kind"]] / base[m["kind"]])
                    cells.append(f"{m['kind']} {drop / m['solid_drop_pct']:.2f} ({100 * (beam[m['kind']] / m['solid_hz'] - 1):+.2f}%)")
                print(f"  {row['depth_ratio']:.1f}  " + " | ".join(cells))
    finally:
        crack.crack_flexibility = original


if __name__ == "__main__":
    # no options: --help prints the docstring instead of starting the study
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
