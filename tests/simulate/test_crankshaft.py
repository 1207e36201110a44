"""Crankshaft files: the shipped descriptions load, and every kind of bad file is one clear error."""

from pathlib import Path

import pytest

from simulate.cli import main
from simulate.crankshaft import Throw, load_crankshaft
from simulate.errors import InputError

DATA = Path(__file__).resolve().parents[2] / "data" / "crankshafts"

MINIMAL = """
name = "one-throw test shaft"

[sections]
shaft = { shape = "circle", diameter_mm = 40.0 }
web = { shape = "rectangle", width_mm = 60.0, thickness_mm = 20.0 }

[webs]
plain = [{ section = "web", length_mm = 30.0 }]

[[members]]
kind = "shaft"
label = "journal A"
section = "shaft"
length_mm = 40.0

[[members]]
kind = "throw"
label = "throw"
angle_deg = 0.0
web_out = "plain"
pin_section = "shaft"
pin_length_mm = 30.0
web_in = "plain"

[[members]]
kind = "shaft"
label = "journal B"
section = "shaft"
length_mm = 40.0

[[bearings]]
label = "A"
member = "journal A"
stiffness_n_per_m = [1e9, 1e9]
"""


def write(tmp_path, text, name="shaft.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_paper_crankshaft_converts_units_once():
    crank = load_crankshaft(DATA / "paper_4cyl.toml")
    assert crank.section("web_pin_side").width_m == pytest.approx(0.070)
    assert crank.section("journal").diameter_m == pytest.approx(0.048)
    throws = [m for m in crank.members if isinstance(m, Throw)]
    assert [t.angle_deg for t in throws] == [0.0, 180.0, 180.0, 0.0]
    assert all(t.crank_radius_m == pytest.approx(0.0465) for t in throws)
    assert crank.material.youngs_modulus_pa == pytest.approx(2.1e11)
    # D12 dashpots: c = 2·0.05·sqrt(k·4 kg).
    c = {b.label: b.damping_n_s_per_m[0] for b in crank.bearings}
    assert c["main bearing 1"] == pytest.approx(5.657e3, rel=1e-3)
    assert c["main bearing 3"] == pytest.approx(1.897e4, rel=1e-3)


def test_single_cylinder_file_loads():
    crank = load_crankshaft(DATA / "single_cylinder.toml")
    assert crank.bearings == ()
    assert crank.member("throw").crank_radius_m == pytest.approx(0.0515)


def test_minimal_file_is_valid(tmp_path):
    crank = load_crankshaft(write(tmp_path, MINIMAL))
    assert len(crank.members) == 3


BAD_CASES = {
    # name: (edit of MINIMAL, words the one-line message must contain)
    "missing field": (lambda t: t.replace('length_mm = 40.0\n\n[[members]]\nkind = "throw"',
                                          '\n[[members]]\nkind = "throw"'),
                      ["members[0].length_mm", "missing"]),
    "unknown key (typo)": (lambda t: t.replace("pin_length_mm = 30.0", "pin_lenght_mm = 30.0"),
                           ["members[1].pin_lenght_mm", "unknown key"]),
    "zero dimension": (lambda t: t.replace("diameter_mm = 40.0", "diameter_mm = 0.0"),
                       ["sections.shaft.diameter_mm", "must be > 0"]),
    "negative dimension": (lambda t: t.replace("pin_length_mm = 30.0", "pin_length_mm = -30.0"),
                           ["members[1].pin_length_mm", "must be > 0"]),
    "non-numeric value": (lambda t: t.replace("width_mm = 60.0", 'width_mm = "sixty"'),
                          ["sections.web.width_mm", "must be a number"]),
    "nan": (lambda t: t.replace("width_mm = 60.0", "width_mm = nan"),
            ["sections.web.width_mm", "finite"]),
    "boolean is not a number": (lambda t: t.replace("angle_deg = 0.0", "angle_deg = true"),
                                ["members[1].angle_deg", "must be a number"]),
    "unknown section": (lambda t: t.replace('pin_section = "shaft"', 'pin_section = "pinn"'),
                        ["members[1].pin_section", "no such section"]),
    "unknown web": (lambda t: t.replace('web_in = "plain"', 'web_in = "fancy"'),
                    ["members[1].web_in", "no such web"]),
    "unknown shape": (lambda t: t.replace('shape = "circle"', 'shape = "hexagon"'),
                      ["sections.shaft.shape", "must be one of"]),
    "unknown member kind": (lambda t: t.replace('kind = "throw"', 'kind = "crank"'),
                            ["members[1].kind", "must be one of"]),
    "webs that do not meet the pin": (
        lambda t: t.replace('[webs]\nplain = [{ section = "web", length_mm = 30.0 }]',
                            '[webs]\nplain = [{ section = "web", length_mm = 30.0 }]\n'
                            'short = [{ section = "web", length_mm = 25.0 }]')
                   .replace('web_in = "plain"', 'web_in = "short"'),
        ["members[1].web_in", "same pin"]),
    "bearing on a missing member": (lambda t: t.replace('member = "journal A"', 'member = "journal Z"'),
                                    ["bearings[0].member", "no such member"]),
    "bearing at a position the member lacks": (
        lambda t: t.replace('member = "journal A"\n', 'member = "journal A"\nposition = "pin_end"\n'),
        ["bearings[0].position", "must be one of"]),
    "duplicate member label": (lambda t: t.replace('label = "journal B"', 'label = "journal A"'),
                               ["members[2].label", "duplicate"]),
    "zero elements": (lambda t: t.replace('length_mm = 40.0\n\n[[bearings]]',
                                          'length_mm = 40.0\nelements = 0\n\n[[bearings]]'),
                      ["members[2].elements", "must be ≥ 1"]),
    "a hundred million elements in one run": (  # it hung meshing before
        lambda t: t.replace('length_mm = 40.0\n\n[[bearings]]', 'length_mm = 40.0\nelements = 100000000\n\n[[bearings]]'),
        ["members[2].elements", "must be ≤ 1000"]),
    "fractional elements": (lambda t: t.replace('length_mm = 40.0\n\n[[bearings]]',
                                                'length_mm = 40.0\nelements = 1.5\n\n[[bearings]]'),
                            ["members[2].elements", "integer"]),
    "wrong stiffness list": (lambda t: t.replace("[1e9, 1e9]", "[1e9]"),
                             ["bearings[0].stiffness_n_per_m", "list of 2"]),
    "poisson ratio out of range": (lambda t: t.replace(
        'name = "one-throw test shaft"',
        'name = "one-throw test shaft"\n[material]\npoisson_ratio = 0.6\n'),
        ["material.poisson_ratio", "must be ≤"]),
    "unknown top-level table (typo)": (lambda t: t.replace("[[bearings]]", "[[bearing]]"),
                                       ["bearing", "unknown key"]),
    "no members": (lambda t: t.split("[[members]]")[0], ["members", "missing"]),
    "not TOML": (lambda t: t.replace("[sections]", "[sections"), ["not valid TOML"]),
    "unknown shear coefficient": (lambda t: t.replace('name = "one-throw test shaft"',
                                                      'name = "one-throw test shaft"\nshear_coefficient = "coper"'),
                                  ["shear_coefficient", "must be one of"]),
    "section outside Hutchinson's range": (
        lambda t: t.replace('name = "one-throw test shaft"',
                            'name = "one-throw test shaft"\nshear_coefficient = "hutchinson"')
                   .replace("width_mm = 60.0, thickness_mm = 20.0", "width_mm = 90.0, thickness_mm = 20.0"),
        ["sections.web", "hutchinson", "outside its range"]),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_file_is_one_line_naming_the_field(case, tmp_path, capsys):
    edit, words = BAD_CASES[case]
    text = edit(MINIMAL)
    assert text != MINIMAL, "the edit did not apply"
    path = write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        load_crankshaft(path)
    message = str(exc.value)
    assert "\n" not in message
    for word in words:
        assert word in message
    # The CLI prints exactly that line and exits 2, with no traceback.
    assert main(["modes", "--crankshaft", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("crankcrack: error: ")
    assert "Traceback" not in err


def test_missing_file_is_one_line(tmp_path, capsys):
    assert main(["modes", "--crankshaft", str(tmp_path / "absent.toml")]) == 2
    err = capsys.readouterr().err
    assert "cannot read crankshaft file" in err and err.count("\n") == 1


def test_shear_coefficient_reaches_every_element_and_only_the_shear_terms(tmp_path):
    """``shear_coefficient = "hutchinson"`` changes the model's shear terms and nothing else;
    the default is physics.md D2's Cowper, bit for bit."""
    import numpy as np

    from simulate.assembly import assemble
    from simulate.mesh import build_mesh
    from simulate.sections import hutchinson_shear_factor_rectangle

    plain = load_crankshaft(write(tmp_path, MINIMAL))
    cowper = load_crankshaft(write(tmp_path, MINIMAL.replace(
        'name = "one-throw test shaft"', 'name = "one-throw test shaft"\nshear_coefficient = "cowper"'), "c.toml"))
    hutch = load_crankshaft(write(tmp_path, MINIMAL.replace(
        'name = "one-throw test shaft"', 'name = "one-throw test shaft"\nshear_coefficient = "hutchinson"'), "h.toml"))
    assert plain.shear_coefficient == "cowper" and hutch.shear_coefficient == "hutchinson"
    k = {name: assemble(build_mesh(c), "free").stiffness.toarray() for name, c in
         (("plain", plain), ("cowper", cowper), ("hutchinson", hutch))}
    m = {name: assemble(build_mesh(c), "free").mass.toarray() for name, c in (("plain", plain), ("hutchinson", hutch))}
    assert np.array_equal(k["plain"], k["cowper"])
    assert np.array_equal(m["plain"], m["hutchinson"])  # inertia does not depend on the coefficient
    assert not np.allclose(k["plain"], k["hutchinson"], rtol=1e-6, atol=0)
    web = hutch.section("web").properties(hutch.material, "hutchinson")
    assert web.shear_factor_z == hutchinson_shear_factor_rectangle(0.020, 0.060, 0.3)
