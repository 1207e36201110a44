"""Crankshaft description → beam mesh: node coordinates and 3-node elements (physics.md §4.1).

Elements are numbered along the chain from the pulley end; the 3-node element e has nodes
(2e−1, 2e, 2e+1), so a file that follows the paper's member list reproduces its 38-element,
77-node numbering. Shaft and pin elements run along +X (reference vector +Z, so e2 = Y,
e3 = Z); web elements are radial lines in an X = const plane (reference +X, so e3 = X is the web
thickness and e2 = X × e1 its width; physics.md §0.4, D4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .crankshaft import Crankshaft, Segment, ShaftMember, Throw
from .elements import local_frame

SHAFT_REFERENCE = np.array([0.0, 0.0, 1.0])
WEB_REFERENCE = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True, eq=False)
class BeamElement:
    """One 3-node element of the mesh, in the paper's numbering."""

    number: int
    nodes: tuple[int, int, int]  # (first, mid, last)
    member: str
    role: str  # "shaft" | "web" | "pin"
    section: str
    length_m: float
    rotation: np.ndarray  # R_e, rows e1, e2, e3


@dataclass(frozen=True, eq=False)
class Mesh:
    crankshaft: Crankshaft
    coordinates_m: np.ndarray  # (n_nodes, 3); node n is row n − 1
    elements: tuple[BeamElement, ...]
    positions: dict[str, dict[str, int]] = field(repr=False)  # member → position → node
    refine: int = 1

    @property
    def n_nodes(self) -> int:
        return self.coordinates_m.shape[0]

    @property
    def n_elements(self) -> int:
        return len(self.elements)

    def node(self, member: str, position: str) -> int:
        return self.positions[member][position]

    def element(self, number: int) -> BeamElement:
        return self.elements[number - 1]


def crankshaft_elements(crankshaft: Crankshaft) -> int:
    """Elements of the file's own mesh (refine 1): every shaft member's, web's and pin's."""
    total = 0
    for member in crankshaft.members:
        segments = ((member.segment,) if isinstance(member, ShaftMember)
                    else (*member.web_out, member.pin, *member.web_in))
        total += sum(s.elements for s in segments)
    return total


# Elements of one mesh: 40,000 three-node elements are ~480,000 dof, a sparse modal analysis of
# about a minute and 1.3 GB (--refine 500 of the paper crankshaft: 19,000 elements, 12 s, 0.6 GB).
MAX_MESH_ELEMENTS = 40_000


def build_mesh(crankshaft: Crankshaft, refine: int = 1) -> Mesh:
    """Mesh a crankshaft; ``refine`` splits every element of the file into that many (≥ 1)."""
    if refine < 1:
        raise ValueError("refine must be ≥ 1")
    from .errors import InputError

    in_file = crankshaft_elements(crankshaft)
    if refine * in_file > MAX_MESH_ELEMENTS:  # before anything is built
        raise InputError(f"mesh: {refine * in_file:,} elements ({in_file:,} in the file × refine {refine}); "
                         f"at most {MAX_MESH_ELEMENTS:,} (about 480,000 dof)")
    coords: list[np.ndarray] = [np.zeros(3)]
    elements: list[BeamElement] = []
    positions: dict[str, dict[str, int]] = {}

    def run(segment: Segment, direction: np.ndarray, member: str, role: str,
            reference: np.ndarray) -> list[int]:
        """Append the elements of one straight segment; return its node numbers."""
        n = segment.elements * refine
        step = segment.length_m / n
        nodes = [len(coords)]
        for _ in range(n):
            start = coords[-1]
            mid, end = start + 0.5 * step * direction, start + step * direction
            coords.extend([mid, end])
            first = len(coords) - 2
            triple = (first, first + 1, first + 2)
            elements.append(BeamElement(len(elements) + 1, triple, member, role, segment.section,
                                        step, local_frame(start, end, reference)))
            nodes.extend(triple[1:])
        return nodes

    axis = np.array([1.0, 0.0, 0.0])
    for member in crankshaft.members:
        if isinstance(member, ShaftMember):
            nodes = run(member.segment, axis, member.label, "shaft", SHAFT_REFERENCE)
            positions[member.label] = {"start": nodes[0], "middle": nodes[len(nodes) // 2],
                                       "end": nodes[-1]}
            continue
        assert isinstance(member, Throw)
        phi = math.radians(member.angle_deg)
        radial = np.array([0.0, math.cos(phi), math.sin(phi)])
        start = len(coords)
        for seg in member.web_out:
            run(seg, radial, member.label, "web", WEB_REFERENCE)
        pin = run(member.pin, axis, member.label, "pin", SHAFT_REFERENCE)
        for seg in reversed(member.web_in):
            run(seg, -radial, member.label, "web", WEB_REFERENCE)
        positions[member.label] = {"start": start, "end": len(coords), "pin_start": pin[0],
                                   "pin_middle": pin[len(pin) // 2], "pin_end": pin[-1]}
    # Webs end exactly on the axis in exact arithmetic; remove the round-off.
    xyz = np.array(coords)
    xyz[np.abs(xyz) < 1e-15] = 0.0
    return Mesh(crankshaft, xyz, tuple(elements), positions, refine)
