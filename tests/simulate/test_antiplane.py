"""The anti-plane strip FE behind the inclined-crack mode-III factor (simulate/antiplane.py)."""

import math

import pytest

pytest.importorskip("gmsh", reason="gmsh (a dev extra) meshes the anti-plane strip")

from simulate.antiplane import inclined_mode3_factor, strip_energy, strip_model_compliance  # noqa: E402
from simulate.crack import inclined_mode3_factor as tabulated  # noqa: E402

COARSE = dict(tip_ratio=2.5e-4, size_ratio=0.08)


def test_intact_strip_energy_is_uniform_shear():
    # Ends sheared apart by Δ = 1 over 2L = 6 h: U = ½ μ h Δ² / (2L) = 1/12 (μ = h = 1).
    assert strip_energy(0.0, 0.0, **COARSE) == pytest.approx(1 / 12, rel=1e-10)


def test_perpendicular_crack_matches_the_exact_strip_solution():
    # F_III = sqrt(tan(πs/2)/(πs/2)) is exact for the anti-plane edge crack (Tada, Paris & Irwin);
    # the FE, with its 0.001 h slot, lands within 1%.
    intact = strip_energy(0.0, 0.0, **COARSE)
    added = 1 / (2 * strip_energy(0.3, 0.0, **COARSE)) - 1 / (2 * intact)
    assert added / strip_model_compliance(0.3, 0.0) == pytest.approx(1.0, abs=0.01)


def test_tabulated_factor_reproduces_the_fe():
    assert inclined_mode3_factor(0.3, **COARSE) == pytest.approx(tabulated(0.3, 45.0), rel=2e-3)
    assert math.isfinite(tabulated(1.1314, 45.0))
