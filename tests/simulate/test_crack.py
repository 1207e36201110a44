"""The slant-crack element (physics.md §3.8, T3.1–T3.8)."""

import math

import numpy as np
import pytest

from simulate.crack import (
    FX,
    FY,
    FZ,
    MX,
    MY,
    MZ,
    LINEARIZED,
    PAPER_LITERAL,
    CrackModelOptions,
    correction_f1,
    correction_f2,
    correction_fii,
    correction_fiii,
    crack_flexibility,
    crack_flexibility_45,
    cracked_element_stiffness,
    strip_integral,
)
from simulate.elements import beam2_stiffness, timoshenko3_stiffness
from simulate.errors import InputError
from simulate.sections import Material, rectangle_section

STEEL = Material()
W, H, L = 0.070, 0.041, 0.0195  # the paper's element 16
WEB = rectangle_section(W, H, STEEL.poisson_ratio)
E_PRIME = STEEL.youngs_modulus_pa / (1 - STEEL.poisson_ratio**2)
PATTERN = np.array([[1, 0, 1, 0, 1, 0], [0, 1, 0, 1, 0, 0], [1, 0, 1, 0, 1, 0],
                    [0, 1, 0, 1, 0, 1], [1, 0, 1, 0, 1, 0], [0, 0, 0, 1, 0, 1]], bool)


def k_ec(depth, end="i", options=CrackModelOptions(), mouth=-1, lean=1):
    return cracked_element_stiffness(L, W, H, depth, STEEL, end, mouth, lean, options)


def test_correction_function_limits():
    for f in (correction_f1, correction_f2, correction_fii):
        assert float(f(1e-9)) == pytest.approx(1.122, abs=2e-3)
    assert float(correction_fiii(0.0)) == pytest.approx(1.0)
    # The series branch joins the closed form smoothly.
    assert float(correction_fiii(0.999e-6)) == pytest.approx(float(correction_fiii(1.001e-6)), rel=1e-9)


def test_strip_integrals_against_prototype():
    # physics.md §3.6 table (prototype values of I_ab at a_r = 0.1, 0.2, 0.4).
    table = {0.1: (3.2864e-3, 3.0792e-3, 2.8865e-3, 3.1507e-3, 2.5052e-3),
             0.2: (1.4275e-2, 1.2504e-2, 1.0977e-2, 1.2650e-2, 1.0083e-2),
             0.4: (7.5370e-2, 5.7308e-2, 4.3929e-2, 5.1530e-2, 4.1390e-2)}
    for ar, values in table.items():
        s = ar / math.sqrt(2)
        got = [strip_integral(a, b, s) for a, b in (("1", "1"), ("1", "2"), ("2", "2"), ("II", "II"), ("III", "III"))]
        assert np.allclose(got, values, rtol=2e-4)


# ----------------------------------------------------------------------------- T3.1, T3.2


@pytest.mark.parametrize("end", ["i", "j"])
def test_t3_1_closed_crack_without_shear_is_euler_bernoulli(end):
    k = k_ec(0.0, end, CrackModelOptions(c0_shear=False))
    ref = beam2_stiffness(L, WEB, STEEL.youngs_modulus_pa, STEEL.shear_modulus_pa, shear_deformation=False)
    assert np.allclose(k, ref, rtol=0, atol=1e-12 * abs(ref).max())


@pytest.mark.parametrize("end", ["i", "j"])
def test_t3_2_closed_crack_with_shear_is_the_condensed_timoshenko_element(end):
    k = k_ec(0.0, end)
    ref = beam2_stiffness(L, WEB, STEEL.youngs_modulus_pa, STEEL.shear_modulus_pa, shear_deformation=True)
    assert np.allclose(k, ref, rtol=0, atol=1e-12 * abs(ref).max())
    k3 = timoshenko3_stiffness(L, WEB, STEEL.youngs_modulus_pa, STEEL.shear_modulus_pa)
    ends, mid = np.r_[0:6, 12:18], np.arange(6, 12)
    condensed = k3[np.ix_(ends, ends)] - k3[np.ix_(ends, mid)] @ np.linalg.solve(k3[np.ix_(mid, mid)], k3[np.ix_(mid, ends)])
    assert np.allclose(k, condensed, rtol=0, atol=1e-12 * abs(ref).max())


# ----------------------------------------------------------------------------- T3.3, T3.4


DEPTHS = [0.0, 0.02, 0.04, 0.1, 0.2, 0.4, 0.6]


FORMS = {"exact": CrackModelOptions(), "linearized": CrackModelOptions(tractions="linearized"),
         "restrained": CrackModelOptions(strip_inplane="fe", strip_rotation="restrained"),
         "calibrated": CrackModelOptions(strip_inplane="fe", strip_rotation="restrained", strip_torsion="solid")}
BOTH_TRACTIONS = pytest.mark.parametrize("tractions", list(FORMS))


@BOTH_TRACTIONS
@pytest.mark.parametrize("end", ["i", "j"])
@pytest.mark.parametrize("depth", DEPTHS)
def test_t3_3_symmetric_six_rigid_modes_no_negative(depth, end, tractions):
    k = k_ec(depth, end, FORMS[tractions])
    scale = abs(k).max()
    assert np.allclose(k, k.T, rtol=0, atol=1e-12 * scale)
    lam = np.linalg.eigvalsh(k)
    assert np.sum(np.abs(lam) < 1e-9 * lam.max()) == 6
    assert lam.min() > -1e-12 * lam.max()


@BOTH_TRACTIONS
def test_t3_4_stiffness_decreases_in_loewner_order_and_flexibility_grows(tractions):
    options = FORMS[tractions]
    stiffness = [k_ec(a, options=options) for a in DEPTHS]
    for k1, k2 in zip(stiffness, stiffness[1:]):
        assert np.linalg.eigvalsh(k1 - k2).min() >= -1e-12 * abs(k1).max()
    diag = np.array([np.diag(crack_flexibility(W, H, a, STEEL, options=options)) for a in DEPTHS])
    assert np.all(np.diff(diag, axis=0) > 0)


# ----------------------------------------------------------------------------- T3.5, T3.7


@BOTH_TRACTIONS
@pytest.mark.parametrize("depth", [0.05, 0.2, 0.4, 0.6])
def test_t3_5_psd_and_sparsity(depth, tractions):
    options = FORMS[tractions]
    c = crack_flexibility(W, H, depth, STEEL, -1, 1, options)
    assert np.linalg.eigvalsh(c).min() >= -1e-15 * abs(c).max()
    assert np.array_equal(np.abs(c) > 1e-12 * np.sqrt(np.outer(np.diag(c), np.diag(c))), PATTERN)
    flipped = crack_flexibility(W, H, depth, STEEL, -1, -1, options)
    odd = {(FX, FZ), (FZ, MY), (MZ, MX)}
    for i in range(6):
        for j in range(6):
            sign = -1 if (i, j) in odd or (j, i) in odd else 1
            assert flipped[i, j] == pytest.approx(sign * c[i, j], rel=1e-12, abs=1e-12 * math.sqrt(c[i, i] * c[j, j]))


@pytest.mark.parametrize("mouth,lean", [(-1, 1), (1, 1), (1, -1), (-1, -1)])
@pytest.mark.parametrize("depth", [0.02, 0.1, 0.4, 0.8])
def test_t3_7_closed_forms_at_45_degrees_match_the_kernel_assembly(depth, mouth, lean):
    kernel = crack_flexibility(W, H, depth, STEEL, mouth, lean, LINEARIZED)
    closed = crack_flexibility_45(W, H, depth, STEEL, mouth, lean, LINEARIZED)
    assert np.allclose(kernel, closed, rtol=0, atol=1e-12 * abs(kernel).max())


def test_t3_7_closed_forms_for_a_tall_section_branch():
    # w < h selects the other torsion branch (D8).
    kernel = crack_flexibility(0.03, 0.05, 0.3, STEEL, 1, 1, LINEARIZED)
    closed = crack_flexibility_45(0.03, 0.05, 0.3, STEEL, 1, 1, LINEARIZED)
    assert np.allclose(kernel, closed, rtol=0, atol=1e-12 * abs(kernel).max())


# ----------------------------------------------------------------------------- T3.6


def ostachowicz_krawczuk(s):
    return (0.6272 * s**2 - 1.04533 * s**3 + 4.5948 * s**4 - 9.9736 * s**5 + 20.2948 * s**6
            - 33.0351 * s**7 + 47.1063 * s**8 - 40.7556 * s**9 + 19.6 * s**10)


def dimarogonas(s):
    return (1.8624 * s**2 - 3.95 * s**3 + 16.375 * s**4 - 37.226 * s**5 + 76.81 * s**6
            - 126.9 * s**7 + 172 * s**8 - 143.97 * s**9 + 66.56 * s**10)


@pytest.mark.parametrize("s", [0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
def test_t3_6_straight_crack_against_published_fits(s):
    straight = CrackModelOptions(angle_deg=0.0)
    c = crack_flexibility(W, H, s, STEEL, -1, 1, straight)[MY, MY]
    assert c == pytest.approx(72 * math.pi / (E_PRIME * W * H * H) * strip_integral("2", "2", s), rel=1e-12)
    iy = W * H**3 / 12
    ok = 6 * math.pi * (1 - STEEL.poisson_ratio**2) * H / (STEEL.youngs_modulus_pa * iy) * ostachowicz_krawczuk(s)
    assert 0.96 <= c / ok <= 1.02
    if s <= 0.4:
        dim = 5.346 * H / (STEEL.youngs_modulus_pa * iy) * dimarogonas(s)
        assert 1.05 < c / dim < 1.20


def test_t3_6_small_depth_asymptote():
    s = 1e-3
    c = crack_flexibility(W, H, s, STEEL, -1, 1, CrackModelOptions(angle_deg=0.0))[MY, MY]
    assert c == pytest.approx(36 * math.pi * 1.122**2 * s**2 / (E_PRIME * W * H * H), rel=5e-3)


# ----------------------------------------------------------------------------- T3.8 and options


def test_t3_8_regression_of_the_paper_element():
    diag = np.diag(crack_flexibility(W, H, 0.4, STEEL, -1, 1, LINEARIZED))
    expected = [2.468e-11, 2.300e-11, 5.863e-11, 3.826e-7, 3.976e-7, 6.044e-8]
    assert np.allclose(diag, expected, rtol=1e-3)


def test_stiffness_ratios_at_depth_0_4_with_and_without_shear():
    # physics.md §3.7 (prototype): cracked/uncracked diagonal stiffness of (Fx, Fy, Fz, Mx, My, Mz).
    def ratios(options):  # diagonal of C_c⁻¹ = the cantilever stiffness at the cracked end
        return np.diag(np.linalg.inv(_c_total(0.4, options))) / np.diag(np.linalg.inv(_c_total(0.0, options)))
    assert np.allclose(ratios(LINEARIZED), [0.775, 0.884, 0.768, 0.452, 0.516, 0.601], atol=2e-3)
    assert np.allclose(ratios(CrackModelOptions(c0_shear=False, tractions="linearized")), [0.777, 0.159, 0.186, 0.740, 0.232, 0.230], atol=2e-3)


def _c_total(depth, options):
    from simulate.crack import cantilever_flexibility

    return cantilever_flexibility(L, WEB, STEEL, "i", options.c0_shear) + crack_flexibility(W, H, depth, STEEL, -1, 1, options)


def test_paper_literal_options_change_the_flexibility():
    default = crack_flexibility(W, H, 0.3, STEEL, options=LINEARIZED)
    paper = crack_flexibility(W, H, 0.3, STEEL, options=PAPER_LITERAL)
    # m = 1 + ν instead of 1/(1 − ν): the mode-III terms shrink by (1.3)(0.7) = 0.91.
    assert paper[FY, FY] / default[FY, FY] == pytest.approx(1.3 * 0.7, rel=1e-12)
    assert paper[FX, FX] == pytest.approx(default[FX, FX], rel=1e-12)  # no shear-driven mode I in F_x
    assert paper[FZ, FZ] != pytest.approx(default[FZ, FZ], rel=1e-3)  # F_II for K_I3 (D7)
    with pytest.raises(ValueError):
        CrackModelOptions(plane="membrane")


# ----------------------------------------------------------------------------- exact tractions (issue 4)


from simulate.crack import inclined_mode3_factor, torsion_stresses, torsion_stresses_grid  # noqa: E402
from simulate.sections import st_venant_alpha_prime  # noqa: E402


@pytest.mark.parametrize("w,h", [(0.070, 0.041), (0.030, 0.050), (0.040, 0.040)])
def test_torsion_field_carries_unit_torque_and_leaves_the_faces_free(w, h):
    yq, yw = np.polynomial.legendre.leggauss(80)
    y, z = np.meshgrid(yq * w / 2, yq * h / 2, indexing="ij")
    txy, txz = torsion_stresses(y, z, w, h)
    torque = np.sum((y * txz - z * txy) * np.outer(yw * w / 2, yw * h / 2))
    assert torque == pytest.approx(1.0, rel=1e-6)
    edge = np.linspace(-0.5, 0.5, 9)
    assert np.abs(torsion_stresses(edge * w, np.full(9, h / 2), w, h)[1]).max() < 1e-9  # τ_xz = 0 on z = h/2
    assert np.abs(torsion_stresses(np.full(9, w / 2), edge * h, w, h)[0]).max() < 1e-9  # τ_xy = 0 on y = w/2
    b, c = max(w, h), min(w, h)
    tau_max = np.max(np.abs(torsion_stresses(np.zeros(1), np.array([h / 2]), w, h)[0])) if w >= h else \
        np.max(np.abs(torsion_stresses(np.array([w / 2]), np.zeros(1), w, h)[1]))
    assert tau_max == pytest.approx(1 / (st_venant_alpha_prime(b / c) * b * c * c), rel=2e-3)


@pytest.mark.parametrize("depth", [0.05, 0.2, 0.4])
def test_exact_tractions_flexibility(depth):
    paper = crack_flexibility(W, H, depth, STEEL, -1, 1, LINEARIZED)
    exact = crack_flexibility(W, H, depth, STEEL, -1, 1)  # the default
    assert np.allclose(exact, exact.T)
    assert np.linalg.eigvalsh(exact).min() >= -1e-12 * abs(exact).max()
    sxx = np.ix_([FX, MY, MZ], [FX, MY, MZ])
    assert np.allclose(exact[sxx], paper[sxx], rtol=1e-10)  # the σ_xx loads keep §3.5's kernels
    # F_y: parabolic across the width instead of uniform, ∫(3/2(1 − η²))² dη/1 = 6/5 of the energy,
    # times the inclined crack's own mode-III factor κ_III (uniform through the depth: exact).
    assert exact[FY, FY] / paper[FY, FY] == pytest.approx(1.2 * inclined_mode3_factor(depth, 45.0), rel=1e-2)
    # Torsion and F_z: the real stresses vanish on the cracked face, so much less compliance.
    assert exact[MX, MX] < 0.5 * paper[MX, MX] and exact[FZ, FZ] < 0.5 * paper[FZ, FZ]


def test_exact_tractions_flexibility_grows_with_depth():
    diag = np.array([np.diag(crack_flexibility(W, H, a, STEEL, -1, 1)) for a in (0.05, 0.1, 0.2, 0.4)])
    assert np.all(np.diff(diag, axis=0) > 0)


def _exact_flexibility_depth_by_depth(w, h, depth_ratio, material, sf, sl, n_width=40, n_depth=24):
    """The slow form of crack_flexibility_exact: one depth node at a time, the torsion field from the
    pointwise series, each kernel K = F_M (2/π)∫p(a sin θ)dθ √(πa) assembled load by load."""
    from simulate import crack as cr

    phi = math.radians(45.0)
    c, s_ = math.cos(phi), math.sin(phi)
    sigma = sf * sl
    e_prime, m3 = cr._effective_modulus(material, cr.CrackModelOptions())
    kappa3 = inclined_mode3_factor(depth_ratio, 45.0)
    area, iz, alpha = w * h, h * w**3 / 12, depth_ratio * h
    yq, yw = np.polynomial.legendre.leggauss(n_width)
    yq, yw = yq * w / 2, yw * w / 2
    aq, aw = np.polynomial.legendre.leggauss(n_depth)
    aq, aw = (aq + 1) * alpha / 2, aw * alpha / 2
    flex = np.zeros((6, 6))
    for a, wa in zip(aq, aw):
        s = a * c / h
        f = {key: float(cr.CORRECTIONS[key](s)) for key in ("1", "2", "II", "III")}
        k = np.zeros((3, 6, n_width))
        for iy, y in enumerate(yq):
            z = sf * (h / 2 - a * np.sin(cr._TH) * c)
            txy_t, txz_t = torsion_stresses(np.full(z.size, y), z, w, h)
            txy = {FY: 1.5 / area * (1 - (2 * y / w) ** 2) * np.ones_like(z), MX: txy_t}
            txz = {FZ: 1.5 / area * (1 - (2 * z / h) ** 2), MX: txz_t}
            for load, prof in txz.items():
                mean = 2 / math.pi * (prof @ cr._TW)
                k[0, load, iy] = 2 * sigma * c * s_ * mean * f["1"]
                k[1, load, iy] = (c * c - s_ * s_) * mean * f["II"]
            for load, prof in txy.items():
                k[2, load, iy] = c * (2 / math.pi * (prof @ cr._TW)) * f["III"]
            k[0, FX, iy] = c * c / area * f["1"]
            k[0, MY, iy] = 6 * c * c * sf / (w * h * h) * f["2"]
            k[0, MZ, iy] = -c * c * y / iz * f["1"]
            k[1, FX, iy] = -sigma * c * s_ / area * f["II"]
            k[1, MY, iy] = -6 * sigma * c * s_ * sf / (w * h * h) * f["II"]
            k[1, MZ, iy] = sigma * c * s_ * y / iz * f["II"]
        k *= math.sqrt(math.pi * a)
        for mode, weight in zip(k, (1.0, 1.0, m3 * kappa3)):
            flex += 2.0 / e_prime * weight * wa * (mode * yw) @ mode.T
    return 0.5 * (flex + flex.T)


@pytest.mark.parametrize("depth,sf,sl", [(0.05, -1, 1), (0.3, 1, 1), (0.45, -1, -1)])
def test_exact_tractions_flexibility_equals_its_depth_by_depth_form(depth, sf, sl):
    from simulate.crack import crack_flexibility_exact

    fast = crack_flexibility_exact(W, H, depth, STEEL, sf, sl)
    slow = _exact_flexibility_depth_by_depth(W, H, depth, STEEL, sf, sl)
    assert np.allclose(fast, slow, rtol=0, atol=1e-10 * np.abs(slow).max())


@pytest.mark.parametrize("w,h", [(0.070, 0.041), (0.030, 0.050)])
def test_separable_torsion_grid_equals_the_pointwise_series(w, h):
    y, z = np.linspace(-w / 2, w / 2, 13), np.linspace(-h / 2, h / 2, 11)
    slow = np.array(torsion_stresses(*np.meshgrid(y, z, indexing="ij"), w, h))
    fast = np.array(torsion_stresses_grid(y, z, w, h))
    assert np.allclose(fast, slow, rtol=0, atol=1e-12 * abs(slow).max())


@pytest.mark.parametrize("depth", [0.1, 0.4])
def test_exact_tractions_flexibility_converges_with_quadrature(depth):
    from simulate.crack import crack_flexibility_exact

    coarse = crack_flexibility_exact(W, H, depth, STEEL, -1, 1)
    fine = crack_flexibility_exact(W, H, depth, STEEL, -1, 1, n_width=80, n_depth=48)
    d = np.sqrt(np.outer(np.diag(fine), np.diag(fine)))
    assert np.abs(coarse - fine).max() / d.max() < 2e-3
    assert np.allclose(np.diag(coarse), np.diag(fine), rtol=2e-3)


def test_exact_tractions_need_a_tabulated_angle():
    with pytest.raises(ValueError, match="angle_deg"):
        CrackModelOptions(angle_deg=30.0)
    assert CrackModelOptions(angle_deg=30.0, tractions="linearized").angle_deg == 30.0


def test_inclined_mode3_factor_is_one_for_a_straight_crack_and_rises_with_depth():
    assert inclined_mode3_factor(0.4, 0.0) == 1.0
    values = [inclined_mode3_factor(d, 45.0) for d in (0.05, 0.2, 0.6, 1.1)]
    assert np.all(np.diff(values) > 0) and 1.1 < values[0] < values[-1] < 1.25


def test_flexibility_along_the_front_adds_up_and_has_each_load_profile():
    """crack_flexibility_along_front splits C̄ by mode and position on the front: its integral is
    C̄; a uniform load (F_x) loads every strip alike, M_z's stress ∝ y gives a density ∝ y², the
    torsion's mode-III traction τ_xy vanishes on the short sides and F_y acts in mode III only."""
    from simulate.crack import crack_flexibility_along_front, crack_flexibility_exact

    y, density = crack_flexibility_along_front(W, H, 0.3, STEEL, -1, 1)
    weights = np.polynomial.legendre.leggauss(y.size)[1] * W / 2
    total = np.einsum("y,mykl->kl", weights, density)
    exact = crack_flexibility_exact(W, H, 0.3, STEEL, -1, 1)
    assert np.allclose(total, exact, rtol=0, atol=1e-13 * np.abs(exact).max())
    fx = density[:, :, FX, FX].sum(0)
    assert np.allclose(fx, fx[0], rtol=1e-12)
    mz = density[:, :, MZ, MZ].sum(0)
    assert np.allclose(mz / y**2, mz[0] / y[0] ** 2, rtol=1e-12)
    mode3_mx = density[2, :, MX, MX]
    assert mode3_mx[0] < 0.02 * mode3_mx.max() and mode3_mx[y.size // 2] > 0.9 * mode3_mx.max()
    assert np.abs(density[:2, :, FY, FY]).max() == 0.0 and density[2, :, FY, FY].min() > 0


def test_strip_rotation_restraint_is_the_schur_complement_of_the_free_strips():
    """With the 3D half-bars' compliance c_side → ∞ the restrained element is the free one, with
    c_side → 0 the strips' antisymmetric rotation is locked: C̄_MzMz falls by the share of the
    strips' tension–bending coupling, C_Nm²/(C_NN C_mm) of the strip (F₁, F₂, F_II kernels), and
    the loads whose kernels are even across the width (F_x, F_y, F_z, M_y) keep their entries."""
    from unittest import mock

    import simulate.crack as cr

    free = crack_flexibility(W, H, 0.3, STEEL, -1, 1, CrackModelOptions())
    restrained = crack_flexibility(W, H, 0.3, STEEL, -1, 1, CrackModelOptions(strip_rotation="restrained"))
    even = [FX, FY, FZ, MY]
    assert np.allclose(restrained[np.ix_(even, even)], free[np.ix_(even, even)], rtol=1e-12, atol=0)
    assert restrained[MZ, MZ] < free[MZ, MZ] and restrained[MX, MX] < free[MX, MX]
    with mock.patch.object(cr, "strip_rotation_compliance", return_value=1e9):
        loose = crack_flexibility(W, H, 0.3, STEEL, -1, 1, CrackModelOptions(strip_rotation="restrained"))
    assert np.allclose(loose, free, rtol=1e-9, atol=1e-9 * np.abs(free).max())
    with mock.patch.object(cr, "strip_rotation_compliance", return_value=0.0):
        locked = crack_flexibility(W, H, 0.3, STEEL, -1, 1, CrackModelOptions(strip_rotation="restrained"))
    strip = cr.strip_inplane_compliance(H, 0.3, STEEL, 45.0, n_depth=24)  # the element's depth rule
    share = strip[0, 1] ** 2 / (strip[0, 0] * strip[1, 1])
    # M_z loads every strip in tension ∝ y and nothing else, so locking its rotation removes share.
    assert locked[MZ, MZ] == pytest.approx(free[MZ, MZ] * (1 - share), rel=1e-9)


def test_fe_strip_factors_scale_the_tension_and_bending_kernels():
    from simulate.crack import strip_inplane_factors

    free = crack_flexibility(W, H, 0.4, STEEL, -1, 1, CrackModelOptions())
    incl = crack_flexibility(W, H, 0.4, STEEL, -1, 1, CrackModelOptions(strip_inplane="fe"))
    r_n, r_m = strip_inplane_factors(0.4, 45.0)
    # The kernels carry s(a) = √(R + R′S/G) at each depth, so that the uniform loads' entries
    # come out as R(α) times the handbook strip's at the crack's own depth (to the depth rule's
    # accuracy: R is a piecewise cubic, so s² has kinks at the table's depths), M_z's too (its
    # strips are tension strips), the couplings in between, and what no σ_xx load drives stays.
    assert incl[FX, FX] == pytest.approx(r_n * free[FX, FX], rel=2e-3)
    assert incl[MY, MY] == pytest.approx(r_m * free[MY, MY], rel=2e-3)
    assert incl[MZ, MZ] == pytest.approx(r_n * free[MZ, MZ], rel=2e-3)
    assert incl[FX, MY] == pytest.approx(np.sqrt(r_n * r_m) * free[FX, MY], rel=0.02)
    assert incl[FY, FY] == free[FY, FY] and incl[MX, MX] == free[MX, MX]


@pytest.mark.parametrize("w,h,angle", [(W, H, 45.0), (0.092, 0.025, 45.0), (W, H, 0.0), (0.041, 0.041, 45.0)])
@pytest.mark.parametrize("depth", [0.05, 0.25, 0.4, 0.6])
def test_solid_torsion_factor_scales_the_torsion_kernels(w, h, angle, depth):
    """strip_torsion = "solid" makes C̄_MxMx R_T(a_r, w/h) times the strip model's at the crack's own
    depth (s_T(a) = √(R + R′S/G), to the depth rule's accuracy), moves M_x's couplings, and leaves
    every entry M_x does not enter exactly as it was."""
    from simulate.crack import torsion_solid_spline

    free = crack_flexibility(w, h, depth, STEEL, -1, 1, CrackModelOptions(angle_deg=angle))
    solid = crack_flexibility(w, h, depth, STEEL, -1, 1, CrackModelOptions(angle_deg=angle, strip_torsion="solid"))
    r_t = float(torsion_solid_spline(w, h, angle)(depth))
    assert solid[MX, MX] == pytest.approx(r_t * free[MX, MX], rel=2e-3)
    others = [FX, FY, FZ, MY, MZ]
    assert np.array_equal(solid[np.ix_(others, others)], free[np.ix_(others, others)])
    coupled = [j for j in (FY, MZ) if abs(free[MX, j]) > 1e-3 * np.sqrt(free[MX, MX] * free[j, j])]
    assert coupled and all(solid[MX, j] != free[MX, j] and np.sign(solid[MX, j]) == np.sign(free[MX, j])
                           for j in coupled)


def test_solid_torsion_factor_refuses_what_its_table_does_not_cover():
    with pytest.raises(InputError, match="width/thickness"):
        crack_flexibility(0.030, 0.041, 0.2, STEEL, -1, 1, CrackModelOptions(strip_torsion="solid"))
    with pytest.raises(InputError, match="a_r = 0.6"):
        crack_flexibility(W, H, 0.7, STEEL, -1, 1, CrackModelOptions(strip_torsion="solid"))
    with pytest.raises(InputError, match="Poisson"):
        crack_flexibility(W, H, 0.2, Material(poisson_ratio=0.28), -1, 1, CrackModelOptions(strip_torsion="solid"))
    with pytest.raises(ValueError, match="strip_torsion"):
        CrackModelOptions(tractions="linearized", strip_torsion="solid")


def test_strip_corrections_need_exact_tractions_and_the_tabulated_material():
    with pytest.raises(ValueError, match="strip_rotation"):
        CrackModelOptions(tractions="linearized", strip_rotation="restrained")
    with pytest.raises(ValueError, match="Poisson"):
        crack_flexibility(W, H, 0.2, Material(poisson_ratio=0.28), -1, 1, CrackModelOptions(strip_inplane="fe"))
    with pytest.raises(ValueError, match="width/thickness"):
        crack_flexibility(0.5, 0.041, 0.2, STEEL, -1, 1, CrackModelOptions(strip_rotation="restrained"))
