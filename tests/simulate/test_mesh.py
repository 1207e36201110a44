"""Mesh of the paper crankshaft against physics.md §4.1 (numbering, coordinates, frames)."""

from pathlib import Path

import numpy as np
import pytest

from simulate.crankshaft import load_crankshaft
from simulate.errors import InputError
from simulate.mesh import MAX_MESH_ELEMENTS, build_mesh, crankshaft_elements

DATA = Path(__file__).resolve().parents[2] / "data" / "crankshafts"


@pytest.fixture(scope="module")
def paper_mesh():
    return build_mesh(load_crankshaft(DATA / "paper_4cyl.toml"))


def test_paper_mesh_has_38_elements_and_77_nodes(paper_mesh):
    assert paper_mesh.n_elements == 38 and paper_mesh.n_nodes == 77
    for e in paper_mesh.elements:
        assert e.nodes == (2 * e.number - 1, 2 * e.number, 2 * e.number + 1)


# physics.md §4.1 "Key node coordinates" (mm).
KEY_NODES = {1: (0, 0), 4: (82.875, 0), 5: (93.75, 0), 6: (93.75, 6.5), 7: (93.75, 13),
             8: (93.75, 20), 9: (93.75, 27), 10: (93.75, 36.75), 11: (93.75, 46.5),
             13: (137.25, 46.5), 21: (159.0, 0), 29: (180.75, -46.5), 31: (224.25, -46.5),
             32: (224.25, -36.75), 33: (224.25, -27), 34: (224.25, -20), 35: (224.25, -13),
             36: (224.25, -6.5), 37: (224.25, 0), 39: (246.0, 0), 57: (333.0, 0),
             74: (409.125, 0), 77: (455.5, 0)}


@pytest.mark.parametrize("node", sorted(KEY_NODES))
def test_key_node_coordinates(paper_mesh, node):
    x, y = KEY_NODES[node]
    assert np.allclose(paper_mesh.coordinates_m[node - 1] * 1e3, (x, y, 0.0), atol=1e-9)


def test_member_sections_follow_table1(paper_mesh):
    sections = {e.number: e.section for e in paper_mesh.elements}
    assert {n for n, s in sections.items() if s == "web_pin_side"} == {5, 7, 14, 16, 23, 25, 32, 34}
    assert {n for n, s in sections.items() if s == "web_middle"} == {4, 8, 13, 17, 22, 26, 31, 35}
    assert {n for n, s in sections.items() if s == "web_journal_side"} == {3, 9, 12, 18, 21, 27, 30, 36}
    assert {n for n, s in sections.items() if s == "pin"} == {6, 15, 24, 33}


def test_web_frames_width_along_z_thickness_along_x(paper_mesh):
    e16 = paper_mesh.element(16)  # the cracked element of the paper: web 4, inward, toward +Y
    assert e16.role == "web" and e16.length_m == pytest.approx(0.0195)
    assert np.allclose(e16.rotation, [[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    e5 = paper_mesh.element(5)  # web 1, outward to pin 1 at +Y
    assert np.allclose(e5.rotation, [[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    for e in paper_mesh.elements:
        if e.role != "web":
            assert np.allclose(e.rotation, np.eye(3))


@pytest.mark.parametrize("refine", [2, 4])
def test_refinement_splits_every_element(refine):
    mesh = build_mesh(load_crankshaft(DATA / "paper_4cyl.toml"), refine)
    assert mesh.n_elements == 38 * refine and mesh.n_nodes == 2 * 38 * refine + 1
    assert np.allclose(mesh.coordinates_m[mesh.node("journal 3", "middle") - 1], (0.246, 0, 0))
    assert np.allclose(mesh.coordinates_m[-1], (0.4555, 0, 0))


def test_single_cylinder_mesh():
    mesh = build_mesh(load_crankshaft(DATA / "single_cylinder.toml"))
    assert mesh.n_elements == 14 and mesh.n_nodes == 29
    e5 = mesh.element(5)
    assert e5.role == "web" and e5.section == "web_pin_side"
    assert mesh.element(6).role == "pin"


def test_a_mesh_beyond_its_element_limit_is_refused_before_it_is_built():
    crank = load_crankshaft(DATA / "paper_4cyl.toml")
    assert crankshaft_elements(crank) == len(build_mesh(crank).elements) == 38
    single = load_crankshaft(DATA / "single_cylinder.toml")
    assert crankshaft_elements(single) == len(build_mesh(single).elements)
    most = MAX_MESH_ELEMENTS // 38
    with pytest.raises(InputError, match=rf"^mesh: {38 * (most + 1):,} elements \(38 in the file × refine {most + 1}\)"):
        build_mesh(crank, most + 1)
