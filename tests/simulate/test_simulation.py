"""The paper crankshaft running at 1500 rpm: linear limit, crack index, Δt convergence
(physics.md T5.3, T7.2–T7.4). Each simulation takes seconds; records are shortened to 8 cycles
(6 discarded), which physics.md's steady-state test shows is already steady (error < 1e-6)."""

from pathlib import Path

import numpy as np
import pytest

from simulate.assembly import Crack, rigid_body_modes
from simulate.crack import LINEARIZED, CrackModelOptions
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.harmonic import linear_steady_state
from simulate.loads import OperatingPoint
from simulate.simulation import SolverSettings, prepare, run_simulation, time_grid
from simulate.spectra import ROTATING_CHANNELS, order_spectrum
from simulate.transient import SwitchRule, breathing_transient

DATA = Path(__file__).resolve().parents[2] / "data"
SHORT = SolverSettings(cycles=8, discard_cycles=6)
POINT = OperatingPoint(1500.0)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def files():
    return (load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml"),
            load_engine(DATA / "engines" / "paper_engine.toml"))


_CACHE = {}


def simulate(files, depth, settings=SHORT, options=LINEARIZED):
    """physics.md T7's setting; its prototype numbers were computed with §3.3's tractions."""
    key = (depth, settings, options)
    if key not in _CACHE:
        _CACHE[key] = run_simulation(*files, POINT, Crack(16, depth, options), settings)
    return _CACHE[key]


def test_t5_3_linear_limit_split_steps_and_frequency_domain(files):
    run = prepare(*files, POINT, Crack(16, 0.0), SHORT)
    dt, per = time_grid(POINT, SHORT)
    n = SHORT.cycles * per
    out = np.array(list(run.output_dofs.values()))
    kwargs = dict(outputs=out, record_from=SHORT.discard_cycles * per)
    plain = breathing_transient(run.system, run.load, run.u0, np.zeros_like(run.u0), dt, n, None, **kwargs)
    # K_a = K_b at a_r = 0, but the switching logic (event location, sub-steps) still runs.
    g = run.model.switch_vector()
    split = breathing_transient(run.system, run.load, run.u0, np.zeros_like(run.u0), dt, n,
                                SwitchRule(g, 0.0, 0.0), **kwargs)
    assert split.switch_times_s.size > 0
    rms = np.sqrt(np.mean(plain.acceleration**2, axis=0))
    assert np.all(np.sqrt(np.mean((split.acceleration - plain.acceleration) ** 2, axis=0)) < 1e-4 * rms)
    steady = linear_steady_state(run.model.mass, run.model.stiffness, run.system.damping[0], run.load,
                                 rigid_body_modes(run.model), select=out)
    exact = steady.acceleration_amplitudes()  # (harmonic, channel)
    for c in range(out.size):
        lines = order_spectrum(plain.acceleration[:, c], SHORT.analysed_cycles, 40)[1:]
        big = lines > 1e-3 * lines.max()
        assert np.all(np.abs(lines[big] / exact[:40, c][big] - 1) < 5e-3)


def test_t7_2_no_crack_no_crack_index(files):
    r = simulate(files, 0.0)
    for c in ROTATING_CHANNELS:
        assert r.crack_index[c] < 1e-4
    assert r.steady


# physics.md T7.3 (prototype, 16 cycles): R_c by depth for torsion, axial, Y, Z.
PROTOTYPE_RC = {0.02: (1.0e-4, 1.5e-3, 1.1e-3, 4.8e-3), 0.04: (5.0e-4, 6.0e-3, 4.3e-3, 1.9e-2),
                0.1: (3.1e-3, 3.4e-2, 2.6e-2, 0.12), 0.2: (9.3e-3, 0.127, 0.090, 0.36),
                0.4: (3.2e-2, 0.387, 0.284, 1.07)}


def test_t7_3_crack_index_rises_with_depth(files):
    depths = sorted(PROTOTYPE_RC)
    rc = np.array([[simulate(files, d).crack_index[c] for c in ROTATING_CHANNELS] for d in depths])
    assert np.all(np.diff(rc, axis=0) > 0)
    # Small cracks: C̄ ∝ s̄², so the stiffness change and every R_c grow as depth² (theory).
    assert np.allclose(rc[1] / rc[0], 4.0, rtol=0.05)
    for d, row in zip(depths, rc):
        assert simulate(files, d).steady
        # Regression against the independent prototype, within 10% — except torsion at 0.02,
        # where the prototype's 1.0e-4 breaks the depth² law its own other entries follow
        # (5.0e-4 at 0.04 implies 1.25e-4); we get 1.29e-4 (see the issue note).
        ratio = row / np.array(PROTOTYPE_RC[d])
        if d == 0.02:
            ratio = ratio[1:]
        assert np.all(np.abs(ratio - 1) < 0.10), (d, row)


def test_default_element_crack_index_rises_with_depth_as_depth_squared(files):
    # The default (exact-traction) element: same theory — C̄ ∝ depth² to leading order — but the
    # torsion and shear kernels average a traction that falls with depth, so only ≈ 4× per doubling.
    default = CrackModelOptions()
    rc = np.array([[simulate(files, d, options=default).crack_index[c] for c in ROTATING_CHANNELS]
                   for d in (0.02, 0.04, 0.2)])
    assert np.all(np.diff(rc, axis=0) > 0)
    assert np.allclose(rc[1] / rc[0], 4.0, rtol=0.10)


def test_t7_3_in_band_lines_insensitive(files):
    base, cracked = simulate(files, 0.0), simulate(files, 0.4)
    for c, limit in zip(ROTATING_CHANNELS, (0.06, 0.03, 0.03, 0.20)):
        a0, a1 = base.half_orders[c][1:41], cracked.half_orders[c][1:41]
        assert np.max(np.abs(a1 - a0)) / a0.max() < limit


def test_t7_4_time_step_convergence(files):
    runs = {dt: simulate(files, 0.4, SolverSettings(cycles=8, discard_cycles=6, max_time_step_s=dt))
            for dt in (1e-5, 5e-6, 2.5e-6)}
    for c in ("torsion", "axial"):
        coarse, fine = runs[1e-5].half_orders[c][1:], runs[2.5e-6].half_orders[c][1:]
        big = fine > 1e-2 * fine.max()
        assert np.median(np.abs(coarse[big] / fine[big] - 1)) < 0.01
    for c in ("bending_y", "bending_z"):
        assert abs(runs[5e-6].crack_index[c] / runs[2.5e-6].crack_index[c] - 1) < 0.10
