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

    python benchmarks/xy_rotation_restraint.py [mindlin|kirchhoff]
"""

import json
import math
import sys
from pathlib import Path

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
    else:
        c_side = side_compliance(w, h, E, nu)
    fac = 1.0 - C[0, 1]**2 / (C[1, 1] + 2 * c_side) / C[0, 0]
    iz = h * w**3 / 12
    free = (h / iz)**2 * w**3 / 12 * C[0, 0]
    flex = flex.copy()
    flex[cr.MZ, cr.MZ] -= free * (1 - fac)
    patched.last = (fac, free / orig(w, h, depth_ratio, material, mouth_sign, lean_sign, options)[cr.MZ, cr.MZ])
    return flex

def main():
    cr.crack_flexibility = patched
    for tag, (w, h, fname) in {"70x41": (0.070, 0.041, "validate_bar_default_mesh1.json"),
                               "100x25": (0.100, 0.025, "validate_bar100x25_default_mesh1.json")}.items():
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
    main()
