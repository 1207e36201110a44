"""Assembly of the crankshaft model: dof map, sparse M and K, lumped masses, bearings (§4.2–4.3).

Node n carries (u_X, u_Y, u_Z, θ_X, θ_Y, θ_Z) at global index 6·(position of n) + k
(physics.md §0.3). The dof map keeps the paper's node numbers even when nodes are dropped
(the paper-form crack element drops a web element's mid node), so outputs always name paper nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from .crack import CALIBRATED, CrackModelOptions, cracked_element_stiffness, depth_limit, mouth_stress_row
from .elements import beam2_mass, timoshenko3_mass, timoshenko3_stiffness, to_global
from .errors import InputError
from .mesh import BeamElement, Mesh

UX, UY, UZ, RX, RY, RZ = range(6)
SUPPORTS = ("bearings", "free")


@dataclass(frozen=True, eq=False)
class DofMap:
    """Maps paper node numbers to rows of the global matrices."""

    nodes: np.ndarray  # active node numbers, ascending

    @property
    def n_dof(self) -> int:
        return 6 * self.nodes.size

    def index(self, node: int, component: int) -> int:
        pos = int(np.searchsorted(self.nodes, node))
        if pos >= self.nodes.size or self.nodes[pos] != node:
            raise KeyError(f"node {node} is not in the model")
        return 6 * pos + component

    def indices(self, nodes) -> np.ndarray:
        """All 6 dof indices of each node in ``nodes``, concatenated in node order."""
        return np.concatenate([self.index(n, 0) + np.arange(6) for n in nodes])

    def components(self) -> np.ndarray:
        """Component k ∈ 0..5 of every dof."""
        return np.tile(np.arange(6), self.nodes.size)


@dataclass(frozen=True)
class Crack:
    """A slant crack in one web element: paper element number and relative depth a_r = α/h."""

    element: int
    depth_ratio: float
    options: CrackModelOptions = CALIBRATED  # the default crack model (simulate.crack.CRACK_MODELS)


@dataclass(frozen=True, eq=False)
class CrackSite:
    """Where a crack sits in the mesh and how its element is oriented (physics.md §3.1, §4.1).

    The cracked end c is the web's end at the fillet: the node it shares with the pin (pin-side
    webs) or with the journal (journal-side webs). The mouth is on the face toward that member
    (s_f), and the crack dives into the web away from c (s_l = +1 if c = i).
    """

    crack: Crack
    element: BeamElement
    cracked_node: int
    cracked_end: str  # "i" | "j"
    mouth_sign: int  # s_f
    lean_sign: int  # s_l
    width_m: float
    thickness_m: float


@dataclass(frozen=True, eq=False)
class Model:
    """Assembled matrices of a crankshaft model (SI units, rotating frame at t = 0).

    ``stiffness`` is the uncracked model, or with a crack the closed state K_a; ``stiffness_open``
    is the open state K_b (physics.md §5.1), ``None`` without a crack.
    """

    mesh: Mesh
    dofs: DofMap
    supports: str
    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    bearing_damping: sp.csr_matrix  # dashpots, kept for the transient analyses (§4.3, D12)
    pin_lump_mass: sp.csr_matrix  # the piston/rod lumps alone (excluded from centrifugal M_body)
    stiffness_open: sp.csr_matrix | None = None
    crack_site: CrackSite | None = None

    @property
    def n_dof(self) -> int:
        return self.dofs.n_dof

    def switch_vector(self) -> np.ndarray:
        """g with g·u > 0 meaning tension at the crack mouth (open state, §5.1).

        Indicator "rotation": g·u = s_f e2·(θ_j − θ_i), the paper's relative rotation (rad).
        Indicator "stress": g·u = F_x/A + 6 s_f M_y/(wh²) at the crack, closed state (D19, Pa).
        """
        site = self.crack_site
        if site is None:
            raise ValueError("the model has no crack")
        g = np.zeros(self.n_dof)
        first, _, last = site.element.nodes
        if site.crack.options.indicator == "rotation":
            e2 = site.element.rotation[1]
            for sign, node in ((-1.0, first), (1.0, last)):
                g[self.dofs.index(node, RX): self.dofs.index(node, RX) + 3] += sign * site.mouth_sign * e2
            return g
        mat = self.mesh.crankshaft.material
        row = mouth_stress_row(site.element.length_m, site.width_m, site.thickness_m, mat,
                               site.cracked_end, site.mouth_sign, site.crack.options.c0_shear,
                               self.mesh.crankshaft.shear_coefficient)
        lam = np.kron(np.eye(4), site.element.rotation)  # local q'_e = Λ q_e
        g[self.dofs.indices((first, last))] = row @ lam
        return g


def locate_crack(mesh: Mesh, crack: Crack) -> CrackSite:
    """Resolve a crack's element into its site; InputError for an element that cannot carry one."""
    field = f"crack element {crack.element}"
    if not 1 <= crack.element <= mesh.n_elements:
        raise InputError(f"{field}: no such element (the mesh has 1..{mesh.n_elements})")
    element = mesh.element(crack.element)
    if element.role != "web":
        raise InputError(f"{field}: a {element.role} element; a crank-web crack needs a web element")
    section = mesh.crankshaft.section(element.section)
    if section.shape != "rectangle":
        raise InputError(f"{field}: the crack element needs a rectangular web section, "
                         f"{element.section!r} is a {section.shape}")
    limit, why = depth_limit(crack.options)
    if not (0.0 <= crack.depth_ratio <= limit):
        raise InputError(f"crack depth_ratio = {crack.depth_ratio:g}: must be in [0, {limit:.4g}] ({why})")
    first, _, last = element.nodes
    for end, node in (("i", first), ("j", last)):
        neighbours = [e for e in mesh.elements if e is not element and node in (e.nodes[0], e.nodes[2])
                      and e.role in ("pin", "shaft")]
        if neighbours:
            other = neighbours[0]
            far = other.nodes[2] if other.nodes[0] == node else other.nodes[0]
            toward = mesh.coordinates_m[far - 1] - mesh.coordinates_m[node - 1]
            mouth = 1 if toward @ element.rotation[2] > 0 else -1
            return CrackSite(crack, element, node, end, mouth, 1 if end == "i" else -1,
                             section.width_m, section.thickness_m)
    raise InputError(f"{field}: a middle web section; a fillet crack needs the web element "
                     "that meets the pin or a journal")


class _Triplets:
    def __init__(self):
        self.rows, self.cols, self.vals = [], [], []

    def add_block(self, idx: np.ndarray, block: np.ndarray) -> None:
        self.rows.append(np.repeat(idx, idx.size))  # row-major (i, j) pairs of the block
        self.cols.append(np.broadcast_to(idx, (idx.size, idx.size)).ravel())
        self.vals.append(block.ravel())

    def add_diagonal(self, idx, values) -> None:
        idx = np.atleast_1d(np.asarray(idx))
        self.rows.append(idx)
        self.cols.append(idx)
        self.vals.append(np.broadcast_to(np.asarray(values, float), idx.shape).copy())

    def matrix(self, n: int) -> sp.csr_matrix:
        if not self.rows:
            return sp.csr_matrix((n, n))
        m = sp.coo_matrix((np.concatenate(self.vals),
                           (np.concatenate(self.rows), np.concatenate(self.cols))), shape=(n, n))
        return m.tocsr()


def element_matrices(mesh: Mesh, element) -> tuple[np.ndarray, np.ndarray]:
    """Global 18×18 stiffness and mass of one mesh element (physics.md §1.3, §1.4, §1.6)."""
    crank = mesh.crankshaft
    mat = crank.material
    props = crank.section(element.section).properties(mat, crank.shear_coefficient)
    k = timoshenko3_stiffness(element.length_m, props, mat.youngs_modulus_pa, mat.shear_modulus_pa)
    m = timoshenko3_mass(element.length_m, props, mat.density_kg_m3)
    return to_global(k, element.rotation), to_global(m, element.rotation)


def crack_element_matrices(mesh: Mesh, site: CrackSite, depth_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Global 12×12 stiffness K_ec (Eq. 10) and EB consistent mass (D11) of the crack element."""
    crank, element = mesh.crankshaft, site.element
    k_local = cracked_element_stiffness(element.length_m, site.width_m, site.thickness_m, depth_ratio,
                                        crank.material, site.cracked_end, site.mouth_sign,
                                        site.lean_sign, site.crack.options, crank.shear_coefficient)
    props = crank.section(element.section).properties(crank.material, crank.shear_coefficient)
    m_local = beam2_mass(element.length_m, props, crank.material.density_kg_m3)
    return to_global(k_local, element.rotation), to_global(m_local, element.rotation)


def assemble(mesh: Mesh, supports: str = "bearings", crack: Crack | None = None,
             site: CrackSite | None = None) -> Model:
    """Assemble M, K (and bearing dashpots) of the crankshaft model.

    ``supports="bearings"`` adds the main-bearing springs on u_Y, u_Z (physics.md §4.3);
    ``"free"`` leaves the crankshaft unsupported (the paper's Table 3 case, D23). With a
    ``crack``, both crack states are assembled: the closed state is the uncracked model (crack
    option ``closed_element="intact"``) or has the web's 3-node element replaced by the paper's
    2-node crack element (``"paper"``, D11: mid node dropped from the dof map, §4.1). ``site``
    replaces the crack's located site (the solid check moves the crack to where its solid can
    hold it).
    """
    if supports not in SUPPORTS:
        raise ValueError(f"supports must be one of {SUPPORTS}, got {supports!r}")
    crank = mesh.crankshaft
    if site is None and crack is not None:
        site = locate_crack(mesh, crack)
    crack = site.crack if site is not None else None
    # D11's 2-node element replaces the web element; "intact" keeps it and adds the crack's change.
    paper_element = site is not None and crack.options.closed_element == "paper"
    nodes = np.arange(1, mesh.n_nodes + 1)
    if paper_element:
        nodes = nodes[nodes != site.element.nodes[1]]
    dofs = DofMap(nodes)
    n = dofs.n_dof
    k_trip, m_trip, c_trip, lump_trip = _Triplets(), _Triplets(), _Triplets(), _Triplets()

    for element in mesh.elements:
        if paper_element and element is site.element:
            continue
        k_e, m_e = element_matrices(mesh, element)
        idx = dofs.indices(element.nodes)
        k_trip.add_block(idx, k_e)
        m_trip.add_block(idx, m_e)
    open_block = None
    if site is not None:
        idx = dofs.indices((site.element.nodes[0], site.element.nodes[2]))
        k_closed, m_e = crack_element_matrices(mesh, site, 0.0)
        k_open, _ = crack_element_matrices(mesh, site, crack.depth_ratio)
        if paper_element:
            k_trip.add_block(idx, k_closed)
            m_trip.add_block(idx, m_e)
        # The open state adds K_ec(a) − K_ec(0) (Eq. 10): on the intact element this is statically
        # the cracked element itself, since K_ec(0) is the exact Timoshenko element the 3-node
        # element condenses to (D10; tests/simulate/test_cracked_model.py).
        open_block = (idx, k_open - k_closed)

    for lump in crank.lumped_masses:
        node = mesh.node(lump.member, lump.position)
        m_trip.add_diagonal([dofs.index(node, c) for c in (UX, UY, UZ)], lump.mass_kg)
        m_trip.add_diagonal([dofs.index(node, c) for c in (RX, RY, RZ)], lump.inertia_kg_m2)

    # Piston and rod equivalent mass at both pin ends, on all three translations (paper §3.4).
    for member in crank.members:
        mass = getattr(member, "pin_end_mass_kg", 0.0)
        if mass > 0.0:
            for pos in ("pin_start", "pin_end"):
                node = mesh.node(member.label, pos)
                idx = [dofs.index(node, c) for c in (UX, UY, UZ)]
                m_trip.add_diagonal(idx, mass)
                lump_trip.add_diagonal(idx, mass)

    if supports == "bearings":
        for bearing in crank.bearings:
            node = mesh.node(bearing.member, bearing.position)
            idx = [dofs.index(node, UY), dofs.index(node, UZ)]
            # At t = 0 the rotating and fixed frames coincide: K^a = diag(k_yy, k_zz) (Eq. 11).
            k_trip.add_diagonal(idx, bearing.stiffness_n_per_m)
            c_trip.add_diagonal(idx, bearing.damping_n_s_per_m)

    stiffness = _symmetric(k_trip.matrix(n))
    mass = _symmetric(m_trip.matrix(n))
    stiffness_open = None
    if open_block is not None:
        delta = _Triplets()
        delta.add_block(*open_block)
        stiffness_open = _symmetric(stiffness + delta.matrix(n))
    return Model(mesh, dofs, supports, mass, stiffness, c_trip.matrix(n), lump_trip.matrix(n),
                 stiffness_open, site)


def _symmetric(matrix: sp.spmatrix) -> sp.csr_matrix:
    # Exact symmetry: summation order in COO → CSR can leave 1-ulp asymmetries.
    return ((matrix + matrix.T) * 0.5).tocsr()


def rigid_rotation_x(model: Model) -> np.ndarray:
    """Rigid rotation about the shaft axis: θ_X = 1, u_Y = −Z, u_Z = Y at every node (§4.2)."""
    phi = np.zeros(model.n_dof)
    xyz = model.mesh.coordinates_m[model.dofs.nodes - 1]
    base = 6 * np.arange(model.dofs.nodes.size)
    phi[base + RX] = 1.0
    phi[base + UY] = -xyz[:, 2]
    phi[base + UZ] = xyz[:, 1]
    return phi


def rigid_translation(model: Model, component: int) -> np.ndarray:
    """Unit rigid translation along global axis ``component`` (0, 1, 2 = X, Y, Z)."""
    phi = np.zeros(model.n_dof)
    phi[6 * np.arange(model.dofs.nodes.size) + component] = 1.0
    return phi


def rigid_body_modes(model: Model, threshold_hz: float = 1.0) -> np.ndarray:
    """M-orthonormal basis of the rigid-body motions the model's closed state leaves free.

    Candidates are the three translations and the three rigid rotations about the global axes;
    the combinations whose Rayleigh quotient stays below (2π·threshold)² form the basis (2 with
    bearings, 6 free).
    """
    xyz = model.mesh.coordinates_m[model.dofs.nodes - 1]
    base = 6 * np.arange(model.dofs.nodes.size)
    candidates = []
    for axis in range(3):
        t = np.zeros(model.n_dof)
        t[base + axis] = 1.0
        candidates.append(t)
    for axis in range(3):
        e = np.eye(3)[axis]
        r = np.zeros(model.n_dof)
        r[base + 3 + axis] = 1.0
        moved = np.cross(e, xyz)  # u = e × r
        for comp in range(3):
            r[base + comp] = moved[:, comp]
        candidates.append(r)
    phi = np.array(candidates).T
    k_phi = phi.T @ (model.stiffness @ phi)
    m_phi = phi.T @ (model.mass @ phi)
    lam, vec = sla.eigh(k_phi, m_phi)
    keep = lam < (2.0 * np.pi * threshold_hz) ** 2
    return phi @ vec[:, keep]
