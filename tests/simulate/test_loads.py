"""The assembled load vector of the paper engine on the paper crankshaft (physics.md §6.4–6.6)."""

import math
from pathlib import Path

import numpy as np
import pytest

from simulate.assembly import UY, UZ, assemble, rigid_rotation_x, rigid_translation
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine, pin_forces
from simulate.errors import InputError
from simulate.loads import Cylinder, OperatingPoint, check_firing, engine_load, load_directions
from simulate.mesh import build_mesh

ROOT = Path(__file__).resolve().parents[2] / "data"


@pytest.fixture(scope="module")
def setup():
    crank = load_crankshaft(ROOT / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(ROOT / "engines" / "paper_engine.toml")
    model = assemble(build_mesh(crank), "bearings")
    return model, engine


def test_mean_torque_is_balanced_by_the_load_torque(setup):
    model, engine = setup
    load = engine_load(engine, model, OperatingPoint(1500.0))
    spin = rigid_rotation_x(model)
    assert abs(spin @ load.static) < 1e-9 * np.abs(load.static).max()
    # The net axial force is zero at every instant.
    ax = rigid_translation(model, 0)
    for t in (0.0, 0.013, 0.05):
        assert abs(ax @ load(t)) < 1e-6


def test_load_series_matches_the_cylinder_forces(setup):
    model, engine = setup
    point = OperatingPoint(1500.0, harmonics=None, band_half_orders=1200)
    load = engine_load(engine, model, point)
    forces = pin_forces(engine, 0.0465, 1500.0)
    d = model.dofs
    # Pin 1 (cylinder 1 fires at t = 0, pin at +Y): nodes 11–13 carry −F_r along Y, F_t along Z.
    for t in (0.0005, 0.011, 0.037, 0.061):
        psi = (math.degrees(point.omega_rad_s * t) + 360.0) % 720.0 - 360.0
        varying = load(t) - load.static
        fy = sum(varying[d.index(n, UY)] for n in (11, 12, 13))
        fz = sum(varying[d.index(n, UZ)] for n in (11, 12, 13))
        fr = np.interp(psi, forces.psi_deg, forces.radial_n) - forces.radial_n.mean()
        ft = np.interp(psi, forces.psi_deg, forces.tangential_n) - forces.tangential_n.mean()
        scale = np.abs(forces.radial_n).max()
        assert abs(fy + fr) < 5e-3 * scale
        assert abs(fz - ft) < 5e-3 * scale


def test_truncated_load_has_nothing_above_the_excitation_band(setup):
    model, engine = setup
    point = OperatingPoint(1500.0, harmonics=40)
    load = engine_load(engine, model, point)
    n = 4000
    t = np.arange(10 * n) * (point.cycle_s / n)
    series = np.array([load(x)[load.dofs[0]] for x in t])
    amp = np.abs(np.fft.rfft(series - series.mean())) / t.size
    f = np.fft.rfftfreq(t.size, t[1] - t[0])
    assert amp[f > 500.5].max() < 1e-10 * amp.max()


def test_inconsistent_firing_order_is_rejected(setup):
    model, engine = setup
    import dataclasses
    bad = dataclasses.replace(engine, firing_order=(1, 2, 3, 4))
    with pytest.raises(InputError, match="firing.order"):
        check_firing(bad, model)


def test_operating_point_rejects_bad_speed():
    for rpm in (0.0, -1500.0, float("nan")):
        with pytest.raises(InputError, match="speed_rpm"):
            OperatingPoint(rpm)


def test_cycle_grid_divides_the_cycle_and_refuses_a_grid_no_run_holds():
    from simulate.loads import MAX_STEPS_PER_CYCLE, cycle_grid

    for rpm, step in ((600.0, 5e-6), (1500.0, 1e-5), (2931.8, 1e-5), (3000.0, 5e-6)):
        cycle = OperatingPoint(rpm).cycle_s
        dt, n = cycle_grid(cycle, step)
        assert dt <= step and n * dt == pytest.approx(cycle, rel=1e-15) and (n - 1) * step < cycle
    lowest = 120.0 / (MAX_STEPS_PER_CYCLE * 1e-5)  # 3 rpm on the fast solver's 10 µs grid
    assert cycle_grid(OperatingPoint(lowest).cycle_s, 1e-5)[1] == MAX_STEPS_PER_CYCLE
    with pytest.raises(InputError, match=r"^speed_rpm = 2\.9: .* the lowest speed at this step is 3 rpm$"):
        cycle_grid(OperatingPoint(2.9).cycle_s, 1e-5)


def test_per_cylinder_combustion(setup):
    """Cylinder scatter and misfire (issue 6): identical settings reproduce the paper's load, and
    the total torque of four identical cylinders holds only harmonics n ≡ 0 (mod 4) (T6.5) —
    which a misfiring cylinder breaks; a misfire is the motored cycle (Q_in = 0)."""
    from simulate.engine import cycle_pressure, closed_cycle_pressure
    from simulate.loads import Cylinder

    model, engine = setup
    base = engine_load(engine, model, OperatingPoint(1500.0, harmonics=80))
    same = engine_load(engine, model, OperatingPoint(1500.0, harmonics=80, cylinders=(Cylinder(),) * 4))
    assert np.array_equal(base.coefficients, same.coefficients) and np.array_equal(base.static, same.static)
    spin = rigid_rotation_x(model)

    def torque_harmonics(load):
        return np.abs(np.array([spin @ load.harmonic(n) for n in range(1, 81)]))

    t_base = torque_harmonics(base)
    n = np.arange(1, 81)
    assert np.max(t_base[n % 4 != 0]) < 1e-9 * np.max(t_base)
    misfire = engine_load(engine, model, OperatingPoint(
        1500.0, harmonics=80, cylinders=(Cylinder(misfire=True), Cylinder(), Cylinder(), Cylinder())))
    t_mis = torque_harmonics(misfire)
    assert np.max(t_mis[n % 4 != 0]) > 0.05 * np.max(t_mis)
    assert abs(spin @ misfire.static) < 1e-9 * np.abs(misfire.static).max()  # load torque rebalanced
    psi = np.linspace(-180.0, 180.0, 721)
    motored = cycle_pressure(engine, 0.0465, psi, motored=True)
    assert np.allclose(motored, closed_cycle_pressure(engine, 0.0465, 0.0, 0.0, psi)[1])
    assert motored.max() == pytest.approx(engine.ambient_pressure_pa * engine.compression_ratio
                                          ** engine.polytropic_exponent, rel=1e-3)  # T6.2
    with pytest.raises(InputError, match="cylinder settings"):
        engine_load(engine, model, OperatingPoint(1500.0, cylinders=(Cylinder(),) * 3))


def test_peak_pressure_angle_override_is_calibrated(setup):
    from simulate.engine import _peak, cycle_pressure

    _, engine = setup
    psi = np.linspace(-180.0, 180.0, 7201)
    for peak, angle in ((4.2e6, 12.0), (7.0e6, 16.5), (2.4e6, 14.0)):
        p = cycle_pressure(engine, 0.0465, psi, peak, angle)
        p_max, at = _peak(psi, p)
        assert abs(p_max - peak) < 1e3 and abs(at - angle) < 0.05  # T6.3's tolerances


def test_every_operating_point_loads_within_the_engine_load_directions(setup):
    # The fast solver corrects its basis once per crankshaft for load_directions and then serves
    # any operating point: so F_static and every F̂_n of any speed, pressure, cylinder scatter,
    # misfire or harmonic count must lie in that span (the pins' fixed nodal shares, the
    # centrifugal load ∝ ω², the load torque at one dof).
    model, engine = setup
    dirs = load_directions(engine, model)
    assert dirs.shape[1] == 2 * 4 + 2 and np.linalg.matrix_rank(dirs) == dirs.shape[1]
    scatter = (Cylinder(5.2e6, 11.0), Cylinder(misfire=True), Cylinder(), Cylinder(4.1e6, 16.0))
    for point in (OperatingPoint(600.0), OperatingPoint(1500.0, peak_pressure_pa=4e6, harmonics=None),
                  OperatingPoint(2950.0, harmonics=None, cylinders=scatter), OperatingPoint(2200.0, harmonics=7)):
        load = engine_load(engine, model, point)
        full = np.zeros((model.n_dof, load.n_harmonics), complex)
        full[load.dofs] = load.coefficients
        for vectors in (load.static[:, None], full.real, full.imag):
            coef = np.linalg.lstsq(dirs, vectors, rcond=None)[0]
            assert np.abs(dirs @ coef - vectors).max() <= 1e-12 * np.abs(vectors).max()
    # Each kind of column is needed: without the centrifugal or the torque column the static load
    # at speed is not in the span.
    load = engine_load(engine, model, OperatingPoint(2500.0))
    for drop in (-2, -1):
        rest = np.delete(dirs, drop, axis=1)
        coef = np.linalg.lstsq(rest, load.static, rcond=None)[0]
        assert np.abs(rest @ coef - load.static).max() > 1e-3 * np.abs(load.static).max()
