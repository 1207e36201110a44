"""Modal analysis: natural frequencies, rigid-body modes, plane and kind of each mode (§4.6).

Each elastic mode is labelled by where its kinetic energy sits (physics.md T4.3):
* plane "I" (x–y, the plane of the throws) if the energy in (u_Y, θ_Z) exceeds that in
  (u_Z, θ_Y), else "O" (x–z);
* kind "axial" (u_X), "torsion" (θ_X) or "bending" (the four lateral dofs together), whichever
  group holds the most kinetic energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from .assembly import RX, RY, RZ, UX, UY, UZ, Model

RIGID_THRESHOLD_HZ = 1.0  # eigenvalues below (2π · 1 Hz)² are rigid-body modes (T4.1)


@dataclass(frozen=True)
class Mode:
    order: int  # 1-based among the elastic modes
    frequency_hz: float
    plane: str  # "I" | "O"
    kind: str  # "bending" | "torsion" | "axial"
    energy: dict[str, float]  # kinetic-energy fractions: axial, torsion, plane_I, plane_O


@dataclass(frozen=True, eq=False)
class ModalResult:
    modes: tuple[Mode, ...]
    shapes: np.ndarray  # (n_dof, n_modes), mass-normalised
    rigid_body_modes: int
    rigid_shapes: np.ndarray  # (n_dof, n_rigid), mass-normalised

    @property
    def frequencies_hz(self) -> np.ndarray:
        return np.array([m.frequency_hz for m in self.modes])


SPARSE_ABOVE_DOF = 2000  # dense LAPACK up to here (every shipped model: 456 dof; 1,824 at --refine 4)


def generalized_eigen(stiffness, mass, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``count`` eigenpairs of K φ = λ M φ, M-orthonormal, ascending.

    Dense LAPACK on the assembled matrices: for a few hundred dofs it is as fast as anything and
    the most robust, and K may be singular (free–free). Above ``SPARSE_ABOVE_DOF`` (a mesh refined
    for a convergence study) dense matrices cost 14 s at 3,654 dof and would not fit in memory at
    all at --refine 500 (387 GiB): shift-invert Lanczos on the sparse matrices then
    (:func:`sparse_lowest_modes`).
    """
    n = stiffness.shape[0]
    if n > SPARSE_ABOVE_DOF and sp.issparse(stiffness) and sp.issparse(mass):
        if count >= n - 1:
            from .errors import InputError

            raise InputError(f"{count} modes of a {n}-dof model: more than a sparse eigensolution finds "
                             f"(at most {n - 2}); ask for fewer")
        return sparse_lowest_modes(stiffness, mass, count)
    k = stiffness.toarray() if sp.issparse(stiffness) else np.asarray(stiffness)
    m = mass.toarray() if sp.issparse(mass) else np.asarray(mass)
    top = min(count, n) - 1
    values, vectors = sla.eigh(k, m, subset_by_index=[0, top], driver="gvx")
    return values, vectors


# ‖Kφ − λMφ‖ / (λ_top ‖Mφ‖) of every pair returned: the paper's crankshaft and a 4,806-dof shaft
# come out at 1e-9 to 1.4e-6 (the modes nearest λ_top, far from the shift, are the least exact;
# an eigenvalue's error is of the order of the residual squared), a shift near zero at 1e-4 to 1e-2.
SPARSE_RESIDUAL_LIMIT = 1e-5


def sparse_lowest_modes(stiffness, mass, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``count`` eigenpairs of sparse (K, M) by shift-invert Lanczos (ARPACK), M-orthonormal.

    Any shift σ < 0 finds the lowest modes first (λ ≥ 0, so |λ − σ| grows with λ) and keeps
    K − σM regular when K is singular (free–free). Its accuracy is not free: with σ near 0 the
    rigid-body modes dominate (K − σM)⁻¹ and the elastic modes come out with residuals of 1e-4
    to 1e-2 (the paper's crankshaft free–free at --refine 8 to 40). So a first pass at
    σ = −(2π · 1 Hz)² estimates the first elastic eigenvalue λ₁, and the second shifts to
    σ = −λ₁, where the rigid and the first elastic modes weigh alike (residuals ~1e-9).
    """
    from scipy.sparse.linalg import eigsh

    from .errors import SolverError

    k, m = sp.csc_matrix(stiffness), sp.csc_matrix(mass)
    rigid = (2.0 * math.pi * RIGID_THRESHOLD_HZ) ** 2
    shift = -rigid
    # ARPACK starts from a random vector unless given one: a fixed start, so a run repeats itself.
    start = np.random.default_rng(0).standard_normal(k.shape[0])
    for _ in range(2):
        values, vectors = eigsh(k, k=count, M=m, sigma=shift, which="LM", v0=start)
        elastic = values[values > rigid]
        if elastic.size == 0:
            break
        shift = -float(elastic.min())
    order = np.argsort(values)
    values, vectors = values[order], vectors[:, order]
    m_phi = m @ vectors
    vectors = vectors / np.sqrt(np.einsum("ij,ij->j", vectors, m_phi))  # φᵀMφ = 1, as LAPACK returns them
    m_phi = m @ vectors
    residual = np.linalg.norm(k @ vectors - m_phi * values, axis=0) / (
        max(abs(values[-1]), rigid) * np.linalg.norm(m_phi, axis=0))
    if residual.max() > SPARSE_RESIDUAL_LIMIT:
        raise SolverError(f"sparse eigensolution of {k.shape[0]} dof: residual {residual.max():.1e} "
                          f"above {SPARSE_RESIDUAL_LIMIT:g}")
    return values, vectors


def modal_analysis(model: Model, count: int = 20,
                   rigid_threshold_hz: float = RIGID_THRESHOLD_HZ) -> ModalResult:
    """First ``count`` elastic modes of ``model`` with its rigid-body modes set apart."""
    if count < 1:
        raise ValueError("count must be ≥ 1")
    threshold = (2.0 * math.pi * rigid_threshold_hz) ** 2
    want = count + 6
    while True:
        values, vectors = generalized_eigen(model.stiffness, model.mass, want)
        rigid = values < threshold
        n_rigid = int(rigid.sum())
        if values.size - n_rigid >= count or values.size == model.n_dof:
            break
        want *= 2  # more rigid modes than expected (a mechanism): look further
    elastic = np.flatnonzero(~rigid)[:count]
    components = model.dofs.components()
    mass = model.mass
    modes = []
    for order, j in enumerate(elastic, start=1):
        phi = vectors[:, j]
        modes.append(_classify(order, values[j], phi, mass @ phi, components))
    return ModalResult(tuple(modes), vectors[:, elastic], n_rigid, vectors[:, rigid])


def kinetic_energy_fractions(phi: np.ndarray, m_phi: np.ndarray,
                             components: np.ndarray) -> dict[str, float]:
    """Share of φᵀMφ carried by each dof group (M couples no two groups in this model)."""
    density = phi * m_phi
    total = density.sum()

    def share(*comps: int) -> float:
        return float(density[np.isin(components, comps)].sum() / total)

    return {"axial": share(UX), "torsion": share(RX), "plane_I": share(UY, RZ),
            "plane_O": share(UZ, RY)}


def _classify(order: int, eigenvalue: float, phi: np.ndarray, m_phi: np.ndarray,
              components: np.ndarray) -> Mode:
    e = kinetic_energy_fractions(phi, m_phi, components)
    plane = "I" if e["plane_I"] > e["plane_O"] else "O"
    groups = {"axial": e["axial"], "torsion": e["torsion"], "bending": e["plane_I"] + e["plane_O"]}
    kind = max(groups, key=groups.get)
    return Mode(order, math.sqrt(eigenvalue) / (2.0 * math.pi), plane, kind, e)
