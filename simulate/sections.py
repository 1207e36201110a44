"""Cross-section properties of crankshaft members (physics.md §1.5).

Two shapes occur: solid circles (journals, pins, shaft ends) and solid rectangles (crank-web
sections). Everything is SI. The rectangle's width ``w`` lies along the element's local
``e2`` axis and its thickness ``h`` along ``e3`` (physics.md §0.4), so ``I_z = h w³/12`` is the
second moment for bending in the local x'y' plane and ``I_y = w h³/12`` for x'z'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .errors import InputError

# Odd terms n = 1, 3, …, 99 of the St Venant series (physics.md §1.5).
_ODD_N = np.arange(1, 100, 2, dtype=float)
# cosh/tanh arguments above this are saturated: cosh overflows near 710 and the terms are 0 anyway.
_COSH_ARG_CAP = 700.0


@dataclass(frozen=True)
class Material:
    """Linear elastic isotropic material (physics.md §0.6, default D1: steel)."""

    youngs_modulus_pa: float = 2.10e11
    poisson_ratio: float = 0.3
    density_kg_m3: float = 7850.0

    @property
    def shear_modulus_pa(self) -> float:
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class SectionProperties:
    """Beam section constants in the element's local axes (SI units).

    ``shear_factor_y``/``shear_factor_z`` are the Timoshenko shear coefficients for shear along
    local y'/z'; ``polar_moment_m4`` (I_p = I_y + I_z) is used for the torsional *inertia*, the
    St Venant ``torsion_constant_m4`` (J_t) for the torsional *stiffness*.
    """

    area_m2: float
    second_moment_y_m4: float
    second_moment_z_m4: float
    torsion_constant_m4: float
    polar_moment_m4: float
    shear_factor_y: float
    shear_factor_z: float


def cowper_shear_factor_circle(poisson_ratio: float) -> float:
    """Cowper's shear coefficient of a solid circle, 6(1+ν)/(7+6ν) (physics.md §1.5, D2)."""
    nu = poisson_ratio
    return 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)


def cowper_shear_factor_rectangle(poisson_ratio: float) -> float:
    """Cowper's shear coefficient of a solid rectangle, 10(1+ν)/(12+11ν) (physics.md §1.5, D2)."""
    nu = poisson_ratio
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


# Hutchinson's rectangle coefficient has a pole where the section is about 5.5× wider (across the
# shear) than deep (along it) at ν = 0.3 and turns negative beyond: a wide section's anticlastic
# stiffening lumped into the shear term. Past 4 it stops describing a beam (the 100 × 25 mm bar's
# higher bending modes come out 1.8% stiff against a solid, docs/validation.md); the option refuses it there.
HUTCHINSON_MAX_WIDTH_RATIO = 4.0
SHEAR_COEFFICIENTS = ("cowper", "hutchinson")
_HUTCHINSON_TERMS = np.arange(1, 4001, dtype=float)  # tail ~ n⁻⁴: the sum is exact to ~1e-12


def hutchinson_shear_factor_circle(poisson_ratio: float) -> float:
    """Hutchinson's (and Stephen's) shear coefficient of a solid circle, 6(1+ν)²/(7+12ν+4ν²).

    J. R. Hutchinson, "Shear coefficients for Timoshenko beam theory", J. Appl. Mech. 68 (2001)
    87–92; the same expression as N. G. Stephen, J. Appl. Mech. 47 (1980) 121–127."""
    nu = poisson_ratio
    return 6.0 * (1.0 + nu) ** 2 / (7.0 + 12.0 * nu + 4.0 * nu * nu)


def hutchinson_shear_factor_rectangle(depth_m: float, width_m: float, poisson_ratio: float) -> float:
    """Hutchinson's shear coefficient of a solid rectangle for shear along ``depth_m``.

    ``width_m`` is the side across the shear. Hutchinson (2001), rectangle of depth 2a and width
    2b, identical to Stephen & Levinson's (J. Sound Vib. 67 (1979) 293–305):
    k = −2(1+ν) / [9 C₄/(4a⁵b) + ν(1 − b²/a²)],
    C₄ = (4/45) a³b (−12a² − 15νa² + 5νb²) + Σₙ 16ν²b⁵ (nπa − b tanh(nπa/b)) / ((nπ)⁵ (1+ν)).
    Limits: 5/6 at ν = 0 for any shape; 5(1+ν)/(6+5ν) for a narrow section (b → 0)."""
    ratio = width_m / depth_m
    if not 0.0 < ratio <= HUTCHINSON_MAX_WIDTH_RATIO:
        raise InputError(f"shear_coefficient hutchinson: a rectangle {width_m * 1e3:g} mm wide across the shear "
                         f"and {depth_m * 1e3:g} mm deep along it (ratio {ratio:.3g}) is outside its range "
                         f"(0, {HUTCHINSON_MAX_WIDTH_RATIO:g}]; use cowper")
    return _hutchinson_rectangle(float(ratio), float(poisson_ratio))


@lru_cache(maxsize=256)  # the assembly asks for each web section once per element
def _hutchinson_rectangle(ratio: float, nu: float) -> float:
    a, b = 1.0, ratio  # k depends on b/a only
    n_pi = _HUTCHINSON_TERMS * math.pi
    series = np.sum(16.0 * nu**2 * b**5 * (n_pi * a - b * np.tanh(n_pi * a / b))
                    / (n_pi**5 * (1.0 + nu)))
    c4 = 4.0 / 45.0 * a**3 * b * (-12.0 * a**2 - 15.0 * nu * a**2 + 5.0 * nu * b**2) + series
    return float(-2.0 * (1.0 + nu) / (9.0 * c4 / (4.0 * a**5 * b) + nu * (1.0 - b**2 / a**2)))


def _check_shear_coefficient(name: str) -> str:
    if name not in SHEAR_COEFFICIENTS:
        raise InputError(f"shear_coefficient: unknown {name!r}; expected one of {', '.join(SHEAR_COEFFICIENTS)}")
    return name


def circle_section(diameter_m: float, poisson_ratio: float, shear_coefficient: str = "cowper") -> SectionProperties:
    """Solid circle of diameter ``diameter_m`` (physics.md §1.5): J_t = I_p = πd⁴/32.

    ``shear_coefficient``: "cowper" (physics.md D2) or "hutchinson" (an option; see the rectangle)."""
    d = diameter_m
    area = math.pi * d**2 / 4.0
    second = math.pi * d**4 / 64.0
    if _check_shear_coefficient(shear_coefficient) == "hutchinson":
        k = hutchinson_shear_factor_circle(poisson_ratio)
    else:
        k = cowper_shear_factor_circle(poisson_ratio)
    return SectionProperties(area, second, second, 2.0 * second, 2.0 * second, k, k)


def st_venant_beta(aspect_ratio: float) -> float:
    """Torsion *stiffness* coefficient β(r) of a rectangle, J_t = β b c³, r = b/c ≥ 1 (§1.5)."""
    r = _check_aspect(aspect_ratio)
    arg = np.minimum(_ODD_N * math.pi * r / 2.0, _COSH_ARG_CAP)
    series = np.sum(np.tanh(arg) / _ODD_N**5)
    return (1.0 - 192.0 / (math.pi**5 * r) * series) / 3.0


def st_venant_kappa_tau(aspect_ratio: float) -> float:
    """κ_τ(r) = 1 − (8/π²) Σ 1/(n² cosh(nπr/2)) (physics.md §1.5)."""
    r = _check_aspect(aspect_ratio)
    arg = np.minimum(_ODD_N * math.pi * r / 2.0, _COSH_ARG_CAP)
    return 1.0 - 8.0 / math.pi**2 * np.sum(1.0 / (_ODD_N**2 * np.cosh(arg)))


def st_venant_alpha_prime(aspect_ratio: float) -> float:
    """Torsion *stress* coefficient α'(r) = β/κ_τ, τ_max = T/(α' b c²) — the paper's Table 4 α'."""
    return st_venant_beta(aspect_ratio) / st_venant_kappa_tau(aspect_ratio)


def st_venant_xi(aspect_ratio: float) -> float:
    """ξ(r): shear stress at the middle of the short sides over τ_max (Table 4's ζ, §1.5)."""
    r = _check_aspect(aspect_ratio)
    arg = np.minimum(_ODD_N * math.pi * r / 2.0, _COSH_ARG_CAP)
    signs = np.where(((_ODD_N - 1) / 2) % 2 == 0, 1.0, -1.0)
    series = np.sum(signs * np.tanh(arg) / _ODD_N**2)
    return 8.0 / (math.pi**2 * st_venant_kappa_tau(r)) * series


def rectangle_torsion_constant(width_m: float, thickness_m: float) -> float:
    """St Venant torsion constant J_t = β(b/c) b c³ with b = max, c = min side (§1.5)."""
    b, c = max(width_m, thickness_m), min(width_m, thickness_m)
    return st_venant_beta(b / c) * b * c**3


def rectangle_section(width_m: float, thickness_m: float, poisson_ratio: float,
                      shear_coefficient: str = "cowper") -> SectionProperties:
    """Solid rectangle, width along local e2, thickness along e3 (physics.md §1.5).

    ``shear_coefficient``: "cowper" — 10(1+ν)/(12+11ν) in both directions (physics.md D2, the
    default); "hutchinson" — Hutchinson's aspect-dependent value per direction (shear along e2:
    depth w across h; along e3: depth h across w). On the 400 × 70 × 41 mm bar Hutchinson's puts
    the first four x–z bending frequencies within 0.2% of a C3D10 solid's, Cowper's 0.08–0.53%
    low (docs/validation.md, "The crack element against 3D solids")."""
    w, h = width_m, thickness_m
    if _check_shear_coefficient(shear_coefficient) == "hutchinson":
        k_y = hutchinson_shear_factor_rectangle(w, h, poisson_ratio)
        k_z = hutchinson_shear_factor_rectangle(h, w, poisson_ratio)
    else:
        k_y = k_z = cowper_shear_factor_rectangle(poisson_ratio)
    iz = h * w**3 / 12.0
    iy = w * h**3 / 12.0
    return SectionProperties(w * h, iy, iz, rectangle_torsion_constant(w, h), iy + iz, k_y, k_z)


def _check_aspect(aspect_ratio: float) -> float:
    # Internal guard: callers pass b/c with b ≥ c; a smaller value is a programming error.
    if not aspect_ratio >= 1.0:
        raise ValueError(f"aspect ratio must be ≥ 1 (long side / short side), got {aspect_ratio}")
    return float(aspect_ratio)
