"""Crack element against the solid model: the beam side and the comparison (issue: solid FE check).

The beam model of the free–free bar uses crankcrack's own elements: 3-node Timoshenko beams on
both sides and the 2-node crack element (crack always open) at mid-length, with the crack at its
cracked end i, mouth on the face z = −h/2 (s_f = −1), diving toward +x (s_l = +1) — the same
geometry :mod:`simulate.solid` meshes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .crack import CALIBRATED, CrackModelOptions, cracked_element_stiffness
from .elements import beam2_mass, timoshenko3_mass, timoshenko3_stiffness
from .modal import generalized_eigen, kinetic_energy_fractions
from .sections import Material, rectangle_section

KINDS = ("bending_xz", "axial", "bending_xy", "torsion")  # x–z = about the width axis (M_y)


@dataclass(frozen=True)
class BarCase:
    """The bar of physics.md §3.9: 400 × 70 (w) × 41 (h) mm, steel, crack at mid-length."""

    length_m: float = 0.400
    width_m: float = 0.070
    thickness_m: float = 0.041
    material: Material = Material()


def bar_beam_modes(case: BarCase, depth_ratio: float, options: CrackModelOptions = CALIBRATED,
                   elements_per_half: int = 20, crack_element_m: float = 0.005,
                   count: int = 12, shear_coefficient: str = "cowper") -> tuple[np.ndarray, list[str]]:
    """Free–free elastic frequencies and kinds of the beam model of the slotted bar.

    ``shear_coefficient`` ("cowper" | "hutchinson", ``rectangle_section``) sets the half-bars'
    and the crack element's Timoshenko coefficient."""
    mat, w, h, length = case.material, case.width_m, case.thickness_m, case.length_m
    sec = rectangle_section(w, h, mat.poisson_ratio, shear_coefficient)
    e, g, rho = mat.youngs_modulus_pa, mat.shear_modulus_pa, mat.density_kg_m3
    n_nodes = 2 * elements_per_half + 1 + 2 * elements_per_half + 1
    k = np.zeros((6 * n_nodes, 6 * n_nodes))
    m = np.zeros_like(k)

    def add(first_node, ke, me):
        idx = np.arange(6 * first_node, 6 * first_node + ke.shape[0])
        k[np.ix_(idx, idx)] += ke
        m[np.ix_(idx, idx)] += me

    left = length / 2 / elements_per_half
    right = (length / 2 - crack_element_m) / elements_per_half
    for el in range(elements_per_half):
        add(2 * el, timoshenko3_stiffness(left, sec, e, g), timoshenko3_mass(left, sec, rho))
    mid = 2 * elements_per_half
    add(mid, cracked_element_stiffness(crack_element_m, w, h, depth_ratio, mat, "i", -1, 1, options,
                                       shear_coefficient),
        beam2_mass(crack_element_m, sec, rho))
    for el in range(elements_per_half):
        add(mid + 1 + 2 * el, timoshenko3_stiffness(right, sec, e, g), timoshenko3_mass(right, sec, rho))
    return elastic_modes_and_kinds(k, m, np.tile(np.arange(6), n_nodes), count)


def elastic_modes_and_kinds(k: np.ndarray, m: np.ndarray, components: np.ndarray,
                            count: int) -> tuple[np.ndarray, list[str]]:
    """Free–free elastic frequencies (Hz) and kinds by kinetic energy, named like the solid's:
    bending_xy = X–Y (u_Y, θ_Z), bending_xz = X–Z (u_Z, θ_Y), axial, torsion."""
    lam, vec = generalized_eigen(k, m, count + 6)
    freqs, kinds = [], []
    for j in np.flatnonzero(lam > (2 * math.pi) ** 2):
        freqs.append(math.sqrt(lam[j]) / (2 * math.pi))
        kinds.append(mode_kind(vec[:, j], m @ vec[:, j], components))
    return np.array(freqs), kinds


def mode_kind(phi: np.ndarray, m_phi: np.ndarray, components: np.ndarray) -> str:
    """The dof group holding most of a mode's kinetic energy, named like the solid's kinds."""
    en = kinetic_energy_fractions(phi, m_phi, components)
    groups = {"axial": en["axial"], "torsion": en["torsion"], "bending_xz": en["plane_O"],
              "bending_xy": en["plane_I"]}
    return max(groups, key=groups.get)


def first_of_each_kind(freqs: np.ndarray, kinds: list[str]) -> dict[str, float]:
    out = {}
    for f, kind in zip(freqs, kinds):
        out.setdefault(kind, float(f))
    return out


def compare_rows(depths, beam: dict, solid: dict) -> list[dict]:
    """Rows of the ``validate-crack --json`` table.

    ``beam[d]`` and ``solid[d]`` map mode kind → Hz; ``solid_intact[d]`` (under key (d, "intact"))
    is the uncracked solid on the same mesh, used for the solid's drop.
    """
    rows = []
    for d in depths:
        modes = []
        for kind in KINDS:
            b, s = beam[d].get(kind), solid[d].get(kind)
            b0, s0 = beam[0.0].get(kind), solid[(d, "intact")].get(kind)
            if None in (b, s, b0, s0):
                continue
            modes.append({"kind": kind, "beam_hz": b, "solid_hz": s,
                          "error_pct": 100.0 * (b / s - 1.0),
                          "beam_drop_pct": 100.0 * (1.0 - b / b0),
                          "solid_drop_pct": 100.0 * (1.0 - s / s0)})
        rows.append({"depth_ratio": d, "modes": modes})
    return rows


def crankshaft_beam_modes(mesh, site, count: int = 12) -> tuple[np.ndarray, list[str]]:
    """Free–free elastic frequencies and kinds of a beam crankshaft model, crack held open.

    Kinds by kinetic energy, named like the solid's: bending_xy = the crank plane X–Y
    (u_Y, θ_Z), bending_xz = X–Z (u_Z, θ_Y), axial, torsion.
    """
    import dataclasses

    from .assembly import assemble

    model = assemble(mesh, "free", site=site)
    stiffness = model.stiffness_open if model.stiffness_open is not None else model.stiffness
    model = dataclasses.replace(model, stiffness=stiffness)
    return elastic_modes_and_kinds(model.stiffness.toarray(), model.mass.toarray(), model.dofs.components(), count)


def single_cylinder_crack_site(mesh, depth_ratio: float, options: CrackModelOptions = CALIBRATED,
                               element: int = 5):
    """Where the single-cylinder check puts its crack, in the beam and in the solid alike.

    The fillet rule (the crack at the web's pin end, mouth on the pin face) cannot be built in a
    solid: there the pin covers the face the mouth would be on. The check therefore cracks web
    element 5 at its journal-side end i (the step to the journal-side section, r = 25.5 mm, where
    the pin-side section starts), mouth on the outer face (away from the pin, s_f = −1 here),
    diving toward the pin (s_l = +1) — a crack that both models can carry.
    """
    import dataclasses

    from .assembly import Crack, locate_crack

    site = locate_crack(mesh, Crack(element, depth_ratio, options))
    return dataclasses.replace(site, cracked_node=site.element.nodes[0], cracked_end="i",
                               mouth_sign=-site.mouth_sign, lean_sign=1)


# ----------------------------------------------------------------------------- modes by shape (MAC)


def bare_crankshaft(crank):
    """The crankshaft alone: no lumped masses (pulley, flywheel) and no piston–rod masses at the
    pins — what a solid of its members is, so a modal comparison tests the members' idealisation."""
    import dataclasses

    members = tuple(dataclasses.replace(m, pin_end_mass_kg=0.0) if hasattr(m, "pin_end_mass_kg") else m
                    for m in crank.members)
    return dataclasses.replace(crank, lumped_masses=(), members=members)


def crankshaft_free_mode_shapes(mesh, count: int, site=None, stiffen: dict[str, float] | None = None
                                ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Free–free elastic frequencies (Hz), shapes (n, n_nodes, 6) and kinds (by kinetic energy, as
    :func:`elastic_modes_and_kinds` names them) of the beam model, uncracked or (``site``) with
    its crack held open; shape rows in node order 1..n_nodes, global u_x, u_y, u_z, θ_x, θ_y, θ_z
    (the crack element's mid node, where its closed form drops it, is the mean of its ends).

    ``stiffen`` = {section name: factor} multiplies the stiffness of every element of those
    sections — a probe, not a model: with a large factor on the web elements that lie within the
    journal's and the pin's radius it asks how much of the beam's softness against a solid is
    the webs bending where the solid has the journal and the pin (benchmarks/solid_modes.py)."""
    from .assembly import assemble, element_matrices

    model = assemble(mesh, "free", site=site)
    stiffness = model.stiffness_open if model.stiffness_open is not None else model.stiffness
    if stiffen:
        extra = np.zeros(stiffness.shape)
        for element in mesh.elements:
            factor = stiffen.get(element.section)
            if factor is not None:
                idx = model.dofs.indices(element.nodes)
                extra[np.ix_(idx, idx)] += (factor - 1.0) * element_matrices(mesh, element)[0]
        stiffness = stiffness + extra
    lam, vec = generalized_eigen(stiffness, model.mass, count + 6)
    keep = np.flatnonzero(lam > (2 * math.pi) ** 2)
    n_nodes = mesh.coordinates_m.shape[0]
    shapes = np.zeros((keep.size, n_nodes, 6))
    present = np.isin(np.arange(1, n_nodes + 1), model.dofs.nodes)
    rows = model.dofs.indices(np.flatnonzero(present) + 1)
    shapes[:, present] = vec[rows][:, keep].T.reshape(keep.size, int(present.sum()), 6)
    if site is not None and not present.all():
        a, mid, b = site.element.nodes
        shapes[:, mid - 1] = 0.5 * (shapes[:, a - 1] + shapes[:, b - 1])
    components = model.dofs.components()
    kinds = [mode_kind(vec[:, j], model.mass @ vec[:, j], components) for j in keep]
    return np.sqrt(lam[keep]) / (2 * math.pi), shapes, kinds


def modal_assurance(a: np.ndarray, b: np.ndarray, length_m: float) -> np.ndarray:
    """MAC matrix |φ_aᵢ·φ_bⱼ|² / (|φ_aᵢ|²|φ_bⱼ|²) of shapes (n, points, 6) and (m, points, 6), the
    rotations scaled by ``length_m`` so that both kinds of dof weigh alike: 1 for the same shape at
    any scale and sign, 0 for orthogonal ones."""
    scale = np.array([1.0, 1.0, 1.0, length_m, length_m, length_m])
    fa = (np.asarray(a) * scale).reshape(len(a), -1)
    fb = (np.asarray(b) * scale).reshape(len(b), -1)
    cross = fa @ fb.T
    return cross ** 2 / np.outer(np.sum(fa ** 2, axis=1), np.sum(fb ** 2, axis=1))


def pair_modes_by_shape(beam_hz: np.ndarray, beam_shapes: np.ndarray, solid_hz: np.ndarray,
                        solid_shapes: np.ndarray, length_m: float) -> tuple[list[dict], np.ndarray]:
    """Each beam mode's solid partner: the solid mode of largest MAC (``modal_assurance``).

    Returns rows {beam, solid (0-based), beam_hz, solid_hz, error_pct, mac, second_mac (the next
    largest MAC of that beam mode: near ``mac`` means the pairing is ambiguous)} and the MAC matrix."""
    mac = modal_assurance(beam_shapes, solid_shapes, length_m)
    rows = []
    for i in range(len(beam_hz)):
        order = np.argsort(mac[i])[::-1]
        j = int(order[0])
        rows.append({"beam": i, "solid": j, "beam_hz": float(beam_hz[i]), "solid_hz": float(solid_hz[j]),
                     "error_pct": 100.0 * (beam_hz[i] / solid_hz[j] - 1.0), "mac": float(mac[i, j]),
                     "second_mac": float(mac[i, order[1]]) if order.size > 1 else 0.0})
    return rows, mac
