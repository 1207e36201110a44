"""Crankshaft scatter (simulate/variation.py): what is scaled, what is not, and symmetry breaking."""

from pathlib import Path

import numpy as np
import pytest

from simulate.assembly import assemble
from simulate.crankshaft import load_crankshaft
from simulate.errors import InputError
from simulate.mesh import build_mesh
from simulate.modal import modal_analysis
from simulate.variation import throws, with_bearing_scatter, with_throw_tolerances

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.fixture(scope="module")
def crank():
    return load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")


def frequencies(c, count=8):
    return np.array([m.frequency_hz for m in modal_analysis(assemble(build_mesh(c), "bearings"), count).modes])


def test_unit_factors_change_nothing(crank):
    same = with_throw_tolerances(with_bearing_scatter(crank, [1.0] * len(crank.bearings)), [(1.0, 1.0, 1.0)] * 4)
    assert np.allclose(frequencies(same), frequencies(crank), rtol=1e-12)


def test_throw_tolerance_scales_only_its_throw(crank):
    scaled = with_throw_tolerances(crank, [(1.02, 0.98, 1.01), (1, 1, 1), (1, 1, 1), (1, 1, 1)])
    t1, t2 = throws(scaled)[:2]
    web = scaled.section(t1.web_out[-1].section)
    base = crank.section("web_pin_side")
    assert web.width_m == pytest.approx(1.02 * base.width_m) and web.thickness_m == pytest.approx(0.98 * base.thickness_m)
    assert scaled.section(t1.pin.section).diameter_m == pytest.approx(1.01 * crank.section("pin").diameter_m)
    assert scaled.section(t2.web_out[-1].section).width_m == base.width_m
    assert t1.crank_radius_m == throws(crank)[0].crank_radius_m  # the stroke is not a tolerance
    # The mirror-symmetric crank has pairs of modes symmetric/antisymmetric about the middle;
    # one throw's tolerance moves the frequencies.
    assert not np.allclose(frequencies(scaled), frequencies(crank), rtol=1e-4)


def test_bearing_scatter(crank):
    f = [0.8, 1.0, 1.2, 1.0, 1.1]
    c = with_bearing_scatter(crank, f, damping_factor=0.7)
    for b0, b1, k in zip(crank.bearings, c.bearings, f):
        assert b1.stiffness_n_per_m == pytest.approx(tuple(k * x for x in b0.stiffness_n_per_m))
        assert b1.damping_n_s_per_m == pytest.approx(tuple(0.7 * x for x in b0.damping_n_s_per_m))
    stiffer = with_bearing_scatter(crank, [1.2] * 5)
    assert np.all(frequencies(stiffer, 4) >= frequencies(crank, 4))  # Rayleigh: stiffer support
    with pytest.raises(InputError):
        with_bearing_scatter(crank, [1.0] * 4)
    with pytest.raises(InputError):
        with_throw_tolerances(crank, [(1.0, 1.0, 0.0)] * 4)
