"""The cracked crankshaft model: crack sites, dof map, T4.4 (2-node element), T4.5, T4.6."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from simulate.assembly import RX, RZ, UY, Crack, assemble, locate_crack
from simulate.crack import CrackModelOptions
from simulate.crankshaft import load_crankshaft
from simulate.errors import InputError
from simulate.mesh import build_mesh
from simulate.modal import modal_analysis

DATA = Path(__file__).resolve().parents[2] / "data" / "crankshafts"


@pytest.fixture(scope="module")
def mesh():
    return build_mesh(load_crankshaft(DATA / "paper_4cyl.toml"))


def open_modes(mesh, supports, crack, count=8):
    model = assemble(mesh, supports, crack)
    return modal_analysis(dataclasses.replace(model, stiffness=model.stiffness_open), count).frequencies_hz


def test_element_16_site_matches_physics_4_1(mesh):
    site = locate_crack(mesh, Crack(16, 0.2))
    assert (site.cracked_node, site.cracked_end, site.mouth_sign, site.lean_sign) == (31, "i", -1, 1)
    assert (site.width_m, site.thickness_m) == pytest.approx((0.070, 0.041))


@pytest.mark.parametrize("element", [5, 7, 14, 16, 23, 25, 32, 34, 3, 9, 12, 18])
def test_every_fillet_web_can_carry_a_crack_mouth_toward_its_neighbour(mesh, element):
    site = locate_crack(mesh, Crack(element, 0.1))
    e = site.element
    # The cracked node is shared with a pin (pin-side webs) or a journal (journal-side webs).
    neighbour = [x for x in mesh.elements if x is not e and site.cracked_node in (x.nodes[0], x.nodes[2])]
    assert neighbour and neighbour[0].role in ("pin", "shaft")
    far = neighbour[0].nodes[2] if neighbour[0].nodes[0] == site.cracked_node else neighbour[0].nodes[0]
    toward = mesh.coordinates_m[far - 1] - mesh.coordinates_m[site.cracked_node - 1]
    assert np.sign(toward @ e.rotation[2]) == site.mouth_sign
    assert site.lean_sign == (1 if site.cracked_end == "i" else -1)


@pytest.mark.parametrize("element,depth,words", [
    (6, 0.1, "a pin element"), (1, 0.1, "a shaft element"), (4, 0.1, "middle web section"),
    (39, 0.1, "no such element"), (16, 0.7, "must be in [0, 0.6] (strip_torsion = 'solid' is tabulated"),
    (16, -0.1, "must be in"),
])
def test_bad_cracks_are_one_line_errors(mesh, element, depth, words):
    with pytest.raises(InputError, match=None) as exc:
        locate_crack(mesh, Crack(element, depth))
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_the_free_strip_element_takes_cracks_to_the_strip_limit(mesh):
    from simulate.crack import EXACT

    locate_crack(mesh, Crack(16, 1.1, EXACT))
    with pytest.raises(InputError, match=r"must be in \[0, 1.131\] \(through-thickness depth"):
        locate_crack(mesh, Crack(16, 1.2, EXACT))


def test_cracked_model_drops_the_mid_node_and_keeps_paper_numbers(mesh):
    model = assemble(mesh, "bearings", Crack(16, 0.2))
    assert model.n_dof == 456 and 32 not in model.dofs.nodes
    assert model.dofs.index(33, 0) == 6 * 31  # node 33 follows node 31 directly
    with pytest.raises(KeyError):
        model.dofs.index(32, 0)
    diff = (model.stiffness_open - model.stiffness).tocoo()
    touched = sorted({int(model.dofs.nodes[i // 6]) for i in diff.row if abs(diff.data[0]) > 0})
    assert touched == [31, 33]  # K_a and K_b differ only in the crack element's block


def test_t4_4_two_node_closed_element_moves_supported_modes_less_than_half_percent(mesh):
    base = modal_analysis(assemble(mesh, "bearings"), 8).frequencies_hz
    closed = modal_analysis(assemble(mesh, "bearings", Crack(16, 0.0)), 8).frequencies_hz
    assert np.max(np.abs(closed / base - 1)) < 5e-3


def test_t4_5_firing_force_on_pin_2_opens_the_crack(mesh):
    model = assemble(mesh, "bearings", Crack(16, 0.2))
    d = model.dofs
    f = np.zeros(model.n_dof)
    for node, share in zip((29, 30, 31), (1 / 6, 2 / 3, 1 / 6)):
        f[d.index(node, UY)] = 1e4 * share  # +Y: toward the axis for pin 2 at −Y
    k = model.stiffness.toarray()
    for comp in (0, RX):  # temporary restraints of the two rigid modes at node 39
        k[d.index(39, comp), d.index(39, comp)] += 1e8
    u = np.linalg.solve(k, f)
    theta_31, theta_33 = u[d.index(31, RZ)], u[d.index(33, RZ)]
    assert model.switch_vector() @ u > 0  # open
    assert theta_31 == pytest.approx(-4.03e-5, rel=5e-3)  # prototype
    assert theta_33 == pytest.approx(-5.15e-5, rel=5e-3)
    assert theta_33 - theta_31 < 0  # the paper's Eq. 12: open ⇔ Δθ ≤ 0 for element 16


@pytest.mark.parametrize("tractions", ["exact", "linearized"])
def test_t4_6_free_frequencies_fall_monotonically_with_depth(mesh, tractions):
    depths = [0.0, 0.1, 0.2, 0.3, 0.4, 0.6]
    options = CrackModelOptions(tractions=tractions)
    freqs = np.array([open_modes(mesh, "free", Crack(16, a, options)) for a in depths])
    assert np.all(np.diff(freqs, axis=0) <= 1e-9)
    assert np.all(freqs[-1] < freqs[0])
    if tractions == "exact":
        return  # the prototype values below were computed with physics.md §3.3's tractions
    # Prototype (c0_shear = True): mode 1 200.3 → 199.3 → 196.4, mode 4 434.2 → 432.7 → 428.5.
    assert freqs[[0, 2, 4], 0] == pytest.approx([200.3, 199.3, 196.4], abs=0.06)
    assert freqs[[0, 2, 4], 3] == pytest.approx([434.2, 432.7, 428.5], abs=0.06)
    eb = CrackModelOptions(c0_shear=False, tractions="linearized")
    mode4 = [open_modes(mesh, "free", Crack(16, a, eb))[3] for a in (0.0, 0.2, 0.4)]
    assert mode4 == pytest.approx([434.4, 432.9, 428.7], abs=0.06)


@pytest.mark.parametrize("element", [16, 5])  # c = i and c = j
def test_stress_indicator_is_the_mouth_stress(mesh, element):
    # D19: g·u = F_x/A + 6 s_f M_y/(wh²); a pure axial stretch of the web gives F_x/A only.
    model = assemble(mesh, "bearings", Crack(element, 0.2, CrackModelOptions(indicator="stress")))
    g = model.switch_vector()
    u = np.zeros(model.n_dof)
    strain = 1e-6
    site = model.crack_site
    first, _, last = site.element.nodes
    e1 = site.element.rotation[0]
    u[model.dofs.index(last, 0): model.dofs.index(last, 0) + 3] = strain * site.element.length_m * e1
    assert g @ u == pytest.approx(2.1e11 * strain, rel=1e-9)


@pytest.mark.parametrize("element", [16, 5])  # c = i and c = j
def test_stress_and_rotation_indicators_agree_in_pure_bending(mesh, element):
    rot = assemble(mesh, "bearings", Crack(element, 0.2)).switch_vector()
    model = assemble(mesh, "bearings", Crack(element, 0.2, CrackModelOptions(indicator="stress")))
    g = model.switch_vector()
    site = model.crack_site
    first, _, last = site.element.nodes
    e2 = site.element.rotation[1]
    u = np.zeros(model.n_dof)
    # Uniform curvature about e2 over the element: relative rotation Δθ along e2, and the
    # matching transverse displacement of j so that no shear is strained (w' = −θ_y, §0.5).
    dtheta = 1e-6
    e3 = site.element.rotation[2]
    u[model.dofs.index(last, RX): model.dofs.index(last, RX) + 3] = dtheta * e2
    u[model.dofs.index(last, 0): model.dofs.index(last, 0) + 3] = -0.5 * dtheta * site.element.length_m * e3
    assert np.sign(g @ u) == np.sign(rot @ u) != 0


# The crack option closed_element = "intact": the web keeps its 3-node Timoshenko element and the
# crack adds K_ec(a) − K_ec(0) on the end nodes (simulate/crack.py, simulate/assembly.py).
INTACT = dataclasses.replace(Crack(16, 0.1).options, closed_element="intact")  # the default element, intact when closed


def test_timoshenko3_web_element_condenses_to_the_exact_two_node_element():
    # D10: K_ec(0), from the closed-form Timoshenko flexibility C0, is the exact uniform
    # Timoshenko beam; the 3-node element's static condensation onto its end nodes is that too
    # (a uniform beam's end stiffness is exact for any element that holds cubic fields).
    from simulate.crack import cracked_element_stiffness
    from simulate.crankshaft import Material
    from simulate.elements import timoshenko3_stiffness
    from simulate.sections import rectangle_section

    mat = Material()
    for length in (0.02, 0.045, 0.1):
        props = rectangle_section(0.070, 0.041, mat.poisson_ratio)
        k3 = timoshenko3_stiffness(length, props, mat.youngs_modulus_pa, mat.shear_modulus_pa)
        ends, mid = np.r_[0:6, 12:18], np.arange(6, 12)
        condensed = k3[np.ix_(ends, ends)] - k3[np.ix_(ends, mid)] @ np.linalg.solve(k3[np.ix_(mid, mid)],
                                                                                    k3[np.ix_(mid, ends)])
        k2 = cracked_element_stiffness(length, 0.070, 0.041, 0.0, mat, "i", -1, 1, CrackModelOptions())
        assert np.max(np.abs(condensed - k2)) < 1e-12 * np.max(np.abs(k2))


def test_the_intact_web_refuses_the_papers_shear_free_c0():
    # Why "intact" needs c0_shear: the paper's Eq. 9 C0 (no 1/(kGA)) makes K_ec(0) stiffer than
    # the 3-node web's condensation (the exact Timoshenko element, above), so intact + [K_ec(a) −
    # K_ec(0)] loses more stiffness than the web has: K_cond − K_ec(0) is indefinite, not ≥ 0.
    from simulate.cli import main
    from simulate.crack import CRACK_MODELS, cracked_element_stiffness, crack_model_options
    from simulate.crankshaft import Material
    from simulate.elements import timoshenko3_stiffness
    from simulate.sections import rectangle_section

    mat = Material()
    props = rectangle_section(0.070, 0.041, mat.poisson_ratio)
    k3 = timoshenko3_stiffness(0.0195, props, mat.youngs_modulus_pa, mat.shear_modulus_pa)
    ends, mid = np.r_[0:6, 12:18], np.arange(6, 12)
    condensed = k3[np.ix_(ends, ends)] - k3[np.ix_(ends, mid)] @ np.linalg.solve(k3[np.ix_(mid, mid)], k3[np.ix_(mid, ends)])
    shear_free = cracked_element_stiffness(0.0195, 0.070, 0.041, 0.0, mat, "i", -1, 1, CRACK_MODELS["paper"])
    assert np.linalg.eigvalsh(condensed - shear_free).min() < -1e-3 * np.abs(condensed).max()
    with pytest.raises(ValueError, match="needs c0_shear = True"):
        dataclasses.replace(CRACK_MODELS["paper"], closed_element="intact")
    with pytest.raises(InputError, match="crack model 'paper' cannot take closed_element = 'intact': .*needs c0_shear = True"):
        crack_model_options("paper", "intact")
    for command in (["modes"], ["simulate", "--rpm", "1500", "--out", "unused.h5"]):
        assert main([*command, "--crankshaft", str(DATA / "paper_4cyl.toml"), "--crack", "16:0.2",
                     "--crack-model", "paper", "--closed-element", "intact"]) == 2


@pytest.mark.parametrize("element", [5, 16, 25, 34])
def test_intact_closed_state_is_exactly_the_uncracked_crankshaft(mesh, element):
    base = assemble(mesh, "bearings")
    model = assemble(mesh, "bearings", Crack(element, 0.3, INTACT))
    assert np.array_equal(model.dofs.nodes, base.dofs.nodes)  # the mid node stays
    assert abs(model.stiffness - base.stiffness).max() == 0.0
    assert abs(model.mass - base.mass).max() == 0.0
    diff = (model.stiffness_open - model.stiffness).tocoo()
    touched = sorted({int(model.dofs.nodes[i // 6]) for i, v in zip(diff.row, diff.data) if v != 0})
    first, _, last = mesh.element(element).nodes
    assert touched == [first, last]  # the crack acts on the end nodes only


@pytest.mark.parametrize("depth", [0.1, 0.4])
def test_intact_open_state_is_statically_the_paper_cracked_element(mesh, depth):
    # Exact condensation (above) makes intact + [K_ec(a) − K_ec(0)] and the paper's K_ec(a) the
    # same static stiffness: any load gives the same displacements at every node both models keep.
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    paper = assemble(mesh, "bearings", Crack(16, depth))
    intact = assemble(mesh, "bearings", Crack(16, depth, INTACT))
    loads = dict(zip((29, 30, 31, 24), np.random.default_rng(7).standard_normal((4, 6)) * 1e4))
    u = {}
    for name, model in (("paper", paper), ("intact", intact)):
        f = np.zeros(model.n_dof)
        for node, values in loads.items():
            f[[model.dofs.index(node, c) for c in range(6)]] = values
        # Bearings leave the shaft free to slide along and turn about X: hold u_X, θ_X at node 1.
        held = [model.dofs.index(1, 0), model.dofs.index(1, RX)]
        hold = sp.csr_matrix(([1e9, 1e7], (held, held)), shape=f.shape * 2)
        x = spla.spsolve((model.stiffness_open + hold).tocsc(), f)
        u[name] = np.array([x[[model.dofs.index(n, c) for c in range(6)]] for n in paper.dofs.nodes])
    assert np.max(np.abs(u["intact"] - u["paper"])) < 1e-8 * np.max(np.abs(u["paper"]))
    # … while the dynamics differ: the paper element's EB mass has no rotary inertia (D11).
    assert intact.mass.diagonal().sum() != paper.mass.diagonal().sum()
