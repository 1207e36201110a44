"""Section properties (physics.md §1.5) against closed forms, the series table and the paper's Table 4."""

import math

import pytest

from simulate.errors import InputError
from simulate.paper import TABLE4_ALPHA_PRIME, TABLE4_XI_CORRECTED
from simulate.sections import (
    circle_section,
    cowper_shear_factor_circle,
    cowper_shear_factor_rectangle,
    hutchinson_shear_factor_circle,
    hutchinson_shear_factor_rectangle,
    rectangle_section,
    st_venant_alpha_prime,
    st_venant_beta,
    st_venant_xi,
)

# physics.md §1.5 value table (4 decimals).
SERIES_TABLE = {  # r: (β, α', ξ)
    1.0: (0.1406, 0.2082, 1.000),
    1.5: (0.1958, 0.2310, 0.859),
    2.0: (0.2287, 0.2459, 0.795),
    3.0: (0.2633, 0.2672, 0.753),
    4.0: (0.2808, 0.2817, 0.745),
    10.0: (0.3123, 0.3123, 0.742),
}
CATALAN = 0.915965594177219


def test_circle_properties_closed_form():
    d = 0.048
    s = circle_section(d, 0.3)
    assert s.area_m2 == pytest.approx(math.pi * d**2 / 4, rel=1e-15)
    assert s.second_moment_y_m4 == s.second_moment_z_m4 == pytest.approx(math.pi * d**4 / 64, rel=1e-15)
    assert s.torsion_constant_m4 == s.polar_moment_m4 == pytest.approx(math.pi * d**4 / 32, rel=1e-15)
    assert s.shear_factor_y == pytest.approx(0.8864, abs=1e-4)


def test_rectangle_properties_and_axes():
    w, h = 0.070, 0.041
    s = rectangle_section(w, h, 0.3)
    assert s.area_m2 == pytest.approx(w * h)
    assert s.second_moment_z_m4 == pytest.approx(h * w**3 / 12)  # bending in x'y' (width along y')
    assert s.second_moment_y_m4 == pytest.approx(w * h**3 / 12)
    assert s.polar_moment_m4 == pytest.approx(w * h * (w * w + h * h) / 12)
    assert s.shear_factor_z == pytest.approx(0.8497, abs=1e-4)


def test_cowper_factors():
    assert cowper_shear_factor_circle(0.3) == pytest.approx(6 * 1.3 / 8.8)
    assert cowper_shear_factor_rectangle(0.3) == pytest.approx(13 / 15.3)


@pytest.mark.parametrize("ratio", [0.25, 1.0, 1.71, 3.0, 4.0])
def test_hutchinson_rectangle_is_five_sixths_without_poisson_effect(ratio):
    # ν = 0: no anticlastic coupling, every rectangle gives the classical 5/6 (Hutchinson 2001).
    assert hutchinson_shear_factor_rectangle(1.0, ratio, 0.0) == pytest.approx(5 / 6, rel=1e-12)


@pytest.mark.parametrize("nu", [0.0, 0.25, 0.3, 0.45])
def test_hutchinson_rectangle_narrow_limit(nu):
    # A section narrow across the shear is a plane-stress strip: 5(1+ν)/(6+5ν), the value Stephen
    # (J. Appl. Mech. 2001, discussion of Hutchinson) calls the accepted best for thin rectangles.
    assert hutchinson_shear_factor_rectangle(1.0, 1e-4, nu) == pytest.approx(5 * (1 + nu) / (6 + 5 * nu), rel=1e-6)


def test_hutchinson_square_and_the_web_section():
    s = rectangle_section(0.05, 0.05, 0.3, "hutchinson")
    assert s.shear_factor_y == s.shear_factor_z  # a square has one coefficient
    web = rectangle_section(0.070, 0.041, 0.3, "hutchinson")
    # Shear through the thickness of a section wider than deep is stiffer than a strip's
    # (anticlastic coupling), shear along the width close to the strip's 0.8667.
    assert web.shear_factor_z > s.shear_factor_z > web.shear_factor_y > 5 * 1.3 / 7.5 - 1e-3
    assert rectangle_section(0.070, 0.041, 0.3).shear_factor_z == cowper_shear_factor_rectangle(0.3)


def test_hutchinson_circle_without_poisson_effect_is_cowpers():
    # Both reduce to 6/7 at ν = 0; for ν > 0 Hutchinson's is the larger:
    # (1+ν)(7+6ν) = 7+13ν+6ν² > 7+12ν+4ν².
    assert hutchinson_shear_factor_circle(0.0) == pytest.approx(cowper_shear_factor_circle(0.0), rel=1e-15)
    assert hutchinson_shear_factor_circle(0.3) > cowper_shear_factor_circle(0.3)
    assert circle_section(0.048, 0.3, "hutchinson").shear_factor_y == hutchinson_shear_factor_circle(0.3)


def test_shear_coefficient_bad_names_and_range():
    with pytest.raises(InputError, match="shear_coefficient: unknown 'timoshenko'"):
        rectangle_section(0.07, 0.041, 0.3, "timoshenko")
    with pytest.raises(InputError, match="outside its range"):
        rectangle_section(0.100, 0.020, 0.3, "hutchinson")  # 5× wider than deep: near the pole
    with pytest.raises(InputError, match="outside its range"):
        rectangle_section(0.020, 0.100, 0.3, "hutchinson")  # the same, shear along the width


@pytest.mark.parametrize("r", sorted(SERIES_TABLE))
def test_st_venant_series_table(r):
    beta, alpha, xi = SERIES_TABLE[r]
    assert st_venant_beta(r) == pytest.approx(beta, abs=6e-5)
    assert st_venant_alpha_prime(r) == pytest.approx(alpha, abs=6e-5)
    assert st_venant_xi(r) == pytest.approx(xi, abs=6e-4)


def test_limits_of_a_thin_strip():
    # r → ∞: β, α' → 1/3; ξ → (8/π²)·G with Catalan's constant G (Σ(−1)^k/(2k+1)²).
    assert st_venant_beta(1e4) == pytest.approx(1 / 3, abs=1e-4)
    assert st_venant_alpha_prime(1e4) == pytest.approx(1 / 3, abs=1e-4)
    assert st_venant_xi(1e4) == pytest.approx(8 / math.pi**2 * CATALAN, abs=1e-4)


@pytest.mark.parametrize("r", [1.0, 1.7, 2.5, 4.0, 10.0])
def test_beta_against_roark(r):
    roark = (1 - 0.63 / r + 0.052 / r**5) / 3
    assert st_venant_beta(r) == pytest.approx(roark, rel=5e-3)


@pytest.mark.parametrize("r", sorted(TABLE4_ALPHA_PRIME))
def test_paper_table4_alpha_prime_is_the_stress_coefficient(r):
    # Within one unit of the last printed digit: at r = 6 and 10 the series gives 0.2984 and
    # 0.3123 where the paper prints 0.299 and 0.313 (older tables rounded up).
    assert st_venant_alpha_prime(r) == pytest.approx(TABLE4_ALPHA_PRIME[r], abs=1e-3)


@pytest.mark.parametrize("r", sorted(TABLE4_XI_CORRECTED))
def test_paper_table4_xi_corrected_columns(r):
    assert st_venant_xi(r) == pytest.approx(TABLE4_XI_CORRECTED[r], abs=6e-3)


def test_torsion_constant_uses_beta_not_alpha_prime():
    s = rectangle_section(0.05, 0.05, 0.3)
    assert s.torsion_constant_m4 == pytest.approx(0.1406 * 0.05**4, rel=1e-3)
    # Using Table 4's α' would over-stiffen a square by 48% (physics.md §1.5).
    assert st_venant_alpha_prime(1.0) / st_venant_beta(1.0) == pytest.approx(1.48, abs=0.01)
    # Orientation does not matter for J_t.
    assert rectangle_section(0.07, 0.041, 0.3).torsion_constant_m4 == pytest.approx(
        rectangle_section(0.041, 0.07, 0.3).torsion_constant_m4, rel=1e-15)


def test_t3_8_section_constants_of_the_cracked_web():
    r = 70 / 41
    assert st_venant_alpha_prime(r) == pytest.approx(0.2377, abs=1e-4)
    assert st_venant_xi(r) == pytest.approx(0.8262, abs=1e-4)
    assert st_venant_beta(r) == pytest.approx(0.2114, abs=1e-4)
    assert rectangle_section(0.070, 0.041, 0.3).torsion_constant_m4 == pytest.approx(1.020e-6, rel=1e-3)
