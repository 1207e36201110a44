"""Solid-FE check of the crack element: beam side, mode classification, and one real CalculiX case."""

import math

from pathlib import Path

import numpy as np
import pytest

from simulate.sections import Material, st_venant_beta
from simulate.errors import InputError
from simulate.solid import PointMass, classify_end_motion, ccx_available, point_mass_cloud, rigid_motion_fit
from simulate.validation import (BarCase, bar_beam_modes, bare_crankshaft, first_of_each_kind, modal_assurance,
                                 pair_modes_by_shape)

DATA = Path(__file__).resolve().parents[2] / "data" / "crankshafts"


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


# ----------------------------------------------------------------------------- modes by shape


def test_rigid_motion_fit_recovers_a_rigid_motion_exactly_and_measures_deformation():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(30, 3)) * 0.01 + [0.1, 0.02, -0.03]
    centre = np.array([0.1, 0.0, 0.0])
    t, theta = rng.normal(size=3), rng.normal(size=3)
    u = t + np.cross(theta, pts - centre)
    coef, misfit = rigid_motion_fit(pts, u, centre)
    assert np.allclose(coef, np.r_[t, theta], rtol=1e-10, atol=1e-12) and misfit < 1e-12
    stretch = np.zeros_like(pts)
    stretch[:, 0] = (pts[:, 0] - pts[:, 0].mean()) * 50.0  # uniform strain: no rigid part but the mean
    _, misfit = rigid_motion_fit(pts, u * 0.0 + stretch, centre)
    assert misfit > 0.5


def test_modal_assurance_is_one_for_the_same_shape_zero_for_orthogonal_ones():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(3, 5, 6))
    mac = modal_assurance(a, np.stack([-2.5 * a[0], a[1] * 1e-3, a[2]]), 0.03)
    assert np.allclose(np.diag(mac), 1.0) and np.all(mac <= 1.0 + 1e-12)
    moves = np.zeros((1, 5, 6)); moves[0, :, :3] = 1.0
    turns = np.zeros((1, 5, 6)); turns[0, :, 3:] = 1.0
    assert modal_assurance(moves, turns, 0.03)[0, 0] == 0.0
    # The rotations weigh length² as much as the translations: [1, 1] against [1, 0] gives 1/(1 + L²)
    both = np.zeros((1, 1, 6)); both[0, 0, [0, 3]] = 1.0
    one = np.zeros((1, 1, 6)); one[0, 0, 0] = 1.0
    assert modal_assurance(both, one, 0.5)[0, 0] == pytest.approx(1 / 1.25)


def test_pairing_by_shape_finds_a_permuted_and_noisy_set():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(60, 6)))
    beam = q.T.reshape(6, 10, 6)
    perm = np.array([2, 0, 1, 5, 3, 4])
    solid = beam[perm] * rng.uniform(0.5, 2, size=(6, 1, 1)) + 0.02 * rng.normal(size=beam.shape)
    rows, _ = pair_modes_by_shape(np.arange(6.0) + 1, beam, (np.arange(6.0) + 1)[perm] * 1.1, solid, 1.0)
    assert [r["solid"] for r in rows] == [int(np.flatnonzero(perm == i)[0]) for i in range(6)]
    assert all(r["mac"] > 0.9 > r["second_mac"] for r in rows)
    assert all(r["error_pct"] == pytest.approx(100 * (1 / 1.1 - 1)) for r in rows)


def test_bare_crankshaft_carries_only_its_members_mass():
    """Rigid translation: uᵀMu is Σ ρ A L over the elements (consistent mass) for the bare shaft,
    plus every lumped and piston–rod mass for the full one."""
    from simulate.assembly import assemble
    from simulate.crankshaft import load_crankshaft
    from simulate.mesh import build_mesh

    crank = load_crankshaft(DATA / "paper_4cyl.toml")
    rho = crank.material.density_kg_m3
    masses = {}
    for name, c in (("full", crank), ("bare", bare_crankshaft(crank))):
        mesh = build_mesh(c)
        model = assemble(mesh, "free")
        u = np.zeros(model.dofs.n_dof)
        u[model.dofs.components() == 1] = 1.0  # u_y everywhere
        masses[name] = float(u @ (model.mass @ u))
        members = sum(rho * c.section(el.section).properties(c.material).area_m2 * el.length_m for el in mesh.elements)
    added = sum(m.mass_kg for m in crank.lumped_masses) + sum(2 * getattr(m, "pin_end_mass_kg", 0.0) for m in crank.members)
    assert added > 10.0
    assert masses["bare"] == pytest.approx(members, rel=1e-12)
    assert masses["full"] == pytest.approx(members + added, rel=1e-12)


@pytest.mark.skipif(ccx_available() is None, reason="CalculiX (ccx) is not installed: apt-get install calculix-ccx")
@pytest.mark.parametrize("end_mass", [False, True])
def test_solid_bar_modes_read_on_beam_nodes_pair_with_the_timoshenko_beam(tmp_path, end_mass):
    """A free–free solid bar read by rigid fits on a beam's nodes: its first eight modes to 6.5 kHz
    (bending both ways, torsion, axial) pair one to one with an independent Timoshenko beam's by
    MAC > 0.99 and within 1% in Hz — two of them 0.1% apart, which only the shapes tell apart.
    With a rigid end mass (CalculiX point masses on a rigid body holding the end face; the beam's
    lumped mass on its end node) the same holds: the mass and its inertia reach the solid."""
    pytest.importorskip("gmsh", reason="the gmsh Python package is not installed")
    from simulate.modal import generalized_eigen
    from simulate.sections import rectangle_section
    from simulate.solid import SolidMesh, _bar_with_slot, solid_section_modes
    from .straight_beam import assemble_straight_beam

    bar = BarCase()
    mat = bar.material
    coords, tets, _ = _bar_with_slot(bar.length_m, bar.width_m, bar.thickness_m, 0.0,
                                     SolidMesh(size_m=0.016, tip_size_m=0.0008, face_size_m=0.003))
    n_el = 8
    xs = np.linspace(0.0, bar.length_m, 2 * n_el + 1)
    points = np.column_stack([xs, 0 * xs, 0 * xs])
    lump = PointMass((bar.length_m, 0.0, 0.0), 2.0, (1.0e-3, 2.0e-3, 2.5e-3))
    used = np.unique(tets)
    face = used[np.abs(coords[used, 0] - bar.length_m) < 1e-9]
    solid = solid_section_modes(coords, tets, mat, points, 8, tmp_path, "bar", neighbours=30,
                                masses=[(lump, face)] if end_mass else ())
    sec = rectangle_section(bar.width_m, bar.thickness_m, mat.poisson_ratio)
    k, m = assemble_straight_beam(bar.length_m, n_el, sec, mat.youngs_modulus_pa, mat.shear_modulus_pa,
                                  mat.density_kg_m3)
    if end_mass:
        end = 6 * (xs.size - 1)
        m[end:end + 6, end:end + 6] += np.diag([lump.mass_kg] * 3 + list(lump.inertia_kg_m2))
    lam, vec = generalized_eigen(k, m, 14)
    keep = lam > (2 * math.pi) ** 2
    beam_hz = np.sqrt(lam[keep]) / (2 * math.pi)
    shapes = vec[:, keep].T.reshape(keep.sum(), xs.size, 6)
    rows, _ = pair_modes_by_shape(beam_hz, shapes, solid.frequencies_hz, solid.motions, 0.03)
    assert np.median(solid.misfit[:4]) < 0.05  # the bar's sections move nearly rigidly at low modes
    paired = [r for r in rows if r["mac"] > 0.99]
    assert len(paired) >= 6 and len({r["solid"] for r in paired}) == len(paired)
    for r in paired:
        # With the end mass: the unweighted MAC of M-orthogonal modes is no longer 0 off the pair, and
        # the rigid end face restrains the rectangle's warping, which a St Venant beam lets free
        # (the torsion modes 0.7 and 1.4% stiffer in the solid; bending and axial within 0.8%).
        assert abs(r["error_pct"]) < (1.5 if end_mass else 1.0) and r["second_mac"] < (0.3 if end_mass else 0.1)


@pytest.mark.parametrize("mass, inertia", [(10.15, (0.15, 0.075, 0.075)), (2.01, (6.38e-3, 3.65e-3, 3.65e-3)),
                                           (3.0, (0.02, 0.03, 0.04)), (0.9, (0.0, 0.0, 0.0))])
def test_point_mass_cloud_has_the_mass_centre_and_inertia_tensor_of_the_rigid_body(mass, inertia):
    """Σm = M, Σm(x − p) = 0 and Σm(|r|²I − r rᵀ) = diag(I) about p — the flywheel and pulley of
    Table 2 among them (the flywheel's I_xx = I_yy + I_zz puts nothing on the x axis)."""
    p = np.array([0.4555, 0.01, -0.02])
    cloud = point_mass_cloud(PointMass(tuple(p), mass, inertia))
    m = np.array([kg for _, kg in cloud])
    r = np.array([xyz for xyz, _ in cloud]) - p
    assert np.all(m > 0) and m.sum() == pytest.approx(mass, rel=1e-12)
    assert np.allclose(m @ r, 0.0, atol=1e-15)
    tensor = sum(mk * (rk @ rk * np.eye(3) - np.outer(rk, rk)) for mk, rk in zip(m, r))
    assert np.allclose(tensor, np.diag(inertia), rtol=1e-12, atol=1e-15)


def test_point_mass_cloud_refuses_an_inertia_no_rigid_body_has():
    with pytest.raises(InputError, match="no rigid body"):
        point_mass_cloud(PointMass((0.0, 0.0, 0.0), 1.0, (1.0, 0.2, 0.2)))


def test_crankshaft_point_masses_and_their_ties():
    """The paper crankshaft's masses as point masses: pulley and flywheel at nodes 1 and 77 with
    Table 2's inertia, 0.9 kg at both ends of each of the four pins (§3.4); the flywheel is held
    by the whole end face within the radius, a pin mass by the nodes nearest to it."""
    from simulate.crankshaft import load_crankshaft
    from simulate.mesh import build_mesh
    from simulate.solid import _mass_ties, crankshaft_point_masses

    mesh = build_mesh(load_crankshaft(DATA / "paper_4cyl.toml"))
    masses = crankshaft_point_masses(mesh)
    xyz = mesh.coordinates_m
    assert len(masses) == 2 + 8 and sum(m.mass_kg for m in masses) == pytest.approx(2.01 + 10.15 + 8 * 0.9)
    assert masses[1].position_m == pytest.approx(tuple(xyz[76])) and masses[1].inertia_kg_m2 == (0.15, 0.075, 0.075)
    assert all(m.inertia_kg_m2 == (0.0, 0.0, 0.0) for m in masses[2:])
    end = xyz[:, 0].max()
    rng = np.random.default_rng(4)
    cloud = np.column_stack([rng.uniform(0, end, 400), rng.uniform(-0.03, 0.03, 400), rng.uniform(-0.03, 0.03, 400)])
    face = np.column_stack([np.full(50, end), rng.uniform(-0.03, 0.03, 50), rng.uniform(-0.03, 0.03, 50)])
    coords = np.vstack([cloud, face])
    used = np.arange(coords.shape[0])
    ties = _mass_ties(coords, used, masses[1], 30, 0.024)
    expected = 400 + np.flatnonzero(np.linalg.norm(face[:, 1:], axis=1) <= 0.024)
    assert sorted(ties.tolist()) == expected.tolist()
    ties = _mass_ties(coords, used, masses[2], 30, 0.024)
    d = np.linalg.norm(coords - np.asarray(masses[2].position_m), axis=1)
    assert ties.size == 30 and d[ties].max() <= np.sort(d)[29] + 1e-15


@pytest.mark.parametrize("count", [1, 2])
def test_section_modes_cache_reuses_only_the_same_inputs(tmp_path, count):
    from simulate.solid import SolidSectionModes, _cached_section_modes

    calls = []

    def solve():
        calls.append(1)
        rng = np.random.default_rng(len(calls))
        return tuple(SolidSectionModes(np.sort(rng.uniform(100, 900, 4)), rng.normal(size=(4, 3, 6)),
                                       rng.uniform(0, 0.1, (4, 3)), 1234) for _ in range(count))

    cache = tmp_path / "modes.json"
    first = _cached_section_modes(cache, {"mesh": [0.01], "n_modes": 4}, solve)
    again = _cached_section_modes(cache, {"mesh": [0.01], "n_modes": 4}, solve)
    assert len(calls) == 1 and len(again) == count and [p.name for p in tmp_path.iterdir()] == ["modes.json"]
    for a, b in zip(first, again):
        assert np.array_equal(a.frequencies_hz, b.frequencies_hz) and np.array_equal(a.motions, b.motions)
        assert np.array_equal(a.misfit, b.misfit) and a.n_nodes == b.n_nodes
    other = _cached_section_modes(cache, {"mesh": [0.007], "n_modes": 4}, solve)
    assert len(calls) == 2 and not np.array_equal(other[0].frequencies_hz, first[0].frequencies_hz)


def test_stiffening_sections_never_lowers_a_frequency_and_a_factor_of_one_changes_nothing():
    """K + (f − 1)·ΣK_e with f ≥ 1 adds a positive semi-definite matrix, so by Courant–Fischer no
    eigenvalue falls; f = 1 is the model itself."""
    from simulate.crankshaft import load_crankshaft
    from simulate.mesh import build_mesh
    from simulate.validation import crankshaft_free_mode_shapes

    mesh = build_mesh(load_crankshaft(DATA / "paper_4cyl.toml"))
    plain, _, _ = crankshaft_free_mode_shapes(mesh, 20)
    same, _, _ = crankshaft_free_mode_shapes(mesh, 20, stiffen={"web_pin_side": 1.0})
    stiff, _, _ = crankshaft_free_mode_shapes(mesh, 20, stiffen={"web_pin_side": 100.0, "web_journal_side": 100.0})
    assert np.allclose(same, plain, rtol=1e-10)
    assert np.all(stiff >= plain * (1 - 1e-10)) and stiff[0] > 1.1 * plain[0]


REFERENCE_MODES = Path(__file__).resolve().parents[2] / "benchmarks" / "solid_reference" / "modes"


@pytest.mark.parametrize("with_masses", [False, True])
def test_beam_crankshaft_against_the_committed_solid_modes(monkeypatch, with_masses):
    """The 4-cylinder beam crankshaft against its 3D solid (benchmarks/solid_reference/modes, read
    from the cache: nothing is meshed or solved). Below 3 kHz every beam mode has one solid partner
    (MAC ≥ 0.8, one to one) and is softer than it — 4.4–14.9% bare, 3.0–21.2% with the masses (docs/validation.md,
    "The 4-cylinder crankshaft's modes to 6 kHz, by shape"); a change to the beam model that moves
    these is a change to that section."""
    import simulate.solid as solid
    from simulate.crankshaft import load_crankshaft
    from simulate.mesh import build_mesh
    from simulate.validation import crankshaft_free_mode_shapes

    def no_solving(*args, **kwargs):
        raise AssertionError("the committed solid solve was not found under its key")

    monkeypatch.setattr(solid, "_crankshaft_with_slot", no_solving)
    crank = load_crankshaft(DATA / "paper_4cyl.toml")
    mesh = build_mesh(crank if with_masses else bare_crankshaft(crank))
    modes = solid.solid_crankshaft_section_modes(mesh, solid.SolidMesh(edge_ratio=4.0), 50, REFERENCE_MODES,
                                                 with_masses=with_masses)
    assert modes.n_nodes == 86104 and modes.frequencies_hz[-1] > 6000.0
    beam_hz, shapes, _ = crankshaft_free_mode_shapes(mesh, 60)
    rows, _ = pair_modes_by_shape(beam_hz, shapes, modes.frequencies_hz, modes.motions, 0.025)
    low = [r for r in rows if r["beam_hz"] <= 3000.0]
    assert len(low) == (15 if with_masses else 9)
    assert all(r["mac"] >= 0.8 for r in low) and len({r["solid"] for r in low}) == len(low)
    lo, hi = (-22.0, -2.0) if with_masses else (-16.0, -1.0)
    assert all(lo < r["error_pct"] < hi for r in low)
