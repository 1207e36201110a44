"""Engine excitation (physics.md §6.7, T6.1–T6.6)."""

import math
from pathlib import Path

import numpy as np
import pytest

from simulate.engine import (
    calibrate_combustion,
    closed_cycle_pressure,
    cylinder_volume,
    half_order_coefficients,
    half_order_series,
    load_engine,
    pin_forces,
    piston_acceleration,
    piston_position,
    piston_velocity_per_rad,
    rod_angle,
    wiebe_rate,
)
from simulate.errors import InputError

DATA = Path(__file__).resolve().parents[2] / "data" / "engines"
R = 0.0465


@pytest.fixture(scope="module")
def engine():
    return load_engine(DATA / "paper_engine.toml")


def test_t6_1_kinematics_against_finite_differences(engine):
    theta = np.linspace(0, 2 * np.pi, 37)
    omega, h, L = 157.08, 1e-4, engine.rod_length_m
    fd = (piston_position(theta + h, R, L) - 2 * piston_position(theta, R, L) + piston_position(theta - h, R, L)) / h**2
    acc = piston_acceleration(theta, R, L, omega)
    assert np.allclose(acc, omega**2 * fd, rtol=1e-6, atol=1e-6 * np.abs(acc).max())
    fd1 = (piston_position(theta + h, R, L) - piston_position(theta - h, R, L)) / (2 * h)
    assert np.allclose(piston_velocity_per_rad(theta, R, L), fd1, rtol=0, atol=1e-9)


def test_t6_1_kinematics_symbolic():
    sympy = pytest.importorskip("sympy")
    th, r, l, w = sympy.symbols("theta r L omega", positive=True)
    x = r * sympy.cos(th) + l * sympy.sqrt(1 - (r / l) ** 2 * sympy.sin(th) ** 2)
    second = sympy.lambdify((th, r, l, w), w**2 * sympy.diff(x, th, 2), "numpy")
    theta = np.linspace(0, 2 * np.pi, 25)
    assert np.allclose(piston_acceleration(theta, R, 0.15, 200.0), second(theta, R, 0.15, 200.0), rtol=1e-12, atol=1e-9)


def test_t6_1_torque_by_virtual_work(engine):
    f = pin_forces(engine, R, 1500.0)
    theta = np.radians(np.mod(f.psi_deg, 360.0))
    torque = R * f.tangential_n
    virtual = -f.piston_force_n * piston_velocity_per_rad(theta, R, engine.rod_length_m)
    assert np.allclose(torque, virtual, rtol=0, atol=1e-12 * np.abs(torque).max())


def test_t6_2_motored_cycle(engine):
    psi, p = closed_cycle_pressure(engine, R, 0.0, 0.0)
    assert p[np.argmin(np.abs(psi))] == pytest.approx(engine.ambient_pressure_pa * 9.5**1.32, rel=1e-3)
    assert np.allclose(p, p[::-1], rtol=1e-12)  # p(ψ) = p(−ψ)


def test_closed_cycle_agrees_with_rk4_of_the_first_law(engine):
    # Independent route: RK4 at 0.05° on dp/dψ = −γ p V'/V + (γ−1) Q x_b'/V (physics.md §6.2).
    heat, start = calibrate_combustion(engine, R)
    gamma = engine.polytropic_exponent
    def rate(psi_deg, p):
        v = cylinder_volume(math.radians(psi_deg), engine, R)
        dv = (cylinder_volume(math.radians(psi_deg) + 1e-6, engine, R) - cylinder_volume(math.radians(psi_deg) - 1e-6, engine, R)) / 2e-6
        return -gamma * p / v * dv + (gamma - 1) / v * heat * float(wiebe_rate(psi_deg, start, engine))
    step = 0.05
    p, psi = engine.ambient_pressure_pa, -180.0
    out = [p]
    h = math.radians(step)
    for _ in range(7200):
        k1 = rate(psi, p)
        k2 = rate(psi + step / 2, p + h / 2 * k1)
        k3 = rate(psi + step / 2, p + h / 2 * k2)
        k4 = rate(psi + step, p + h * k3)
        p += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        psi += step
        out.append(p)
    _, exact = closed_cycle_pressure(engine, R, heat, start)
    assert np.max(np.abs(np.array(out) - exact)) < 2e-3 * exact.max()


def _whole_grid_trapezoid(engine, heat, start, psi):
    # The first law's integral (physics.md §6.2) by the trapezoidal rule over every grid interval.
    gamma = engine.polytropic_exponent
    vol = cylinder_volume(np.radians(psi), engine, R)
    integrand = vol ** (gamma - 1.0) * wiebe_rate(psi, start, engine)
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(np.radians(psi)))])
    v0 = cylinder_volume(math.radians(psi[0]), engine, R)
    return (engine.ambient_pressure_pa * v0**gamma + (gamma - 1.0) * heat * cumulative) / vol**gamma


@pytest.mark.parametrize("start", [-20.36, -179.99, 150.0, 179.97, 200.0, -260.0])
def test_closed_cycle_burn_window_equals_whole_grid_sum(engine, start):
    # Integrating only over the burn window must be the whole-grid trapezoid sum: a burn inside
    # the cycle, one cut by either end of it, one past its end and one before its start; and on
    # an uneven grid whose burn lies between two grid points.
    heat = 1100.0
    _, p = closed_cycle_pressure(engine, R, heat, start)
    psi = np.linspace(-180.0, 180.0, 7201)
    assert np.allclose(p, _whole_grid_trapezoid(engine, heat, start, psi), rtol=1e-13, atol=0)
    coarse = np.sort(np.concatenate([[-180.0, 180.0], np.random.default_rng(1).uniform(-180, 180, 40)]))
    _, p = closed_cycle_pressure(engine, R, heat, start, coarse)
    assert np.allclose(p, _whole_grid_trapezoid(engine, heat, start, coarse), rtol=1e-13, atol=0)


def test_pin_forces_share_kinematics_without_aliasing(engine):
    # The rod kinematics are cached per speed: a second cylinder at the same speed must get the
    # same forces, and the shared arrays must be read-only so no caller can corrupt the cache.
    a = pin_forces(engine, R, 1500.0, samples=720)
    b = pin_forces(engine, R, 1500.0, 5e6, samples=720)
    assert not np.array_equal(a.radial_n, b.radial_n)
    assert np.array_equal(a.radial_n, pin_forces(engine, R, 1500.0, samples=720).radial_n)
    with pytest.raises(ValueError):
        a.psi_deg[0] = 0.0
    theta = np.radians(np.mod(a.psi_deg, 360.0))
    beta = rod_angle(theta, R, engine.rod_length_m)
    omega = 1500.0 * math.pi / 30.0
    f_p = (a.pressure_pa - engine.ambient_pressure_pa) * engine.piston_area_m2 + \
        engine.reciprocating_mass_kg * piston_acceleration(theta, R, engine.rod_length_m, omega)
    assert np.allclose(a.tangential_n, f_p * np.sin(theta + beta) / np.cos(beta), rtol=1e-14, atol=1e-9)


def test_t6_3_calibration_and_cycle_work(engine):
    heat, start = calibrate_combustion(engine, R)
    assert heat == pytest.approx(1136.9, rel=1e-3) and start == pytest.approx(-20.36, abs=0.02)  # prototype
    f = pin_forces(engine, R, 1500.0)
    # ∮ p dV over the cycle equals 4π × (mean gas torque) — the mean torque identity.
    theta = np.radians(np.mod(f.psi_deg, 360.0))
    beta = rod_angle(theta, R, engine.rod_length_m)
    gas_torque = (f.pressure_pa - engine.ambient_pressure_pa) * engine.piston_area_m2 * R * np.sin(theta + beta) / np.cos(beta)
    vol = cylinder_volume(np.radians(f.psi_deg), engine, R)
    dv = np.gradient(vol, np.radians(f.psi_deg))
    work = np.sum((f.pressure_pa - engine.ambient_pressure_pa) * dv) * np.radians(720.0 / f.psi_deg.size)
    assert work == pytest.approx(4 * math.pi * gas_torque.mean(), rel=2e-3)


def test_t6_3_peak_pressure_and_angle(engine):
    heat, start = calibrate_combustion(engine, R)
    psi = np.linspace(10, 18, 160001)
    _, p = closed_cycle_pressure(engine, R, heat, start, np.concatenate([np.linspace(-180, 10, 3801)[:-1], psi]))
    peak = p[3800:].max()
    angle = psi[np.argmax(p[3800:])]
    assert abs(peak - 6e6) < 1e3  # < 10⁻³ MPa
    assert abs(angle - 14.0) < 0.05


def test_t6_4_fourier_reconstruction_and_truncation(engine):
    f = pin_forces(engine, R, 1500.0)
    n = f.radial_n.size
    full = half_order_coefficients(f.radial_n, n // 2)
    phase = np.radians((f.psi_deg + 360.0) / 2.0)
    rebuilt = half_order_series(full[:-1], phase) + (full[-1] * np.exp(1j * (n // 2) * phase)).real
    assert np.allclose(rebuilt, f.radial_n, rtol=0, atol=1e-10 * np.abs(f.radial_n).max())
    # Truncated to 40 half-orders, a 10-cycle record has nothing above 500 Hz at 1500 rpm.
    c40 = half_order_coefficients(f.radial_n, 40)
    t = np.arange(10 * 4000) * (0.8 / 40000)
    signal = half_order_series(c40, 0.5 * 157.07963267948966 * t + np.pi)
    amp = np.abs(np.fft.rfft(signal)) / signal.size
    freqs = np.fft.rfftfreq(signal.size, t[1])
    assert amp[freqs > 500.5].max() < 1e-10 * amp.max()


def test_t6_5_four_cylinder_torque_has_only_orders_2_4_6(engine):
    f = pin_forces(engine, R, 1500.0)
    c = half_order_coefficients(R * f.tangential_n, 200)
    n = np.arange(201)
    total = sum(c * np.exp(0.5j * n * math.radians(360.0 - tdc)) for tdc in engine.firing_tdc_deg())
    assert np.all(np.abs(total[n % 4 != 0]) < 1e-10 * np.abs(total).max())
    assert np.all(np.abs(c[1:41]) > 1e-6 * np.abs(c).max())  # one cylinder has every half-order


def test_t6_6_mean_torque(engine):
    f = pin_forces(engine, R, 1500.0)
    theta = np.radians(np.mod(f.psi_deg, 360.0))
    beta = rod_angle(theta, R, engine.rod_length_m)
    gas = (f.pressure_pa - engine.ambient_pressure_pa) * engine.piston_area_m2 * R * np.sin(theta + beta) / np.cos(beta)
    assert (R * f.tangential_n).mean() == pytest.approx(gas.mean(), rel=1e-9)
    inertia = (R * f.tangential_n) - gas
    assert abs(inertia.mean()) < 1e-9 * np.abs(inertia).max()
    assert gas.mean() == pytest.approx(44.6, abs=0.05)  # prototype
    assert f.radial_n.max() == pytest.approx(26.8e3, rel=5e-3)


def test_engine_file_errors(tmp_path):
    text = (DATA / "paper_engine.toml").read_text()
    for old, new, words in [("bore_mm = 80.0", "bore_mm = -80.0", "cylinder.bore_mm"),
                            ("order = [1, 3, 4, 2]", "order = [1, 3, 3, 2]", "firing.order"),
                            ("wiebe_a = 5.0", "wiebe_aa = 5.0", "combustion.wiebe_aa"),
                            # beyond any burn law in use, where the peak calibration failed in two lines
                            ("wiebe_a = 5.0", "wiebe_a = 1e6", "combustion.wiebe_a = 1000000.0: must be ≤ 20"),
                            ("wiebe_m = 2.0", "wiebe_m = 1000", "combustion.wiebe_m = 1000: must be ≤ 10"),
                            ("burn_duration_deg = 50.0", "burn_duration_deg = 0.001", "combustion.burn_duration_deg")]:
        path = tmp_path / "engine.toml"
        path.write_text(text.replace(old, new))
        with pytest.raises(InputError) as exc:
            load_engine(path)
        assert words in str(exc.value)


def test_unreachable_peak_pressure_is_an_input_error(engine):
    with pytest.raises(InputError, match="motored peak"):
        calibrate_combustion(engine, R, 1.0e6)


def test_a_calibration_that_fails_is_one_line(engine):
    import dataclasses

    with pytest.raises(InputError, match="combustion calibration failed") as exc:  # fsolve's message had a newline
        calibrate_combustion(dataclasses.replace(engine, wiebe_a=0.1), R, 6.0e6)
    assert "\n" not in str(exc.value)


def test_a_rod_no_longer_than_the_crank_radius_is_an_input_error(engine):
    # λ = r/L ≥ 1: the rod cannot reach the pin near ±90° and every kinematic quantity is NaN
    # there (sqrt(1 − λ² sin² θ) of a negative number); refused before any load is made.
    import dataclasses

    theta = np.linspace(0.0, 2.0 * math.pi, 721)
    with np.errstate(invalid="ignore"):
        assert np.isnan(piston_position(theta, R, 0.9 * R)).any()  # what would otherwise reach the loads
    for length in (R, 0.9 * R):
        with pytest.raises(InputError, match=r"cylinder.rod_length_mm = .*must exceed the crankshaft's crank radius \(46.5 mm\)"):
            pin_forces(dataclasses.replace(engine, rod_length_m=length), R, 1500.0)
    assert np.all(np.isfinite(pin_forces(dataclasses.replace(engine, rod_length_m=1.01 * R), R, 1500.0).tangential_n))
