"""The slant surface-crack beam element (physics.md §3, paper §5.2, Eqs. 3–10).

Loads and displacements are in the crack frame = the local frame of the cracked 2-node element:
x' from node i to node j, y' = e2 the width direction (crack front), z' = e3 the thickness
direction (depth). Generalized loads are ordered Q = (F_x, F_y, F_z, M_x, M_y, M_z).

* :func:`crack_flexibility` — the 6×6 added flexibility C̄ from the strip SIF kernels (§3.2–3.5),
  for any slant angle; :func:`crack_flexibility_45` is the closed form of §3.6 (a cross-check).
* :func:`cantilever_flexibility` — C0 of the uncracked element, with or without shear (D10).
* :func:`equilibrium_matrix` — T (12×6); :func:`cracked_element_stiffness` — K'_ec = T C_c⁻¹ Tᵀ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy.integrate import quad

from .errors import InputError
from .sections import (Material, SectionProperties, rectangle_section, st_venant_alpha_prime,
                       st_venant_beta, st_venant_xi)

MAX_STRIP_DEPTH = 0.8  # s̄ ≤ 0.8: the correction functions are singular as s → 1 (§3.5)
FX, FY, FZ, MX, MY, MZ = range(6)


# ----------------------------------------------------------------------------- options


@dataclass(frozen=True)
class CrackModelOptions:
    """Choices of physics.md §9 that the crack element depends on (defaults first, paper second).

    ``CrackModelOptions()`` is the free-strip element with exact tractions (EXACT); the default
    crack model, CALIBRATED, adds the three solid-checked corrections (strip_inplane = "fe",
    strip_rotation = "restrained", strip_torsion = "solid").

    plane         "strain" (D6: E' = E/(1−ν²)) or "stress" (E' = E)
    mode3         "exact" (m = (1+ν)E'/E, D6) or "paper" (m = 1+ν whatever E')
    shear_mode_i  "F1" (D7: normal crack-face traction) or "FII" (the paper's choice)
    c0_shear      True (D10: C0 keeps 1/(kGA)) or False (the paper's Eq. 9)
    angle_deg     slant angle φ of the crack plane to the cross-section (45° in the paper)
    indicator     "rotation" (paper Eq. 12: relative rotation) or "stress" (D19: normal stress at
                  the mouth, F_x/A + 6 s_f M_y/(wh²), which feels the web's axial force)
    tractions     "exact" (F_y, F_z, M_x from the St Venant torsion field and parabolic shear with
                  weight-function SIFs; F_x, M_y, M_z unchanged — see crack_flexibility_exact; the
                  default since the solid check, issue 4) or "linearized" (§3.3 as physics.md
                  states it: beam stresses at the mouth, uniform over the crack depth)
    strip_inplane  "handbook" (§3.5: F₁, F₂, F_II of a perpendicular edge crack at the projected
                  depth, loaded by the resolved tractions) or "fe" (the σ_xx loads' kernels scaled
                  to the plane-strain FE strip compliance of the crack itself, 0° or 45°,
                  STRIP_INPLANE_FACTORS_*; exact tractions only)
    strip_rotation  "free" (each strip of the front rotates as a pin-loaded strip) or "restrained"
                  (the antisymmetric pattern of strip rotations along the front, θ(y) ∝ y, is
                  resisted by the two half-bars with their 3D-elastic compliance,
                  ROTATION_RESTRAINT_*; exact tractions only)
    strip_torsion  "strip" (M_x's kernels as the free strips give them) or "solid" (scaled depth by
                  depth so that C̄_MxMx is the 3D solid's: R_T(a_r, w/h) from C3D10 bars,
                  TORSION_SOLID_FACTORS_*, 0° or 45°, w/h in [1, 4], a_r ≤ 0.6; exact tractions only)
    closed_element  "paper" (D11: the web element becomes the paper's 2-node element with its EB
                  mass, no rotary inertia, mid node dropped — a depth-0 crack then moves the
                  spectrum as much as a 5% crack does, docs/datasets.md) or "intact" (the cracked web keeps
                  its 3-node Timoshenko element, mass and mid node included, and the crack adds
                  K_ec(a) − K_ec(0) on its end nodes: statically the same cracked element, and a
                  closed or depth-0 crack is exactly the uncracked crankshaft)
    """

    plane: str = "strain"
    mode3: str = "exact"
    shear_mode_i: str = "F1"
    c0_shear: bool = True
    angle_deg: float = 45.0
    indicator: str = "rotation"
    tractions: str = "exact"
    closed_element: str = "paper"
    strip_inplane: str = "handbook"
    strip_rotation: str = "free"
    strip_torsion: str = "strip"

    def __post_init__(self):
        choices = {"plane": ("strain", "stress"), "mode3": ("exact", "paper"),
                   "shear_mode_i": ("F1", "FII"), "indicator": ("rotation", "stress"),
                   "tractions": ("linearized", "exact"), "closed_element": ("intact", "paper"),
                   "strip_inplane": ("handbook", "fe"), "strip_rotation": ("free", "restrained"),
                   "strip_torsion": ("strip", "solid")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"crack option {name} = {getattr(self, name)!r}: must be one of {allowed}")
        if not 0.0 <= self.angle_deg < 90.0:
            raise ValueError(f"crack option angle_deg = {self.angle_deg}: must be in [0, 90)")
        if self.closed_element == "intact" and not self.c0_shear:
            # "intact" adds K_ec(a) − K_ec(0) to the web's Timoshenko element, which is the cracked
            # element only if K_ec(0) is that element (D10: C0 with 1/(kGA)). The paper's Eq. 9 C0
            # drops the shear term, so its K_ec(0) is stiffer in shear than the web and the open
            # state comes out indefinite (eigenvalues to −5e12 s⁻² on the paper's crankshaft).
            raise ValueError("crack option closed_element = 'intact' needs c0_shear = True: its C0 drops the shear "
                             "term (paper Eq. 9), so K_ec(0) is stiffer than the web's Timoshenko element and the "
                             "open web indefinite; use closed_element = 'paper'")
        for name, plain in (("strip_inplane", "handbook"), ("strip_rotation", "free"), ("strip_torsion", "strip")):
            if getattr(self, name) != plain and self.tractions != "exact":
                raise ValueError(f"crack option {name} = {getattr(self, name)!r}: needs tractions='exact'")
        if self.tractions == "exact" and self.angle_deg not in (0.0, 45.0):
            raise ValueError(f"crack option angle_deg = {self.angle_deg}: exact tractions need the "
                             "inclined-crack mode-III factor, tabulated for 0° and 45° only "
                             "(use tractions='linearized' for other angles)")


# The paper's element as printed: §3.3 tractions and the paper's side of D6, D7, D10.
PAPER_LITERAL = CrackModelOptions(plane="strain", mode3="paper", shear_mode_i="FII", c0_shear=False,
                                  tractions="linearized")
# physics.md §3 with its defaults D6, D7, D10 and §3.3's mouth tractions (the default before issue 4).
LINEARIZED = CrackModelOptions(tractions="linearized")
# The exact element with the two strip corrections the solid's C̄ called for (issue 4, 2026-12-17):
# the inclined crack's own in-plane strip compliance and the 3D restraint of the strip rotations.
RESTRAINED = CrackModelOptions(strip_inplane="fe", strip_rotation="restrained")
# The free-strip element with exact tractions: CrackModelOptions() itself, the default crack model
# from issue 4's first solid check until 2026-12-18 (every dataset and classifier figure made
# before then used it).
EXACT = CrackModelOptions()
# The restrained element with the torsion compliance taken from 3D solids as well (issue 4,
# 2026-12-18): every entry of C̄ the bar's solid measures is within 5% of it (0° and 45°; the small
# M_x·M_z coupling of a 45° crack excepted), and it is the default crack model (Crack's default
# options, --crack-model default, model = "default").
CALIBRATED = replace(RESTRAINED, strip_torsion="solid")
CRACK_MODELS = {"default": CALIBRATED, "exact": EXACT, "restrained": RESTRAINED, "linearized": LINEARIZED,
                "paper": PAPER_LITERAL}


def crack_model_options(name: str, closed_element: str | None = None) -> CrackModelOptions:
    """CRACK_MODELS[name], its closed_element replaced where one is given ("paper" | "intact")."""
    from .errors import InputError

    options = CRACK_MODELS[name]
    if closed_element is not None and closed_element != options.closed_element:
        try:
            options = replace(options, closed_element=closed_element)
        except ValueError as exc:  # a pair CrackModelOptions refuses (its __post_init__ holds the rule)
            reason = str(exc).removeprefix(f"crack option closed_element = {closed_element!r} ")
            raise InputError(f"crack model {name!r} cannot take closed_element = {closed_element!r}: it {reason}") from None
    return options


def max_depth_ratio(angle_deg: float = 45.0) -> float:
    """Largest relative slant depth a_r = α/h with through-thickness depth ≤ 0.8 h (§3.5)."""
    return MAX_STRIP_DEPTH / math.cos(math.radians(angle_deg))


def depth_limit(options: CrackModelOptions) -> tuple[float, str]:
    """The largest a_r the element takes with ``options``, and why."""
    limit, why = max_depth_ratio(options.angle_deg), "through-thickness depth ≤ 0.8 h, physics.md §3.5"
    if options.strip_torsion == "solid" and TORSION_SOLID_DEPTHS[-1] < limit:
        limit, why = float(TORSION_SOLID_DEPTHS[-1]), "strip_torsion = 'solid' is tabulated to a_r = 0.6"
    return limit, why


# ----------------------------------------------------------------------------- correction functions


def _sqrt_tan_ratio(s):
    """sqrt(tan(πs/2)/(πs/2)), with its series near s = 0 (§3.5)."""
    s = np.asarray(s, float)
    t = 0.5 * math.pi * s
    small = s < 1e-6
    safe_t = np.where(small, 1.0, t)
    exact = np.sqrt(np.tan(safe_t) / safe_t)
    return np.where(small, 1.0 + t * t / 6.0, exact)


def correction_f1(s):
    """F_1(s), edge crack in a strip under uniform tension (Tada–Paris–Irwin)."""
    s = np.asarray(s, float)
    c = 0.5 * math.pi * s
    return _sqrt_tan_ratio(s) * (0.752 + 2.02 * s + 0.37 * (1 - np.sin(c)) ** 3) / np.cos(c)


def correction_f2(s):
    """F_2(s), edge crack in a strip under pure bending (Tada–Paris–Irwin)."""
    s = np.asarray(s, float)
    c = 0.5 * math.pi * s
    return _sqrt_tan_ratio(s) * (0.923 + 0.199 * (1 - np.sin(c)) ** 4) / np.cos(c)


def correction_fii(s):
    """F_II(s), edge crack under in-plane shear."""
    s = np.asarray(s, float)
    return (1.122 - 0.561 * s + 0.085 * s**2 + 0.180 * s**3) / np.sqrt(1.0 - s)


def correction_fiii(s):
    """F_III(s), edge crack under anti-plane shear."""
    return _sqrt_tan_ratio(s)


CORRECTIONS = {"1": correction_f1, "2": correction_f2, "II": correction_fii, "III": correction_fiii}


@lru_cache(maxsize=4096)
def strip_integral(a: str, b: str, s_bar: float) -> float:
    """I_ab(s̄) = ∫₀^s̄ s F_a(s) F_b(s) ds (physics.md §3.6), a, b ∈ {"1", "2", "II", "III"}."""
    if s_bar <= 0.0:
        return 0.0
    fa, fb = CORRECTIONS[a], CORRECTIONS[b]
    value, _ = quad(lambda s: s * float(fa(s)) * float(fb(s)), 0.0, s_bar, epsabs=0.0, epsrel=1e-13,
                    limit=200)
    return value


# ----------------------------------------------------------------------------- C̄ from SIF kernels


def _effective_modulus(material: Material, options: CrackModelOptions) -> tuple[float, float]:
    """E' and the mode-III weight m of 𝒢 = (K_I² + K_II² + m K_III²)/E' (§3.2, D6)."""
    e, nu = material.youngs_modulus_pa, material.poisson_ratio
    e_prime = e / (1.0 - nu * nu) if options.plane == "strain" else e
    m = (1.0 + nu) * e_prime / e if options.mode3 == "exact" else 1.0 + nu
    return e_prime, m


def _torsion_coefficients(width_m: float, thickness_m: float, mouth_sign: int) -> tuple[float, float]:
    """g_xz (odd, ∝ y) and g_xy (uniform) of the linearized torsion stresses (§3.3, §3.5, D8)."""
    w, h = width_m, thickness_m
    r = max(w, h) / min(w, h)
    alpha, xi = st_venant_alpha_prime(r), st_venant_xi(r)
    if w >= h:
        return 2.0 * xi / (alpha * w * w * h * h), -mouth_sign / (alpha * w * h * h)
    return 2.0 / (alpha * h * w**3), -mouth_sign * xi / (alpha * h * w * w)


def sif_kernels(width_m: float, thickness_m: float, mouth_sign: int, lean_sign: int,
                options: CrackModelOptions) -> dict[str, list[tuple[int, float, bool, str]]]:
    """The kernel table of physics.md §3.5: per mode, entries (load, κ, odd-in-y, F name).

    κ multiplies √(πa) F(s); for "odd" entries κ is the coefficient of y.
    """
    w, h = width_m, thickness_m
    area = w * h
    iz = h * w**3 / 12.0
    phi = math.radians(options.angle_deg)
    c, s_ = math.cos(phi), math.sin(phi)
    sigma = mouth_sign * lean_sign
    g_xz, g_xy = _torsion_coefficients(w, h, mouth_sign)
    f_shear = "1" if options.shear_mode_i == "F1" else "II"  # D7
    mode_i = [
        (FX, c * c / area, False, "1"),
        (FZ, 2 * sigma * c * s_ / area, False, f_shear),
        (MX, 2 * sigma * c * s_ * g_xz, True, f_shear),
        (MY, 6 * c * c * mouth_sign / (w * h * h), False, "2"),
        (MZ, -c * c / iz, True, "1"),
    ]
    mode_ii = [
        (FX, -sigma * c * s_ / area, False, "II"),
        (FZ, (c * c - s_ * s_) / area, False, "II"),
        (MX, (c * c - s_ * s_) * g_xz, True, "II"),
        (MY, -6 * sigma * c * s_ * mouth_sign / (w * h * h), False, "II"),
        (MZ, sigma * c * s_ / iz, True, "II"),
    ]
    mode_iii = [
        (FY, c / area, False, "III"),
        (MX, c * g_xy, False, "III"),
    ]
    return {"I": mode_i, "II": mode_ii, "III": mode_iii}


def crack_flexibility(width_m: float, thickness_m: float, depth_ratio: float, material: Material,
                      mouth_sign: int = -1, lean_sign: int = 1,
                      options: CrackModelOptions = CrackModelOptions()) -> np.ndarray:
    """Added flexibility C̄ (6×6, SI) of a slant surface crack spanning the width (§3.2–3.5).

    ``depth_ratio`` is a_r = α/h, the slant depth over the thickness (D5); ``mouth_sign`` s_f puts
    the mouth on the face z' = s_f h/2; ``lean_sign`` s_l = +1 if the crack advances toward +x'
    as it deepens. C̄_kl = Λh² ∫∫ s Σ_M m_M κ_Mk κ_Ml F_Mk F_Ml ds dy, Λ = 2π/(E' cos²φ).
    """
    w, h = width_m, thickness_m
    phi = math.radians(options.angle_deg)
    s_bar = depth_ratio * math.cos(phi)
    if not 0.0 <= s_bar <= MAX_STRIP_DEPTH + 1e-12:
        raise ValueError(f"depth_ratio = {depth_ratio}: must be in [0, {max_depth_ratio(options.angle_deg):.4g}]")
    if options.tractions == "exact":
        return crack_flexibility_exact(w, h, depth_ratio, material, mouth_sign, lean_sign, options)
    e_prime, m = _effective_modulus(material, options)
    scale = 2.0 * math.pi / (e_prime * math.cos(phi) ** 2) * h * h
    weights = {"I": 1.0, "II": 1.0, "III": m}
    flex = np.zeros((6, 6))
    if s_bar == 0.0:
        return flex
    for mode, entries in sif_kernels(w, h, mouth_sign, lean_sign, options).items():
        for k, kappa_k, odd_k, f_k in entries:
            for l, kappa_l, odd_l, f_l in entries:
                if odd_k != odd_l:
                    continue  # ∫ y dy = 0 over the symmetric front (D9)
                width_integral = w**3 / 12.0 if odd_k else w
                flex[k, l] += (scale * weights[mode] * width_integral * kappa_k * kappa_l
                               * strip_integral(*sorted((f_k, f_l)), s_bar))
    return 0.5 * (flex + flex.T)


# ----------------------------------------------------------------------------- exact tractions

# κ_III(α/h) for a 45° crack: the anti-plane strip with the real inclined crack has this many times
# the mode-III compliance that F_III at the projected depth gives (simulate.antiplane, quadratic
# FE, converged to 1e-5; regenerate with python benchmarks/antiplane_inclined_crack.py).
INCLINED_MODE3_DEPTHS = np.array([0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.1314])
INCLINED_MODE3_FACTOR = np.array([1.1446, 1.1480, 1.1506, 1.1534, 1.1560, 1.1591, 1.1629, 1.1676,
                                  1.1734, 1.1804, 1.1888, 1.1990, 1.2115, 1.2160])


def inclined_mode3_factor(depth_ratio: float, angle_deg: float) -> float:
    """κ_III of the tabulated inclined-crack strip (1 for a perpendicular crack, where F_III is exact)."""
    if angle_deg == 0.0:
        return 1.0
    if angle_deg != 45.0:
        raise ValueError(f"crack option angle_deg = {angle_deg}: the inclined-crack mode-III factor "
                         "is tabulated for 0° and 45° (use tractions='linearized' for other angles)")
    return float(np.interp(depth_ratio, INCLINED_MODE3_DEPTHS, INCLINED_MODE3_FACTOR))


# (R_N, R_M)(α/h): the plane-strain strip with the real crack (simulate.inplane, quadratic FE, 0.001 h
# slot, ν = 0.3) has this many times the tension (N) and bending (M) compliances that §3.5's mode
# I + II handbook kernels give at the projected depth; rows R_N, R_M on INCLINED_MODE3_DEPTHS for a
# 45° crack, on STRIP_INPLANE_DEPTHS_0 for a perpendicular one (regenerate with
# python benchmarks/inplane_inclined_crack.py).
STRIP_INPLANE_FACTORS_45 = np.array([[1.0284, 1.0205, 1.0288, 1.0663, 1.1230, 1.1965, 1.2847, 1.3852, 1.4951,
                                      1.6112, 1.7301, 1.8479, 1.9610, 1.9950],
                                     [1.0175, 0.9942, 0.9759, 0.9572, 0.9545, 0.9666, 0.9934, 1.0354, 1.0941,
                                      1.1717, 1.2719, 1.4005, 1.5649, 1.6253]])
STRIP_INPLANE_DEPTHS_0 = np.array([0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8])
STRIP_INPLANE_FACTORS_0 = np.array([[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
                                    [1.0033, 1.0084, 1.0158, 1.0269, 1.0337, 1.0368, 1.0362, 1.0319, 1.0245,
                                     1.0154]])
TABULATED_POISSON_RATIO = 0.3


def _require_tabulated_poisson(material: Material, what: str) -> None:
    if abs(material.poisson_ratio - TABULATED_POISSON_RATIO) > 1e-9:
        raise InputError(f"crack option {what}: tabulated for Poisson's ratio {TABULATED_POISSON_RATIO} "
                         f"(material has {material.poisson_ratio}); use the default crack model")


@lru_cache(maxsize=2)
def _strip_inplane_splines(angle_deg: float):
    """Monotone C¹ interpolants (PCHIP) of R_N, R_M over a_r, flat from a_r = 0 to the first depth."""
    from scipy.interpolate import PchipInterpolator

    if angle_deg == 45.0:
        depths, table = INCLINED_MODE3_DEPTHS, STRIP_INPLANE_FACTORS_45
    elif angle_deg == 0.0:
        depths, table = STRIP_INPLANE_DEPTHS_0, STRIP_INPLANE_FACTORS_0
    else:
        raise ValueError(f"crack option angle_deg = {angle_deg}: the FE strip factors are tabulated for "
                         "0° and 45°")
    x = np.r_[0.0, depths]
    return tuple(PchipInterpolator(x, np.r_[row[0], row], extrapolate=False) for row in table)


def strip_inplane_factors(depth_ratio: float, angle_deg: float) -> tuple[float, float]:
    """(R_N, R_M) of the tabulated plane-strain strip FE at a_r, for a 0° or 45° crack."""
    spline_n, spline_m = _strip_inplane_splines(angle_deg)
    return float(spline_n(depth_ratio)), float(spline_m(depth_ratio))


def _fe_strip_weights(aq, h, c, s_, sigma, angle_deg, depth_ratio):
    """s_N², s_M² at the depth nodes ``aq`` (slant depths, m) such that ∫₀^α s² G da = R(α) S(α) at
    every α ≤ the crack's: G is the handbook kernels' energy density per unit width (modes I + II)
    for the strip's N or M, S = ∫₀^a G, so s² = R + (dR/da) S/G. Scaling the kernels by s(a)
    rather than by the constant √R(α) keeps C̄ an integral of PSD increments over the depth, so a
    deeper crack stays more compliant for every load combination (T3.4)."""
    spline_n, spline_m = _strip_inplane_splines(angle_deg)

    def densities(a):  # G_N, G_M (up to 2/E', which cancels in S/G), at slant depths a
        s = a * c / h
        root2 = math.pi * a
        fii2 = correction_fii(s) ** 2
        return ((c**4 * correction_f1(s) ** 2 + (sigma * c * s_) ** 2 * fii2) * root2 / h**2,
                36 * (c**4 * correction_f2(s) ** 2 + (c * s_) ** 2 * fii2) * root2 / h**4)

    xq, wq = _gauss_legendre(24)
    sub, wsub = np.outer(aq, (xq + 1) / 2), np.outer(aq, wq / 2)
    g_n, g_m = densities(aq)
    s_n, s_m = ((w * d).sum(axis=1) for w, d in zip((wsub, wsub), densities(sub)))
    r = aq / h
    weights = []
    for spline, g, s_int in ((spline_n, g_n, s_n), (spline_m, g_m, s_m)):
        w2 = spline(r) + spline.derivative()(r) * s_int / (h * g)
        if np.any(w2 <= 0):
            raise ValueError(f"depth_ratio = {depth_ratio}: the FE strip table gives a non-positive "
                             "compliance increment (table damaged?)")
        weights.append(w2)
    return weights


# The half-bar's compliance to the antisymmetric strip-moment pattern m(y) = g·y on its end face,
# c_side = F(w/h)·w/(E h³) per unit width of front, F from 3D elasticity (C3D10 half-bars, gmsh +
# CalculiX, ν = 0.3, converged to 0.02%; regenerate with python benchmarks/xy_rotation_restraint.py
# table). A Kirchhoff plate strip gives F = (1 − ν²)/√((1 − ν)/6) = 2.66 whatever w/h.
ROTATION_RESTRAINT_RATIOS = np.array([0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5, 4.0])
ROTATION_RESTRAINT_F = np.array([9.5995, 7.4997, 6.4331, 5.7872, 5.3517, 5.0374, 4.7994, 4.4618, 4.2332,
                                 4.0676, 3.9421])


def strip_rotation_compliance(width_m: float, thickness_m: float, material: Material) -> float:
    """c_side (rad per N m/m of strip moment, per unit width) of one half-bar for θ(y) ∝ y."""
    _require_tabulated_poisson(material, "strip_rotation = 'restrained'")
    ratio = width_m / thickness_m
    lo, hi = ROTATION_RESTRAINT_RATIOS[0], ROTATION_RESTRAINT_RATIOS[-1]
    if not lo <= ratio <= hi:
        raise InputError(f"crack option strip_rotation = 'restrained': section width/thickness {ratio:.3g} "
                         f"outside the tabulated [{lo:g}, {hi:g}]")
    f = float(np.interp(ratio, ROTATION_RESTRAINT_RATIOS, ROTATION_RESTRAINT_F))
    return f * width_m / (material.youngs_modulus_pa * thickness_m**3)


# R_T(a_r; w/h) = C̄_MxMx of a 3D solid bar ÷ the strip model's (exact tractions, free strips): the
# torque the crack sheds near the short sides comes back through the ligament of every strip, which
# independent strips cannot see. C3D10 bars (gmsh + CalculiX, ν = 0.3, h = 41 mm, 0.3 mm slot, the
# bar check's mesh rules), unit torque, cracked − intact on one mesh; rows w/h = TORSION_SOLID_RATIOS,
# columns a_r = TORSION_SOLID_DEPTHS. Every entry is Richardson-extrapolated from slot meshes 1× and
# 2× (order 1.43, measured on three slot meshes; the base mesh is 4% low at 0.05, 1% at 0.3, 0.4–0.8%
# at 0.4–0.6). Regenerate with
# python benchmarks/torsion_crack_table.py --depths 0.05,0.1,0.2,0.3 --richardson 1.43 and
# python benchmarks/torsion_crack_table.py --depths 0.4,0.5,0.6 --richardson 1.43.
TORSION_SOLID_RATIOS = np.array([1.0, 1.5, 2.0, 3.0, 4.0])
TORSION_SOLID_DEPTHS = np.array([0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
TORSION_SOLID_FACTORS_45 = np.array([[1.2797, 1.1860, 1.2104, 1.2583, 1.2546, 1.1726, 1.0224],
                                     [1.2747, 1.1688, 1.1648, 1.2118, 1.2469, 1.2377, 1.1632],
                                     [1.2692, 1.1603, 1.1435, 1.1821, 1.2238, 1.2434, 1.2115],
                                     [1.2658, 1.1552, 1.1271, 1.1530, 1.1921, 1.2234, 1.2258],
                                     [1.2656, 1.1528, 1.1183, 1.1367, 1.1702, 1.2016, 1.2147]])
TORSION_SOLID_FACTORS_0 = np.array([[1.2220, 1.1914, 1.3111, 1.5083, 1.7368, 1.9879, 2.2750],
                                    [1.2092, 1.1553, 1.2171, 1.3554, 1.5413, 1.7735, 2.0594],
                                    [1.2039, 1.1400, 1.1759, 1.2798, 1.4273, 1.6180, 1.8604],
                                    [1.1972, 1.1296, 1.1411, 1.2097, 1.3126, 1.4474, 1.6188],
                                    [1.1958, 1.1239, 1.1231, 1.1745, 1.2541, 1.3587, 1.4918]])


def torsion_solid_spline(width_m: float, thickness_m: float, angle_deg: float):
    """R_T over a_r for this section: PCHIP across w/h at each tabulated depth, then a monotone C¹
    interpolant (PCHIP) over a_r, flat from a_r = 0 to the first depth."""
    from scipy.interpolate import PchipInterpolator

    ratio = width_m / thickness_m
    lo, hi = TORSION_SOLID_RATIOS[0], TORSION_SOLID_RATIOS[-1]
    if not lo <= ratio <= hi:
        raise InputError(f"crack option strip_torsion = 'solid': section width/thickness {ratio:.3g} outside "
                         f"the tabulated [{lo:g}, {hi:g}]")
    at_ratio = _torsion_solid_across_ratios(angle_deg)(ratio)
    return PchipInterpolator(np.r_[0.0, TORSION_SOLID_DEPTHS], np.r_[at_ratio[0], at_ratio], extrapolate=False)


@lru_cache(maxsize=2)
def _torsion_solid_across_ratios(angle_deg: float):
    from scipy.interpolate import PchipInterpolator

    if angle_deg == 45.0:
        table = TORSION_SOLID_FACTORS_45
    elif angle_deg == 0.0:
        table = TORSION_SOLID_FACTORS_0
    else:
        raise ValueError(f"crack option angle_deg = {angle_deg}: the 3D torsion factors are tabulated for "
                         "0° and 45°")
    return PchipInterpolator(TORSION_SOLID_RATIOS, table, axis=0)


@lru_cache(maxsize=4)
def _gauss_running_integral(n: int) -> np.ndarray:
    """Q (n×n): (Q f)_i = ∫₋₁^{x_i} p(t) dt, p the degree n−1 interpolant of f at the n Gauss nodes x."""
    x, _ = _gauss_legendre(n)
    vander = np.polynomial.legendre.legvander(x, n - 1)  # p = Σ c_k P_k, f = V c
    integrals = np.column_stack([np.polynomial.legendre.legval(x, np.polynomial.legendre.legint(np.eye(n)[k], lbnd=-1))
                                 for k in range(n)])
    q = integrals @ np.linalg.inv(vander)
    q.flags.writeable = False
    return q


def _solid_torsion_weights(k, mode_weights, aq, yw, alpha, h, depth_ratio, width_m, angle_deg):
    """s_T² at the depth nodes such that ∫₀^α s_T² G da = R_T(α) S(α) at every α ≤ the crack's,
    G = dC̄_MxMx/da of the strip kernels ``k`` and S = ∫₀^a G (the same construction as
    _fe_strip_weights: C̄ stays an integral of PSD increments, T3.4)."""
    if depth_ratio > TORSION_SOLID_DEPTHS[-1] + 1e-12:
        raise InputError(f"crack depth ratio {depth_ratio:g}: strip_torsion = 'solid' is tabulated to a_r = "
                         f"{TORSION_SOLID_DEPTHS[-1]:g} (--crack-model exact takes deeper cracks)")
    spline = torsion_solid_spline(width_m, h, angle_deg)
    g = sum(mw * np.einsum("iy,iy,y->i", km[:, MX], km[:, MX], yw) for mw, km in zip(mode_weights, k))
    s_int = 0.5 * alpha * (_gauss_running_integral(aq.size) @ g)  # nodes on [0, α]: da = (α/2) dt
    r = aq / h
    w2 = spline(r) + spline.derivative()(r) * s_int / (h * g)
    if np.any(~(w2 > 0)):
        raise ValueError(f"depth_ratio = {depth_ratio}: the 3D torsion table gives a non-positive compliance "
                         "increment (table damaged?)")
    return w2


def strip_inplane_compliance(thickness_m: float, depth_ratio: float, material: Material, angle_deg: float = 45.0,
                             mouth_sign: int = -1, lean_sign: int = 1, n_depth: int = 60) -> np.ndarray:
    """The strip model's 2×2 crack compliance per unit width for the strip's force N and moment M
    (about its mid-line): the mode I + II kernels of §3.5 for uniform and bending σ_xx."""
    h = thickness_m
    phi = math.radians(angle_deg)
    c, s_ = math.cos(phi), math.sin(phi)
    sigma = mouth_sign * lean_sign
    e_prime, _ = _effective_modulus(material, CrackModelOptions(tractions="linearized"))
    aq, aw = np.polynomial.legendre.leggauss(n_depth)
    aq, aw = (aq + 1) * depth_ratio * h / 2, aw * depth_ratio * h / 2
    s = aq * c / h
    root = np.sqrt(math.pi * aq)
    k_i = np.array([c * c / h * correction_f1(s), 6 * c * c * mouth_sign / h**2 * correction_f2(s)]) * root
    fii = correction_fii(s) * root
    k_ii = np.array([-sigma * c * s_ / h * fii, -6 * sigma * c * s_ * mouth_sign / h**2 * fii])
    return 2.0 / e_prime * (np.einsum("i,ai,bi->ab", aw, k_i, k_i) + np.einsum("i,ai,bi->ab", aw, k_ii, k_ii))


_PRANDTL_N = np.arange(1, 400, 2.0)


def torsion_stresses(y, z, width_m: float, thickness_m: float):
    """(τ_xy, τ_xz) per unit torque in a w (along y) × h (along z) rectangle, St Venant torsion.

    Prandtl stress function with its series along the thin direction c (Timoshenko & Goodier
    §109): φ = (8c²/(π³J_t)) Σ_odd (−1)^((n−1)/2) n⁻³ [1 − cosh(nπη/c)/cosh(nπb/2c)] cos(nπζ/c),
    ζ across the thin side, η along the long side; τ_xy = ∂φ/∂z, τ_xz = −∂φ/∂y, T = 2∫φ dA.
    """
    w, h = width_m, thickness_m
    jt = st_venant_beta(max(w, h) / min(w, h)) * max(w, h) * min(w, h) ** 3
    y = np.asarray(y, float)[..., None]
    z = np.asarray(z, float)[..., None]
    n = _PRANDTL_N
    sign = np.where(((n - 1) / 2) % 2 == 0, 1.0, -1.0)
    thin_z = w >= h
    b, c = (w, h) if thin_z else (h, w)
    eta, zeta = (y, z) if thin_z else (z, y)
    # cosh(nπη/c)/cosh(nπb/2c) and sinh/cosh without overflow
    e1 = np.exp(-n * math.pi * (b / 2 - np.abs(eta)) / c)
    e2 = np.exp(-n * math.pi * (b / 2 + np.abs(eta)) / c)
    den = 1 + np.exp(-n * math.pi * b / c)
    ch, sh = (e1 + e2) / den, np.sign(eta) * (e1 - e2) / den
    k = 8 * c * c / (math.pi**3 * jt) * sign / n**3 * (n * math.pi / c)
    d_zeta = (-k * (1 - ch) * np.sin(n * math.pi * zeta / c)).sum(-1)  # ∂φ/∂ζ
    d_eta = (-k * sh * np.cos(n * math.pi * zeta / c)).sum(-1)  # ∂φ/∂η
    dphi_dz, dphi_dy = (d_zeta, d_eta) if thin_z else (d_eta, d_zeta)
    return dphi_dz, -dphi_dy


def torsion_stresses_grid(y, z, width_m: float, thickness_m: float):
    """:func:`torsion_stresses` on the grid y (n_y) × z (n_z), shape (n_y, n_z) each.

    The Prandtl series separates, term by term, into a function of η times one of ζ, so the grid
    costs one matrix product per component instead of n_y·n_z·N transcendental evaluations.
    """
    w, h = width_m, thickness_m
    jt = st_venant_beta(max(w, h) / min(w, h)) * max(w, h) * min(w, h) ** 3
    y, z = np.asarray(y, float), np.asarray(z, float)
    n = _PRANDTL_N
    sign = np.where(((n - 1) / 2) % 2 == 0, 1.0, -1.0)
    thin_z = w >= h
    b, c = (w, h) if thin_z else (h, w)
    eta, zeta = (y, z) if thin_z else (z, y)
    eta_n = eta[:, None]
    e1 = np.exp(-n * math.pi * (b / 2 - np.abs(eta_n)) / c)
    e2 = np.exp(-n * math.pi * (b / 2 + np.abs(eta_n)) / c)
    den = 1 + np.exp(-n * math.pi * b / c)
    ch, sh = (e1 + e2) / den, np.sign(eta_n) * (e1 - e2) / den
    k = 8 * c * c / (math.pi**3 * jt) * sign / n**3 * (n * math.pi / c)
    sin_z, cos_z = np.sin(np.outer(zeta, n) * math.pi / c), np.cos(np.outer(zeta, n) * math.pi / c)
    d_zeta = -(k * (1 - ch)) @ sin_z.T  # ∂φ/∂ζ, (n_eta, n_zeta)
    d_eta = -(k * sh) @ cos_z.T  # ∂φ/∂η
    if thin_z:
        return d_zeta, -d_eta
    return d_eta.T, -d_zeta.T


_TH, _TW = np.polynomial.legendre.leggauss(24)
_TH, _TW = (_TH + 1) * math.pi / 4, _TW * math.pi / 4  # x = a sin θ removes the 1/√ singularity


@lru_cache(maxsize=8)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    nodes, weights = np.polynomial.legendre.leggauss(n)  # its Newton polish is most of a crack element's cost
    nodes.flags.writeable = weights.flags.writeable = False  # shared between calls
    return nodes, weights


def crack_flexibility_exact(width_m: float, thickness_m: float, depth_ratio: float, material: Material,
                            mouth_sign: int = -1, lean_sign: int = 1,
                            options: CrackModelOptions = CrackModelOptions(tractions="exact"),
                            n_width: int = 40, n_depth: int = 24) -> np.ndarray:
    """C̄ with the true torsion and transverse-shear tractions on the crack (issue 4, physics.md §3.9).

    The paper's strip model loads each strip dy of the front with the beam stress at the mouth,
    uniform over the depth. Here F_y (parabolic across the width), F_z (parabolic through the
    depth, zero at the cracked face) and M_x (St Venant field: τ_xz = 0 on the cracked face, τ_xy
    falling to 0 at the corners) load it with their real through-depth profiles p(x), resolved on
    the slant plane as in §3.4, and K = F_M(s)·(2/π)∫₀^{π/2} p(a sin θ) dθ·√(πa): the crack-face
    kernel (2/√(πa))∫p/√(1 − x²/a²)dx of the edge crack in a half-space under anti-plane load
    (exact, by reflection in the free face) scaled by the strip's uniform-load factor F_M(s)
    (Tada, Paris & Irwin: F_III, F₁, F_II). For mode III this is the exact strip answer to 0.5% for
    a perpendicular crack (an FE solution of the anti-plane strip, benchmarks/crack_tractions_study.py);
    the inclined crack's own strip solution adds κ_III ≈ 1.15–1.22 (INCLINED_MODE3_FACTOR). For
    modes I and II it is exact for uniform loads and an approximation otherwise. F_x, M_y, M_z keep §3.5's
    kernels, which the strip solutions already treat exactly. C̄ = (2/E')∫∫ Σ m_M K_M K_Mᵀ da dy
    stays a Gram matrix (PSD).

    Two corrections the solid's C̄ asks for (benchmarks/solid_crack_compliance.py), opt-in:
    ``strip_inplane = "fe"`` scales the σ_xx loads' kernels depth by depth to the plane-strain FE
    strip of the crack itself (a 45° crack's tension compliance is up to 20% above the handbook
    kernels'); ``strip_rotation = "restrained"`` adds the strip-moment pattern m(y) = g·y as a
    redundant resisted by the two half-bars (3D elasticity), C̄ then being the Schur complement
    of the 7×7 Gram matrix.
    """
    kernels = _exact_kernels(width_m, thickness_m, depth_ratio, material, mouth_sign, lean_sign, options,
                             n_width, n_depth)
    flex = np.zeros((6, 6))
    if kernels is None:
        return flex
    modes, weights, e_prime, aw, _, yw = kernels
    if modes[0].shape[1] == 7:  # strip_rotation = "restrained"
        flex = np.zeros((7, 7))
    for mode_k, weight in zip(modes, weights):
        flex += 2.0 / e_prime * weight * np.einsum("i,iky,ily,y->kl", aw, mode_k, mode_k, yw)
    if flex.shape[0] == 7:
        # Menabrea: the redundant g makes U* stationary with the half-bars' compliance 2 c_side w³/12
        # added to its own: C̄ = C_QQ − C_Qg C_gQ / (C_gg + C_r), a Schur complement (still PSD).
        c_r = 2 * strip_rotation_compliance(width_m, thickness_m, material) * width_m**3 / 12
        flex = flex[:6, :6] - np.outer(flex[:6, 6], flex[6, :6]) / (flex[6, 6] + c_r)
    return 0.5 * (flex + flex.T)


def crack_flexibility_along_front(width_m: float, thickness_m: float, depth_ratio: float, material: Material,
                                  mouth_sign: int = -1, lean_sign: int = 1,
                                  options: CrackModelOptions = CrackModelOptions(tractions="exact"),
                                  n_width: int = 40, n_depth: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Where along the front, and from which mode, :func:`crack_flexibility_exact`'s C̄ comes:
    (y (n_width,), density (3, n_width, 6, 6) per metre of front for modes I, II, III), so that
    Σ_modes ∫ density dy = C̄ (Gauss nodes and weights in y).

    For comparing with a solid's crack-face work along the front (benchmarks/solid_crack_compliance.py).
    With strip_rotation = "restrained" this is the free strips' density: the restraint's rank-one
    correction belongs to no single strip.
    """
    kernels = _exact_kernels(width_m, thickness_m, depth_ratio, material, mouth_sign, lean_sign, options,
                             n_width, n_depth)
    if kernels is None:
        y, _ = _gauss_legendre(n_width)
        return y * width_m / 2, np.zeros((3, n_width, 6, 6))
    modes, weights, e_prime, aw, yq, _ = kernels
    density = np.array([2.0 / e_prime * weight * np.einsum("i,iky,ily->ykl", aw, mode_k[:, :6], mode_k[:, :6])
                        for mode_k, weight in zip(modes, weights)])
    return yq, 0.5 * (density + density.transpose(0, 1, 3, 2))


def _exact_kernels(width_m, thickness_m, depth_ratio, material, mouth_sign, lean_sign, options, n_width, n_depth):
    """The per-mode SIF kernels of :func:`crack_flexibility_exact` on its (depth, width) Gauss grid:
    ([K_I, K_II, K_III] each (n_depth, 6, n_width) — 7 loads with strip_rotation = "restrained",
    the last the redundant g — their 𝒢 weights, E', depth weights, width nodes, width weights),
    or None for a zero depth."""
    w, h = width_m, thickness_m
    phi = math.radians(options.angle_deg)
    c, s_ = math.cos(phi), math.sin(phi)
    sf, sigma = mouth_sign, mouth_sign * lean_sign
    e_prime, m3 = _effective_modulus(material, options)
    area, iz = w * h, h * w**3 / 12
    alpha = depth_ratio * h
    if alpha <= 0.0:
        return None
    # The strip's mode-III compliance for the real inclined crack (uniform-load factor, applied to
    # every traction profile: exact for uniform loads, an approximation for the torsion profile).
    kappa3 = inclined_mode3_factor(depth_ratio, options.angle_deg)
    yq, yw = _gauss_legendre(n_width)
    yq, yw = yq * w / 2, yw * w / 2
    aq, aw = _gauss_legendre(n_depth)
    aq, aw = (aq + 1) * alpha / 2, aw * alpha / 2
    # Through-depth positions of every depth's kernel nodes, (n_depth, n_θ); the torsion field on
    # all of them at once (separable series).
    z_all = sf * (h / 2 - np.outer(aq, np.sin(_TH)) * c)
    txy_mx, txz_mx = (t.reshape(yq.size, aq.size, _TH.size)
                      for t in torsion_stresses_grid(yq, z_all.ravel(), w, h))
    # Every depth node at once (axes: depth i, load k, width y, kernel node θ).
    s = aq * c / h
    f1, f2, fii, fiii = (np.asarray(CORRECTIONS[key](s), float) for key in ("1", "2", "II", "III"))
    root = np.sqrt(math.pi * aq)
    # (2/π)∫₀^{π/2} p(a sin θ) dθ of each traction profile, per unit load, (n_depth, 6, n_width).
    theta_mean = 2 / math.pi * _TW
    p_xy = np.zeros((aq.size, 6, yq.size))
    p_xz = np.zeros((aq.size, 6, yq.size))
    p_xy[:, FY] = 1.5 / area * (1 - (2 * yq / w) ** 2) * theta_mean.sum()  # uniform through the depth
    p_xz[:, FZ] = (1.5 / area * (1 - (2 * z_all / h) ** 2)) @ theta_mean[:, None]  # uniform across
    p_xy[:, MX] = (txy_mx @ theta_mean).T
    p_xz[:, MX] = (txz_mx @ theta_mean).T
    scale = root[:, None, None]
    k = [2 * sigma * c * s_ * p_xz * (f1[:, None, None] * scale),
         (c * c - s_ * s_) * p_xz * (fii[:, None, None] * scale),
         c * p_xy * (fiii[:, None, None] * scale)]
    # §3.5 kernels for the σ_xx loads, evaluated at each depth.
    k[0][:, FX] = (c * c / area * f1 * root)[:, None]
    k[0][:, MY] = (6 * c * c * sf / (w * h * h) * f2 * root)[:, None]
    k[0][:, MZ] = -c * c * np.outer(f1 * root, yq) / iz
    k[1][:, FX] = (-sigma * c * s_ / area * fii * root)[:, None]
    k[1][:, MY] = (-6 * sigma * c * s_ * sf / (w * h * h) * fii * root)[:, None]
    k[1][:, MZ] = sigma * c * s_ * np.outer(fii * root, yq) / iz
    if options.strip_inplane == "fe":  # the crack's own plane-strain strip compliance
        _require_tabulated_poisson(material, "strip_inplane = 'fe'")
        r_n, r_m = (np.sqrt(w2) for w2 in _fe_strip_weights(aq, h, c, s_, sigma, options.angle_deg, depth_ratio))
        for mode in (0, 1):
            k[mode][:, [FX, MZ]] *= r_n[:, None, None]
            k[mode][:, MY] *= r_m[:, None]
    mode_weights = (1.0, 1.0, m3 * kappa3)
    if options.strip_torsion == "solid":  # the 3D solid's torsion compliance
        _require_tabulated_poisson(material, "strip_torsion = 'solid'")
        s_t = np.sqrt(_solid_torsion_weights(k, mode_weights, aq, yw, alpha, h, depth_ratio, w, options.angle_deg))
        for mode in range(3):
            k[mode][:, MX] *= s_t[:, None]
    if options.strip_rotation == "restrained":
        # A seventh, internal load: strip moments m(y) = g·y (per unit width) along the front, the
        # redundant through which the half-bars resist the strips' antisymmetric rotations.
        r_m = r_m if options.strip_inplane == "fe" else np.ones_like(aq)
        g_i = 6 * c * c * sf / (h * h) * np.outer(r_m * f2 * root, yq)
        g_ii = -6 * sigma * c * s_ * sf / (h * h) * np.outer(r_m * fii * root, yq)
        k = [np.concatenate([km, g[:, None, :]], axis=1) for km, g in zip(k, (g_i, g_ii, np.zeros_like(g_i)))]
    return k, mode_weights, e_prime, aw, yq, yw


def crack_flexibility_45(width_m: float, thickness_m: float, depth_ratio: float, material: Material,
                         mouth_sign: int = -1, lean_sign: int = 1,
                         options: CrackModelOptions = CrackModelOptions()) -> np.ndarray:
    """The eleven closed-form entries of C̄ at φ = 45° (physics.md §3.6), for cross-checking.

    Uses the default correction choices (D7 F_1 for shear-induced mode I).
    """
    w, h = width_m, thickness_m
    e_p, m = _effective_modulus(material, options)
    sf, sigma = mouth_sign, mouth_sign * lean_sign
    s_bar = depth_ratio / math.sqrt(2.0)
    i11, i12, i22 = (strip_integral("1", "1", s_bar), strip_integral("1", "2", s_bar),
                     strip_integral("2", "2", s_bar))
    iii, i33 = strip_integral("II", "II", s_bar), strip_integral("III", "III", s_bar)
    g_xz, g_xy = _torsion_coefficients(w, h, mouth_sign)
    pi = math.pi
    c = np.zeros((6, 6))
    c[FX, FX] = pi / (e_p * w) * (i11 + iii)
    c[FX, FZ] = 2 * pi * sigma / (e_p * w) * i11
    c[FX, MY] = 6 * pi * sf / (e_p * w * h) * (i12 + iii)
    c[FZ, FZ] = 4 * pi / (e_p * w) * i11
    c[FZ, MY] = 12 * pi * sigma * sf / (e_p * w * h) * i12
    c[MY, MY] = 36 * pi / (e_p * w * h * h) * (i22 + iii)
    c[MZ, MZ] = 12 * pi / (e_p * w**3) * (i11 + iii)
    c[MZ, MX] = -2 * pi * h * sigma * g_xz / e_p * i11
    c[FY, FY] = 2 * pi * m / (e_p * w) * i33
    c[FY, MX] = 2 * pi * m * h * g_xy / e_p * i33
    c[MX, MX] = pi * h * h * w**3 * g_xz**2 / (3 * e_p) * i11 + 2 * pi * m * h * h * w * g_xy**2 / e_p * i33
    upper = np.triu(c, 1)
    lower = np.tril(c, -1)
    return np.diag(np.diag(c)) + upper + upper.T + lower + lower.T


# ----------------------------------------------------------------------------- element stiffness


def _skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a × b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def cantilever_flexibility(length_m: float, section: SectionProperties, material: Material,
                           cracked_end: str, shear: bool = True) -> np.ndarray:
    """C0 = ∫ Hᵀ D_s⁻¹ H dx of the uncracked element loaded at its cracked end (§3.7, D10, D20).

    ``cracked_end`` is "i" or "j"; the other end is clamped. 3-point Gauss is exact.
    """
    e, g, s, l = material.youngs_modulus_pa, material.shear_modulus_pa, section, length_m
    shear_y = 1.0 / (s.shear_factor_y * g * s.area_m2) if shear else 0.0
    shear_z = 1.0 / (s.shear_factor_z * g * s.area_m2) if shear else 0.0
    d_inv = np.diag([1 / (e * s.area_m2), shear_y, shear_z, 1 / (g * s.torsion_constant_m4),
                     1 / (e * s.second_moment_y_m4), 1 / (e * s.second_moment_z_m4)])
    r_c = np.array([l, 0.0, 0.0]) if cracked_end == "j" else np.zeros(3)
    c0 = np.zeros((6, 6))
    for eta, wt in zip(*np.polynomial.legendre.leggauss(3)):
        x = 0.5 * l * (1.0 + eta)
        h = np.eye(6)
        h[3:, :3] = _skew(r_c - np.array([x, 0.0, 0.0]))
        c0 += 0.5 * l * wt * h.T @ d_inv @ h
    return c0


def equilibrium_matrix(length_m: float, cracked_end: str) -> np.ndarray:
    """T (12×6): nodal forces (i, j) in equilibrium with loads Q at the cracked end (§3.7)."""
    sign = 1.0 if cracked_end == "j" else -1.0
    gamma = np.eye(6)
    gamma[3:, :3] = _skew(np.array([sign * length_m, 0.0, 0.0]))
    if cracked_end == "j":
        return np.vstack([-gamma, np.eye(6)])
    return np.vstack([np.eye(6), -gamma])


def cracked_element_stiffness(length_m: float, width_m: float, thickness_m: float, depth_ratio: float,
                              material: Material, cracked_end: str, mouth_sign: int, lean_sign: int,
                              options: CrackModelOptions = CrackModelOptions(),
                              shear_coefficient: str = "cowper") -> np.ndarray:
    """Local 12×12 K'_ec = T (C0 + C̄)⁻¹ Tᵀ of a rectangular element with a slant crack (Eq. 10).

    ``shear_coefficient`` names the section's (``rectangle_section``) in C0, the uncracked part."""
    section = rectangle_section(width_m, thickness_m, material.poisson_ratio, shear_coefficient)
    c0 = cantilever_flexibility(length_m, section, material, cracked_end, options.c0_shear)
    c_bar = crack_flexibility(width_m, thickness_m, depth_ratio, material, mouth_sign, lean_sign, options)
    t = equilibrium_matrix(length_m, cracked_end)
    k = t @ np.linalg.solve(c0 + c_bar, t.T)
    return 0.5 * (k + k.T)


def mouth_stress_row(length_m: float, width_m: float, thickness_m: float, material: Material,
                     cracked_end: str, mouth_sign: int, c0_shear: bool = True,
                     shear_coefficient: str = "cowper") -> np.ndarray:
    """r (12,) with r·q'_e = F_x/A + 6 s_f M_y/(wh²): the closed-state normal stress at the mouth.

    Q = C0⁻¹ Tᵀ q'_e are the loads at the cracked end in the closed state (D19). They are the
    section resultants (tension positive) when c = j; when c = i the cut face's outward normal
    is +x', so the resultants are −Q. C̄ is quadratic in Q and does not care; this linear
    indicator does (physics.md D19 states it for c = j).
    """
    section = rectangle_section(width_m, thickness_m, material.poisson_ratio, shear_coefficient)
    c0 = cantilever_flexibility(length_m, section, material, cracked_end, c0_shear)
    t = equilibrium_matrix(length_m, cracked_end)
    pick = np.zeros(6)
    pick[FX] = 1.0 / (width_m * thickness_m)
    pick[MY] = 6.0 * mouth_sign / (width_m * thickness_m**2)
    resultant_sign = 1.0 if cracked_end == "j" else -1.0
    return resultant_sign * pick @ np.linalg.solve(c0, t.T)
