"""Modal analysis: closed-form shafts, the paper's Table 3, supported regression, mesh convergence."""

import math
from pathlib import Path

import numpy as np
import pytest

from simulate.assembly import assemble
from simulate.crankshaft import load_crankshaft, parse_crankshaft
from simulate.mesh import build_mesh
from simulate.modal import SPARSE_ABOVE_DOF, generalized_eigen, modal_analysis, sparse_lowest_modes
from simulate.paper import TABLE3

DATA = Path(__file__).resolve().parents[2] / "data" / "crankshafts"
PAPER = DATA / "paper_4cyl.toml"


def paper_modes(supports, count=8, refine=1):
    return modal_analysis(assemble(build_mesh(load_crankshaft(PAPER), refine), supports), count)


@pytest.fixture(scope="module")
def free_modes():
    return paper_modes("free")


# ----------------------------------------------------------------------------- closed forms


def straight_shaft(length_mm=1000.0, diameter_mm=20.0, elements=20):
    return parse_crankshaft({
        "name": "straight shaft",
        "sections": {"rod": {"shape": "circle", "diameter_mm": diameter_mm}},
        "members": [{"kind": "shaft", "label": "rod", "section": "rod", "length_mm": length_mm,
                     "elements": elements}],
    })


@pytest.mark.parametrize("elements", [20, 400])  # 246 dof: dense LAPACK; 4,806 dof: sparse Lanczos
def test_free_straight_shaft_against_closed_forms(elements):
    crank = straight_shaft(elements=elements)
    model = assemble(build_mesh(crank), "free")
    assert (model.n_dof > SPARSE_ABOVE_DOF) == (elements == 400)
    result = modal_analysis(model, 20)  # 7 bending pairs below axial
    assert result.rigid_body_modes == 6
    e, g, rho, length, d = 2.1e11, 2.1e11 / 2.6, 7850.0, 1.0, 0.02
    axial = 1 / (2 * length) * math.sqrt(e / rho)
    torsion = 1 / (2 * length) * math.sqrt(g / rho)
    # Free–free Euler–Bernoulli: (β₁L)² = 22.3733; slenderness 50 keeps shear/rotary effects < 0.1%.
    bending = 22.3733 / (2 * math.pi * length**2) * math.sqrt(e * (math.pi * d**4 / 64) / (rho * math.pi * d**2 / 4))
    by_kind = {}
    for mode in result.modes:
        by_kind.setdefault(mode.kind, []).append(mode)
    assert by_kind["axial"][0].frequency_hz == pytest.approx(axial, rel=1e-4)
    assert by_kind["torsion"][0].frequency_hz == pytest.approx(torsion, rel=1e-4)
    first_two = by_kind["bending"][:2]
    assert {m.plane for m in first_two} == {"I", "O"}
    for m in first_two:
        assert m.frequency_hz == pytest.approx(bending, rel=2e-3)


def test_rotating_every_throw_leaves_frequencies_unchanged():
    text = PAPER.read_text()
    turned = text.replace("angle_deg = 0.0", "angle_deg = 37.0").replace("angle_deg = 180.0", "angle_deg = 217.0")
    import tomllib
    crank = parse_crankshaft(tomllib.loads(turned))
    base = paper_modes("free", 12).frequencies_hz
    rotated = modal_analysis(assemble(build_mesh(crank), "free"), 12).frequencies_hz
    assert np.allclose(rotated, base, rtol=1e-8)


# ----------------------------------------------------------------------------- Table 3 (T4.3)


def test_t4_3_free_free_plane_sequence_matches_table3(free_modes):
    assert free_modes.rigid_body_modes == 6
    assert "".join(m.plane for m in free_modes.modes) == "".join(r.current_plane for r in TABLE3)
    assert "".join(m.plane for m in free_modes.modes) == "IOOIOIOI"


def test_t4_3_free_free_frequencies_against_table3(free_modes):
    errors = {r.order: abs(m.frequency_hz / r.current_hz - 1) for r, m in zip(TABLE3, free_modes.modes)}
    for order in (3, 6, 7, 8):
        assert errors[order] < 0.06
    for order in (1, 2, 4, 5):  # the known gap of physics.md §9: the printed geometry is the limit
        assert errors[order] < 0.25
    assert sum(errors.values()) / 8 <= 0.10


def test_t4_3_mode_kinds(free_modes):
    kinds = [m.kind for m in free_modes.modes]
    assert kinds[2] == "torsion" and kinds[5] == "axial"
    assert kinds.count("bending") == 6


def test_t4_4_supported_closed_regression():
    # physics.md T4.4 (prototype values): 297.0 O, 322.5 I, 403.0 O, 629.0 O, 647.2 I, 712.7 I, ...
    proto = [(297.0, "O"), (322.5, "I"), (403.0, "O"), (629.0, "O"), (647.2, "I"), (712.7, "I"),
             (1036.3, "O"), (1170.1, "I")]
    result = paper_modes("bearings")
    assert result.rigid_body_modes == 2
    for mode, (f, plane) in zip(result.modes, proto):
        assert mode.frequency_hz == pytest.approx(f, abs=0.15)
        assert mode.plane == plane
    assert result.modes[2].kind == "torsion" and result.modes[5].kind == "axial"


@pytest.mark.parametrize("supports", ["free", "bearings"])
def test_sparse_eigensolution_equals_the_dense_one(supports):
    # The fast path (shift-invert Lanczos, used above SPARSE_ABOVE_DOF) against dense LAPACK on the
    # same refined model, rigid-body modes included; M-orthonormal like LAPACK's.
    model = assemble(build_mesh(load_crankshaft(PAPER), 3), supports)
    assert model.n_dof < SPARSE_ABOVE_DOF  # so generalized_eigen is the dense reference here
    lam_d, phi_d = generalized_eigen(model.stiffness, model.mass, 30)
    lam_s, phi_s = sparse_lowest_modes(model.stiffness, model.mass, 30)
    rigid = lam_d < (2 * math.pi) ** 2
    assert rigid.sum() == (6 if supports == "free" else 2) and np.array_equal(rigid, lam_s < (2 * math.pi) ** 2)
    np.testing.assert_allclose(lam_s[~rigid], lam_d[~rigid], rtol=1e-8)
    assert np.allclose(phi_s.T @ (model.mass @ phi_s), np.eye(30), atol=1e-10)
    # Each elastic mode is the same vector up to its sign (the lowest 30 are all simple here).
    overlap = np.abs(np.einsum("ij,ij->j", phi_s, model.mass @ phi_d))[~rigid]
    assert np.all(overlap > 1 - 1e-8)
    again = sparse_lowest_modes(model.stiffness, model.mass, 30)  # a fixed Lanczos start: the same bits
    assert np.array_equal(again[0], lam_s) and np.array_equal(again[1], phi_s)


@pytest.mark.parametrize("supports", ["free", "bearings"])
@pytest.mark.parametrize("refine", [2, 4, 16])  # 16: 7,302 dof, the sparse path
def test_mesh_refinement_changes_first_8_frequencies_by_less_than_half_percent(supports, refine):
    coarse = paper_modes(supports).frequencies_hz
    fine = paper_modes(supports, refine=refine).frequencies_hz
    assert np.max(np.abs(fine / coarse - 1)) < 5e-3


def test_mode_shapes_are_mass_orthonormal(free_modes):
    model = assemble(build_mesh(load_crankshaft(PAPER)), "free")
    phi = free_modes.shapes
    assert np.allclose(phi.T @ (model.mass @ phi), np.eye(phi.shape[1]), atol=1e-10)
    lam = (2 * math.pi * free_modes.frequencies_hz) ** 2
    assert np.allclose(phi.T @ (model.stiffness @ phi), np.diag(lam), rtol=0, atol=1e-8 * lam.max())
