"""Beam element matrices as pure functions (physics.md §1, §2).

Local dof order per node is (u, v, w, θx, θy, θz) along the element frame (e1, e2, e3) of
physics.md §0.4; node order is (first, mid, last) for the 3-node element and (i, j) for the
2-node element. Inputs are SI. Every function returns a fresh numpy array.
"""

from __future__ import annotations

import numpy as np

from .sections import SectionProperties

# Gauss–Legendre rules on [-1, 1].
_GAUSS = {n: np.polynomial.legendre.leggauss(n) for n in (1, 2, 3, 4)}

# Local dof offsets within a node.
U, V, W, TX, TY, TZ = range(6)


def _shape_3node(eta: float, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Quadratic shape functions and their x'-derivatives at η (physics.md §1.1)."""
    n = np.array([0.5 * eta * (eta - 1.0), 1.0 - eta**2, 0.5 * eta * (eta + 1.0)])
    dn = (2.0 / length_m) * np.array([eta - 0.5, -2.0 * eta, eta + 0.5])
    return n, dn


def timoshenko3_strain_matrix(eta: float, length_m: float) -> np.ndarray:
    """B (6×18) of the generalized strains [u', θx', θz', θy', v'−θz, w'+θy] at η (§1.2)."""
    n, dn = _shape_3node(eta, length_m)
    b = np.zeros((6, 18))
    for a in range(3):
        o = 6 * a
        b[0, o + U] = dn[a]
        b[1, o + TX] = dn[a]
        b[2, o + TZ] = dn[a]
        b[3, o + TY] = dn[a]
        b[4, o + V] = dn[a]
        b[4, o + TZ] = -n[a]
        b[5, o + W] = dn[a]
        b[5, o + TY] = n[a]
    return b


def timoshenko3_stiffness(
    length_m: float,
    section: SectionProperties,
    youngs_modulus_pa: float,
    shear_modulus_pa: float,
    shear_gauss_points: int = 2,
) -> np.ndarray:
    """Local 18×18 stiffness of the 3-node spatial Timoshenko beam (physics.md §1.3).

    Axial, torsion and bending terms are integrated exactly with 2 Gauss points; the shear terms
    with ``shear_gauss_points`` (2 = selective reduced integration, mandatory against shear
    locking; 3 = exact integration, kept only to demonstrate locking in the tests).
    """
    e, g, s = youngs_modulus_pa, shear_modulus_pa, section
    d_main = np.diag([e * s.area_m2, g * s.torsion_constant_m4, e * s.second_moment_z_m4,
                      e * s.second_moment_y_m4])
    d_shear = np.diag([s.shear_factor_y * g * s.area_m2, s.shear_factor_z * g * s.area_m2])
    jac = length_m / 2.0
    k = np.zeros((18, 18))
    for eta, wt in zip(*_GAUSS[2]):
        b = timoshenko3_strain_matrix(eta, length_m)[:4]
        k += wt * jac * b.T @ d_main @ b
    for eta, wt in zip(*_GAUSS[shear_gauss_points]):
        b = timoshenko3_strain_matrix(eta, length_m)[4:]
        k += wt * jac * b.T @ d_shear @ b
    return 0.5 * (k + k.T)


def timoshenko3_mass(length_m: float, section: SectionProperties, density_kg_m3: float) -> np.ndarray:
    """Local 18×18 consistent mass with rotary inertia, closed form of physics.md §1.4."""
    s = section
    shape_gram = (length_m / 30.0) * np.array([[4.0, 2.0, -1.0], [2.0, 16.0, 2.0], [-1.0, 2.0, 4.0]])
    inertia = density_kg_m3 * np.diag([s.area_m2, s.area_m2, s.area_m2, s.polar_moment_m4,
                                       s.second_moment_y_m4, s.second_moment_z_m4])
    # np.kron(shape_gram, inertia), written as the outer product it is (the same products, cheaper)
    return (shape_gram[:, None, :, None] * inertia[None, :, None, :]).reshape(18, 18)


def _bending_block(length_m: float, phi: float) -> np.ndarray:
    """x'y' bending stiffness on (v_i, θz_i, v_j, θz_j) divided by EI (physics.md §2)."""
    l = length_m
    return np.array([
        [12.0, 6 * l, -12.0, 6 * l],
        [6 * l, (4 + phi) * l**2, -6 * l, (2 - phi) * l**2],
        [-12.0, -6 * l, 12.0, -6 * l],
        [6 * l, (2 - phi) * l**2, -6 * l, (4 + phi) * l**2],
    ]) / (l**3 * (1.0 + phi))


# The x'z' plane uses θz → −θy: entries coupling a translation with a rotation change sign.
_XZ_SIGN = np.array([[1, -1, 1, -1], [-1, 1, -1, 1], [1, -1, 1, -1], [-1, 1, -1, 1]], dtype=float)
_XY_DOFS = [V, TZ, 6 + V, 6 + TZ]
_XZ_DOFS = [W, TY, 6 + W, 6 + TY]
_BAR = np.array([[1.0, -1.0], [-1.0, 1.0]])


def beam2_stiffness(
    length_m: float,
    section: SectionProperties,
    youngs_modulus_pa: float,
    shear_modulus_pa: float,
    shear_deformation: bool = True,
) -> np.ndarray:
    """Local 12×12 stiffness of the 2-node beam (physics.md §2).

    ``shear_deformation=False`` gives Euler–Bernoulli (Φ = 0); ``True`` the exact prismatic
    Timoshenko element with Φ_y = 12EI_z/(k_y G A l²), Φ_z = 12EI_y/(k_z G A l²).
    """
    e, g, s, l = youngs_modulus_pa, shear_modulus_pa, section, length_m
    if shear_deformation:
        phi_y = 12.0 * e * s.second_moment_z_m4 / (s.shear_factor_y * g * s.area_m2 * l**2)
        phi_z = 12.0 * e * s.second_moment_y_m4 / (s.shear_factor_z * g * s.area_m2 * l**2)
    else:
        phi_y = phi_z = 0.0
    k = np.zeros((12, 12))
    k[np.ix_([U, 6 + U], [U, 6 + U])] = e * s.area_m2 / l * _BAR
    k[np.ix_([TX, 6 + TX], [TX, 6 + TX])] = g * s.torsion_constant_m4 / l * _BAR
    k[np.ix_(_XY_DOFS, _XY_DOFS)] = e * s.second_moment_z_m4 * _bending_block(l, phi_y)
    k[np.ix_(_XZ_DOFS, _XZ_DOFS)] = e * s.second_moment_y_m4 * _bending_block(l, phi_z) * _XZ_SIGN
    return k


def beam2_mass(
    length_m: float,
    section: SectionProperties,
    density_kg_m3: float,
    rotary_inertia: bool = False,
) -> np.ndarray:
    """Local 12×12 consistent mass of the 2-node beam (physics.md §2).

    Bending rotary inertia is left out by default, as in the paper (D11).
    """
    s, l, rho = section, length_m, density_kg_m3
    m = np.zeros((12, 12))
    pair = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    m[np.ix_([U, 6 + U], [U, 6 + U])] = rho * s.area_m2 * l * pair
    m[np.ix_([TX, 6 + TX], [TX, 6 + TX])] = rho * s.polar_moment_m4 * l * pair
    trans = rho * s.area_m2 * l / 420.0 * np.array([
        [156.0, 22 * l, 54.0, -13 * l],
        [22 * l, 4 * l**2, 13 * l, -3 * l**2],
        [54.0, 13 * l, 156.0, -22 * l],
        [-13 * l, -3 * l**2, -22 * l, 4 * l**2],
    ])
    m[np.ix_(_XY_DOFS, _XY_DOFS)] = trans
    m[np.ix_(_XZ_DOFS, _XZ_DOFS)] = trans * _XZ_SIGN
    if rotary_inertia:
        rot = rho / (30.0 * l) * np.array([
            [36.0, 3 * l, -36.0, 3 * l],
            [3 * l, 4 * l**2, -3 * l, -l**2],
            [-36.0, -3 * l, 36.0, -3 * l],
            [3 * l, -l**2, -3 * l, 4 * l**2],
        ])
        m[np.ix_(_XY_DOFS, _XY_DOFS)] += s.second_moment_z_m4 * rot
        m[np.ix_(_XZ_DOFS, _XZ_DOFS)] += s.second_moment_y_m4 * rot * _XZ_SIGN
    return m


def local_frame(first_m: np.ndarray, last_m: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Rotation R_e = [e1; e2; e3] (rows) of an element from its end points (physics.md §0.4).

    e1 points from the first to the last node; e3 is the part of ``reference`` orthogonal to
    e1, normalised; e2 = e3 × e1. Local components are q' = R_e q.
    """
    axis = np.asarray(last_m, float) - np.asarray(first_m, float)
    length = np.linalg.norm(axis)
    if length == 0.0:
        raise ValueError("element has zero length")
    e1 = axis / length
    ref = np.asarray(reference, float)
    e3 = ref - (ref @ e1) * e1
    norm = np.linalg.norm(e3)
    if norm < 1e-9 * np.linalg.norm(ref):
        raise ValueError("reference vector is parallel to the element axis")
    e3 /= norm
    e2 = np.cross(e3, e1)
    return np.vstack([e1, e2, e3])


def to_global(matrix_local: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Λᵀ A' Λ with Λ = I ⊗ R_e, one R_e block per translation/rotation triple (§1.6)."""
    n = matrix_local.shape[0]
    lam = np.zeros((n, n))
    for o in range(0, n, 3):  # the block diagonal of np.kron(I, R_e), without its general-case cost
        lam[o:o + 3, o:o + 3] = rotation
    return lam.T @ matrix_local @ lam
