"""Solid-FE check of the crack element: beam side, mode classification, and one real CalculiX case."""

import math

from pathlib import Path

import numpy as np
import pytest

from simulate.sections import Material, st_venant_beta
from simulate.solid import classify_end_motion, ccx_available
from simulate.validation import BarCase, bar_beam_modes, first_of_each_kind


def test_beam_bar_uncracked_axial_and_torsion_against_closed_forms():
    bar = BarCase()
    modes = first_of_each_kind(*bar_beam_modes(bar, 0.0))
    mat = Material()
    axial = math.sqrt(mat.youngs_modulus_pa / mat.density_kg_m3) / (2 * bar.length_m)
    w, h = bar.width_m, bar.thickness_m
    jt = st_venant_beta(w / h) * w * h**3
    ip = w * h * (w * w + h * h) / 12
    torsion = math.sqrt(mat.shear_modulus_pa * jt / (mat.density_kg_m3 * ip)) / (2 * bar.length_m)
    assert modes["axial"] == pytest.approx(axial, rel=1e-4)
    assert modes["torsion"] == pytest.approx(torsion, rel=1e-4)
    assert modes["bending_xz"] < modes["bending_xy"]  # thinner direction bends first


def test_beam_bar_frequencies_fall_with_depth():
    bar = BarCase()
    f = [first_of_each_kind(*bar_beam_modes(bar, d)) for d in (0.0, 0.2, 0.4)]
    for kind in ("bending_xz", "bending_xy", "torsion", "axial"):
        assert f[0][kind] > f[1][kind] > f[2][kind]


@pytest.mark.parametrize("kind", ["axial", "torsion", "bending_xz", "bending_xy"])
def test_end_face_classification_of_synthetic_motions(kind):
    rng = np.random.default_rng(0)
    length = 0.4
    pts = np.vstack([np.column_stack([np.full(40, x), rng.uniform(-0.035, 0.035, 40),
                                      rng.uniform(-0.02, 0.02, 40)]) for x in (0.0, length)])
    y, z = pts[:, 1], pts[:, 2]
    motion = {"axial": np.column_stack([np.ones(80), 0 * y, 0 * y]),
              "torsion": np.column_stack([0 * y, -z * 30, y * 30]),
              "bending_xz": np.column_stack([z * 5, 0 * y, np.ones(80)]),
              "bending_xy": np.column_stack([-y * 5, np.ones(80), 0 * y])}[kind]
    motion = motion + 1e-3 * rng.normal(size=motion.shape)
    disp = {i: motion[i] for i in range(80)}
    assert classify_end_motion(pts, disp, length) == kind


@pytest.mark.skipif(ccx_available() is None, reason="CalculiX (ccx) is not installed: apt-get install calculix-ccx")
def test_one_small_solid_case_with_calculix(tmp_path):
    pytest.importorskip("gmsh", reason="the gmsh Python package is not installed")
    from simulate.solid import SolidMesh, solid_bar_modes

    bar = BarCase()
    mesh = SolidMesh(size_m=0.016, tip_size_m=0.0008, face_size_m=0.003)
    cracked, intact = solid_bar_modes(bar.length_m, bar.width_m, bar.thickness_m, 0.4, bar.material,
                                      mesh, n_modes=8, workdir=tmp_path)
    solid = first_of_each_kind(cracked.frequencies_hz, cracked.kinds)
    ref = first_of_each_kind(intact.frequencies_hz, intact.kinds)
    assert set(solid) >= {"bending_xz", "bending_xy", "torsion"}
    beam0 = first_of_each_kind(*bar_beam_modes(bar, 0.0))
    for kind in ("bending_xz", "bending_xy", "torsion"):
        assert ref[kind] == pytest.approx(beam0[kind], rel=0.02)  # independent solvers agree
    # The main opening term: the beam's drop in x–z bending matches the solid's (physics.md §3.9).
    beam = first_of_each_kind(*bar_beam_modes(bar, 0.4))
    ratio = (1 - beam["bending_xz"] / beam0["bending_xz"]) / (1 - solid["bending_xz"] / ref["bending_xz"])
    assert 0.85 < ratio < 1.15
    # A cached rerun returns the same numbers without solving again.
    again, _ = solid_bar_modes(bar.length_m, bar.width_m, bar.thickness_m, 0.4, bar.material,
                               mesh, n_modes=8, workdir=tmp_path)
    assert np.array_equal(again.frequencies_hz, cracked.frequencies_hz)


def test_single_cylinder_crack_site_and_solid_slot():
    """The single-cylinder check's crack: element 5's journal-side end, outer face, toward the pin;
    the solid's slot has exactly the slot's volume t·w·α and sits where the site says."""
    pytest.importorskip("gmsh", reason="the gmsh Python package is not installed")
    from simulate.crankshaft import load_crankshaft
    from simulate.mesh import build_mesh
    from simulate.solid import SolidMesh, _crankshaft_with_slot
    from simulate.validation import single_cylinder_crack_site

    root = Path(__file__).resolve().parents[2]
    mesh = build_mesh(load_crankshaft(root / "data" / "crankshafts" / "single_cylinder.toml"))
    site = single_cylinder_crack_site(mesh, 0.3)
    assert (site.cracked_end, site.mouth_sign, site.lean_sign, site.cracked_node) == ("i", -1, 1, 9)
    coords, tets, in_body = _crankshaft_with_slot(mesh, site, 0.3, SolidMesh(size_m=0.02), 0.002)
    p = coords[tets[~in_body][:, :4]]
    volume = np.abs(np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])).sum() / 6
    t, w, alpha = 0.3e-3, site.width_m, 0.3 * site.thickness_m
    assert volume == pytest.approx(t * w * alpha, rel=1e-6)
    slot = coords[np.unique(tets[~in_body])]
    web_plane = mesh.coordinates_m[site.cracked_node - 1][0]
    assert slot[:, 0].min() == pytest.approx(web_plane - site.thickness_m / 2, abs=2e-4)  # outer face
    r = slot[:, 1]  # radial: the 45° slot's mouth spans t/cos 45° of the face around 25.5 + 2 mm
    half_mouth = t / 2 / np.cos(np.pi / 4)
    assert r.min() == pytest.approx(0.0275 - half_mouth, abs=1e-5)
    assert r.max() == pytest.approx(0.0275 + (alpha + t / 2) * np.sin(np.pi / 4), abs=1e-5)  # the tip face


def test_single_cylinder_mesh_is_graded_at_the_reentrant_shaft_web_edges():
    """``SolidMesh.edge_ratio``: where the left journal (φ50) meets the face of web element 4 (a
    270° re-entrant edge, a stress singularity) the tets are edge_ratio× smaller than the far
    field."""
    pytest.importorskip("gmsh", reason="the gmsh Python package is not installed")
    from simulate.crankshaft import load_crankshaft
    from simulate.mesh import build_mesh
    from simulate.solid import SolidMesh, _crankshaft_with_slot
    from simulate.validation import single_cylinder_crack_site

    root = Path(__file__).resolve().parents[2]
    mesh = build_mesh(load_crankshaft(root / "data" / "crankshafts" / "single_cylinder.toml"))
    site = single_cylinder_crack_site(mesh, 0.0)
    journal_end = mesh.coordinates_m[site.cracked_node - 1 - 2][0]  # node 7: journal meets web 4
    size = 0.02

    def near_edge_sizes(edge_ratio):
        coords, tets, _ = _crankshaft_with_slot(mesh, site, 0.0, SolidMesh(size_m=size, edge_ratio=edge_ratio))
        p = coords[tets[:, :4]]
        radius = np.hypot(coords[:, 1], coords[:, 2])
        on_edge = np.abs(radius - 0.025) < 1e-6
        on_edge &= np.abs(np.abs(coords[:, 0] - journal_end) - 0.025) < 1e-6  # the web's faces, t = 50 mm
        touching = np.isin(tets[:, :4], np.flatnonzero(on_edge)).any(axis=1)
        edges = np.linalg.norm(p[touching][:, [0, 0, 0, 1, 1, 2]] - p[touching][:, [1, 2, 3, 2, 3, 3]], axis=2)
        return np.median(edges.max(axis=1)), touching.sum()

    h1, n1 = near_edge_sizes(1.0)
    h4, n4 = near_edge_sizes(4.0)
    assert n1 > 0 and n4 > 2 * n1
    # The longest edge of a tet on the edge spans sizes growing away from it (size/4 at the edge,
    # + (1 − 1/4)·size per 2·size of distance): ≈ 2× the size at the edge, against ≈ size ungraded.
    assert h4 < 0.5 * h1 and h4 < 2.5 * size / 4


REFERENCE = Path(__file__).resolve().parents[2] / "benchmarks" / "solid_reference"


def _solid_intact(folder: str) -> tuple[np.ndarray, list[str]]:
    """The intact bar's modes as CalculiX solved them (committed cache of validate-crack)."""
    import json

    path = next((REFERENCE / folder).glob("*_a0.000_*.json"))
    modes = json.loads(path.read_text())["modes"][0]
    return np.array(modes["frequencies_hz"]), modes["kinds"]


def test_hutchinson_coefficient_matches_the_solid_bars_bending_frequencies():
    """The uncracked 400 × 70 × 41 bar: the first four x–z bending frequencies of a C3D10 solid
    against the Timoshenko beam with Cowper's and with Hutchinson's coefficient."""
    solid_f, solid_k = _solid_intact("mesh1")
    solid = solid_f[[k == "bending_xz" for k in solid_k]][:4]
    errors = {}
    for name in ("cowper", "hutchinson"):
        f, kinds = bar_beam_modes(BarCase(), 0.0, shear_coefficient=name, count=16)
        beam = np.array([x for x, k in zip(f, kinds) if k == "bending_xz"][:4])
        errors[name] = np.abs(beam / solid - 1)
    assert errors["hutchinson"].max() < 0.0025
    assert errors["cowper"][2:].min() > 0.004  # Cowper's modes 3 and 4 are 0.45–0.53% low
    assert np.all(errors["hutchinson"][1:] < errors["cowper"][1:])


@pytest.mark.parametrize("json_name", ["validate_bar_default_mesh1.json", "validate_bar_phi0_default_mesh1.json",
                                       "validate_bar_default_mesh1.4.json", "validate_bar100x25_default_mesh1.json"])
def test_default_element_with_hutchinson_half_bars_meets_the_bar_acceptance(json_name):
    """Issue 4's bar clause, against the committed CalculiX results: with half-bars whose intact
    bending frequencies match the solid's, the default crack element's drop is within 10% of the
    solid's for every mode kind and depth 0.1–0.4, and every frequency within 1%."""
    import json
    from dataclasses import replace

    from simulate.crack import CALIBRATED

    solid = json.loads((REFERENCE / json_name).read_text())
    bar = BarCase(*(x * 1e-3 for x in solid["bar_mm"]))
    options = replace(CALIBRATED, angle_deg=solid["angle_deg"])
    base = first_of_each_kind(*bar_beam_modes(bar, 0.0, options, shear_coefficient="hutchinson"))
    checked = 0
    for row in solid["rows"][1:]:
        beam = first_of_each_kind(*bar_beam_modes(bar, row["depth_ratio"], options,
                                                  shear_coefficient="hutchinson"))
        for mode in row["modes"]:
            kind = mode["kind"]
            assert beam[kind] == pytest.approx(mode["solid_hz"], rel=0.01)
            ratio = (100 * (1 - beam[kind] / base[kind])) / mode["solid_drop_pct"]
            assert 0.9 <= ratio <= 1.1, (row["depth_ratio"], kind, ratio)
            checked += 1
    assert checked >= 8
