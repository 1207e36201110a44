"""Engine excitation: crank–slider, cylinder pressure, pin forces, half-order series (physics.md §6).

Angles: ψ is the cycle angle of one cylinder in [−360°, 360°) with firing TDC at 0; θ = ψ mod 360°
is its crank angle from TDC. Everything inside is SI and radians; the engine file is in mm, MPa,
degrees (``data/engines/*.toml``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.optimize import fsolve

from .errors import InputError
from .tomlread import Table, read_toml

CYCLE_SAMPLES = 7200  # N_ψ: samples of one 720° cycle for the Fourier series (§6.5)
CLOSED_CYCLE_STEP_DEG = 0.05  # quadrature step of the closed-cycle pressure (§6.2)


@dataclass(frozen=True)
class Engine:
    """Cylinder, combustion and mass data of an engine (SI, angles in degrees)."""

    name: str
    bore_m: float
    rod_length_m: float
    compression_ratio: float
    polytropic_exponent: float
    ambient_pressure_pa: float
    blowdown_decay_deg: float
    wiebe_a: float
    wiebe_m: float
    burn_duration_deg: float
    peak_pressure_pa: float
    peak_pressure_angle_deg: float
    reciprocating_mass_kg: float
    rotating_mass_kg: float
    firing_order: tuple[int, ...]
    torque_member: str
    torque_position: str
    torsion_axial_member: str
    torsion_axial_position: str
    bending_member: str
    bending_position: str

    @property
    def piston_area_m2(self) -> float:
        return math.pi * self.bore_m**2 / 4.0

    @property
    def n_cylinders(self) -> int:
        return len(self.firing_order)

    def firing_tdc_deg(self) -> np.ndarray:
        """Φ_j: crank angle of cylinder j's firing TDC, evenly spaced over 720° (§6.4)."""
        phi = np.zeros(self.n_cylinders)
        for k, cyl in enumerate(self.firing_order):
            phi[cyl - 1] = 720.0 * k / self.n_cylinders
        return phi


def load_engine(path: str | Path) -> Engine:
    """Read and validate an engine file (one-line InputError naming the field)."""
    where = str(path)
    top = Table(read_toml(path, "engine file"), "", where)
    name = top.text("name")
    cyl = top.table("cylinder")
    comb = top.table("combustion")
    mass = top.table("masses")
    firing = top.table("firing")
    load = top.table("load")
    out = top.table("outputs")
    order = firing.raw("order", kind="a list of cylinder numbers")
    if (not isinstance(order, list) or not order or any(isinstance(c, bool) or not isinstance(c, int) for c in order)
            or sorted(order) != list(range(1, len(order) + 1))):
        raise firing.fail("order", "must list each cylinder 1..n exactly once, e.g. [1, 3, 4, 2]")
    engine = Engine(
        name=name,
        bore_m=cyl.number("bore_mm", positive=True) * 1e-3,
        rod_length_m=cyl.number("rod_length_mm", positive=True) * 1e-3,
        compression_ratio=cyl.number("compression_ratio", minimum=1.5),
        polytropic_exponent=cyl.number("polytropic_exponent", minimum=1.01, maximum=1.67),
        ambient_pressure_pa=cyl.number("ambient_pressure_mpa", positive=True) * 1e6,
        blowdown_decay_deg=cyl.number("blowdown_decay_deg", positive=True),
        # Wiebe's a ≈ 5–7 (99.3–99.9% burnt), m ≈ 0.5–3 and 40–80° burns in practice; the bounds
        # are far wider and keep the calibration solvable (a = 1e6 or a 0.001° burn defeated fsolve).
        wiebe_a=comb.number("wiebe_a", minimum=0.1, maximum=20.0),
        wiebe_m=comb.number("wiebe_m", minimum=0.0, maximum=10.0),
        burn_duration_deg=comb.number("burn_duration_deg", minimum=5.0, maximum=180.0),
        peak_pressure_pa=comb.number("peak_pressure_mpa", positive=True) * 1e6,
        peak_pressure_angle_deg=comb.number("peak_pressure_angle_deg", minimum=0.0, maximum=60.0),
        reciprocating_mass_kg=mass.number("reciprocating_kg", minimum=0.0),
        rotating_mass_kg=mass.number("rotating_kg", minimum=0.0),
        firing_order=tuple(order),
        torque_member=load.text("torque_member"),
        torque_position=load.text("torque_position", "end"),
        torsion_axial_member=out.text("torsion_axial_member"),
        torsion_axial_position=out.text("torsion_axial_position", "start"),
        bending_member=out.text("bending_member"),
        bending_position=out.text("bending_position", "middle"),
    )
    for t in (cyl, comb, mass, firing, load, out, top):
        t.done()
    return engine


# ----------------------------------------------------------------------------- kinematics (§6.1)


def piston_position(theta, crank_radius_m: float, rod_length_m: float):
    """x_p = r cos θ + L sqrt(1 − λ² sin² θ), from the crank centre toward the head."""
    lam = crank_radius_m / rod_length_m
    return crank_radius_m * np.cos(theta) + rod_length_m * np.sqrt(1.0 - (lam * np.sin(theta)) ** 2)


def piston_velocity_per_rad(theta, crank_radius_m: float, rod_length_m: float):
    """dx_p/dθ = −r sin θ [1 + λ cos θ / sqrt(1 − λ² sin² θ)]."""
    lam = crank_radius_m / rod_length_m
    s, c = np.sin(theta), np.cos(theta)
    return -crank_radius_m * s * (1.0 + lam * c / np.sqrt(1.0 - (lam * s) ** 2))


def piston_acceleration(theta, crank_radius_m: float, rod_length_m: float, omega_rad_s: float):
    """ẍ_p = −rω²[cos θ + λ(cos 2θ + λ² sin⁴ θ)/(1 − λ² sin² θ)^{3/2}] at constant ω (§6.1)."""
    lam = crank_radius_m / rod_length_m
    s = np.sin(theta)
    return -crank_radius_m * omega_rad_s**2 * (
        np.cos(theta) + lam * (np.cos(2 * theta) + lam**2 * s**4) / (1.0 - (lam * s) ** 2) ** 1.5)


def rod_angle(theta, crank_radius_m: float, rod_length_m: float):
    """β = arcsin(λ sin θ)."""
    return np.arcsin(crank_radius_m / rod_length_m * np.sin(theta))


# ----------------------------------------------------------------------------- pressure (§6.2)


def cylinder_volume(psi_rad, engine: Engine, crank_radius_m: float):
    """V(ψ) = V_c + A_p [r(1 − cos ψ) + L(1 − sqrt(1 − λ² sin² ψ))], V_c = V_d/(ε − 1)."""
    r, length = crank_radius_m, engine.rod_length_m
    lam = r / length
    swept = 2.0 * r * engine.piston_area_m2
    clearance = swept / (engine.compression_ratio - 1.0)
    return clearance + engine.piston_area_m2 * (
        r * (1.0 - np.cos(psi_rad)) + length * (1.0 - np.sqrt(1.0 - (lam * np.sin(psi_rad)) ** 2)))


def wiebe_rate(psi_deg, start_deg: float, engine: Engine):
    """dx_b/dψ per radian: a(m+1)/Δψ z^m exp(−a z^{m+1}), z = (ψ − ψ_soc)/Δψ ∈ [0, 1]."""
    a, m = engine.wiebe_a, engine.wiebe_m
    duration = math.radians(engine.burn_duration_deg)
    z = (np.asarray(psi_deg, float) - start_deg) / engine.burn_duration_deg
    inside = (z >= 0.0) & (z <= 1.0)
    zc = np.clip(z, 0.0, 1.0)
    return np.where(inside, a * (m + 1.0) / duration * zc**m * np.exp(-a * zc ** (m + 1.0)), 0.0)


def _closed_cycle_grid() -> np.ndarray:
    n = int(round(360.0 / CLOSED_CYCLE_STEP_DEG))
    return np.linspace(-180.0, 180.0, n + 1)


def closed_cycle_pressure(engine: Engine, crank_radius_m: float, heat_j: float, start_deg: float,
                          psi_deg: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """p(ψ) on [−180°, 180°] from the single-zone first law with a Wiebe heat release (§6.2).

    dp/dψ = −γ (p/V) dV/dψ + (γ−1)/V · Q dx_b/dψ is linear in p; with the integrating factor V^γ,
    p V^γ = p0 V(−180°)^γ + (γ−1) Q ∫ V^{γ−1} dx_b/dψ dψ, evaluated by the trapezoidal rule on a
    0.05° grid (the Wiebe rate is smooth except at the end of burn, where it drops to 0).
    Returns (ψ in degrees, p in Pa).
    """
    if psi_deg is None:  # the standard grid: its volume terms are computed once per engine
        psi, v_gamma_1, v_gamma, steps = _standard_grid_volumes(engine, crank_radius_m)
    else:
        psi = np.asarray(psi_deg, float)
        v_gamma_1, v_gamma, steps = _grid_volumes(engine, crank_radius_m, psi)
    gamma, p0 = engine.polytropic_exponent, engine.ambient_pressure_pa
    # The heat release is zero outside the burn [ψ_soc, ψ_soc + Δψ]: integrate over the grid
    # intervals that touch it (one sample of margin each side), the running sum is 0 before and
    # constant after — the same sums as over the whole grid, at a fraction of the cost.
    lo = max(int(np.searchsorted(psi, start_deg)) - 1, 0)
    hi = min(int(np.searchsorted(psi, start_deg + engine.burn_duration_deg, side="right")), psi.size - 1)
    cumulative = np.zeros(psi.size)
    if hi > lo:
        integrand = v_gamma_1[lo: hi + 1] * wiebe_rate(psi[lo: hi + 1], start_deg, engine)
        cumulative[lo + 1: hi + 1] = np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * steps[lo:hi])
        cumulative[hi + 1:] = cumulative[hi]
    v0 = cylinder_volume(math.radians(psi[0]), engine, crank_radius_m)
    p = (p0 * v0**gamma + (gamma - 1.0) * heat_j * cumulative) / v_gamma
    return psi, p


def _grid_volumes(engine: Engine, crank_radius_m: float, psi: np.ndarray):
    """V^{γ−1}, V^γ and the steps (rad) on a ψ grid (degrees)."""
    vol = cylinder_volume(np.radians(psi), engine, crank_radius_m)
    gamma = engine.polytropic_exponent
    return vol ** (gamma - 1.0), vol**gamma, np.diff(np.radians(psi))


@lru_cache(maxsize=16)
def _standard_grid_volumes(engine: Engine, crank_radius_m: float):
    psi = _closed_cycle_grid()
    return (psi, *_grid_volumes(engine, crank_radius_m, psi))


def _peak(psi: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Peak value and angle, refined by a parabola through the three largest samples."""
    k = int(np.argmax(p))
    k = min(max(k, 1), p.size - 2)
    y0, y1, y2 = p[k - 1], p[k], p[k + 1]
    denom = y0 - 2 * y1 + y2
    shift = 0.0 if denom == 0 else 0.5 * (y0 - y2) / denom
    step = psi[k + 1] - psi[k]
    return y1 - 0.25 * (y0 - y2) * shift, psi[k] + shift * step


@lru_cache(maxsize=256)
def calibrate_combustion(engine: Engine, crank_radius_m: float, peak_pressure_pa: float | None = None,
                         peak_angle_deg: float | None = None) -> tuple[float, float]:
    """(Q_in [J], ψ_soc [deg]) giving p_max at ψ_pmax (2-D fsolve, parabolic peak; §6.2).

    ``peak_pressure_pa`` and ``peak_angle_deg`` override the engine file's (one cylinder's scatter).
    """
    target_p = engine.peak_pressure_pa if peak_pressure_pa is None else peak_pressure_pa
    target_psi = engine.peak_pressure_angle_deg if peak_angle_deg is None else peak_angle_deg
    psi = _closed_cycle_grid()
    motored = closed_cycle_pressure(engine, crank_radius_m, 0.0, 0.0)[1]
    if target_p <= motored.max():
        raise InputError(f"peak pressure {target_p / 1e6:g} MPa: must exceed the motored peak "
                         f"{motored.max() / 1e6:.3g} MPa")

    def residual(x):
        heat, start = x[0] * 1e3, x[1]
        p_max, psi_max = _peak(psi, closed_cycle_pressure(engine, crank_radius_m, heat, start)[1])
        return [(p_max - target_p) / 1e6, psi_max - target_psi]

    # Start where p_max is right for the guessed start of combustion: p_max − p_motored is
    # nearly proportional to Q_in, so one trial burn of 1 kJ scales the heat (robust at low loads).
    start0 = target_psi - 0.65 * engine.burn_duration_deg
    trial = _peak(psi, closed_cycle_pressure(engine, crank_radius_m, 1e3, start0)[1])[0]
    guess = [(target_p - motored.max()) / (trial - motored.max()), start0]
    solution, info, ok, msg = fsolve(residual, guess, full_output=True, xtol=1e-12)
    if ok != 1:  # the parabolic peak makes the residual only piecewise smooth: retry, coarser steps
        solution, info, ok, msg = fsolve(residual, solution, full_output=True, xtol=1e-12, epsfcn=1e-8)
    # The peak tolerance of physics.md T6.3 (1e-3 MPa, 0.05°) with margin, whatever fsolve's flag.
    if max(abs(np.asarray(residual(solution)))) > 1e-6:
        raise InputError(f"combustion calibration failed for peak {target_p / 1e6:g} MPa at "
                         f"{target_psi:g}°: {' '.join(msg.split())} (check the [combustion] table)")
    return float(solution[0] * 1e3), float(solution[1])


def cycle_pressure(engine: Engine, crank_radius_m: float, psi_deg: np.ndarray,
                   peak_pressure_pa: float | None = None, peak_angle_deg: float | None = None,
                   motored: bool = False) -> np.ndarray:
    """p(ψ) over the whole cycle: intake p0, closed cycle, exponential blowdown (§6.2).

    ``motored``: no heat release (a misfiring cylinder), Q_in = 0.
    """
    heat, start = (0.0, 0.0) if motored else calibrate_combustion(engine, crank_radius_m, peak_pressure_pa,
                                                                  peak_angle_deg)
    grid, closed = closed_cycle_pressure(engine, crank_radius_m, heat, start)
    psi = np.asarray(psi_deg, float)
    p0 = engine.ambient_pressure_pa
    p = np.full(psi.shape, p0)
    inside = (psi >= -180.0) & (psi <= 180.0)
    p[inside] = np.interp(psi[inside], grid, closed)
    after = psi > 180.0
    p[after] = p0 + (closed[-1] - p0) * np.exp(-(psi[after] - 180.0) / engine.blowdown_decay_deg)
    return p


# ----------------------------------------------------------------------------- pin forces (§6.3)


@dataclass(frozen=True, eq=False)
class PinForces:
    """Radial and tangential force of one cylinder on its pin over one cycle (N)."""

    psi_deg: np.ndarray  # −360 … 360 − Δ, N_ψ samples
    pressure_pa: np.ndarray
    piston_force_n: np.ndarray  # F_p, + toward the crank
    radial_n: np.ndarray  # F_r, + toward the crank axis
    tangential_n: np.ndarray  # F_t, + along the pin velocity


def pin_forces(engine: Engine, crank_radius_m: float, speed_rpm: float,
               peak_pressure_pa: float | None = None, samples: int = CYCLE_SAMPLES,
               peak_angle_deg: float | None = None, motored: bool = False) -> PinForces:
    """F_p, F_r, F_t of one cylinder sampled over 720° (physics.md §6.3); the combustion
    overrides as in :func:`cycle_pressure`."""
    if not engine.rod_length_m > crank_radius_m:  # λ = r/L < 1, or the rod cannot reach the pin (§6.1)
        raise InputError(f"engine {engine.name!r}: cylinder.rod_length_mm = {engine.rod_length_m * 1e3:g}: must exceed "
                         f"the crankshaft's crank radius ({crank_radius_m * 1e3:g} mm)")
    omega = speed_rpm * 2.0 * math.pi / 60.0
    psi, inertia, cos_sum, sin_sum, cos_beta = _cycle_kinematics(
        crank_radius_m, engine.rod_length_m, engine.reciprocating_mass_kg, omega, samples)
    p = cycle_pressure(engine, crank_radius_m, psi, peak_pressure_pa, peak_angle_deg, motored)
    f_p = (p - engine.ambient_pressure_pa) * engine.piston_area_m2 + inertia
    return PinForces(psi, p, f_p, f_p * cos_sum / cos_beta, f_p * sin_sum / cos_beta)


@lru_cache(maxsize=8)
def _cycle_kinematics(crank_radius_m: float, rod_length_m: float, reciprocating_mass_kg: float,
                      omega_rad_s: float, samples: int):
    """ψ grid, inertia force m_rec ẍ_p, cos(θ+β), sin(θ+β) and cos β of the rod (§6.3): the same
    for every cylinder at one speed, so an engine's cylinders share one evaluation."""
    psi = -360.0 + 720.0 * np.arange(samples) / samples
    theta = np.radians(np.mod(psi, 360.0))
    inertia = reciprocating_mass_kg * piston_acceleration(theta, crank_radius_m, rod_length_m, omega_rad_s)
    beta = rod_angle(theta, crank_radius_m, rod_length_m)
    out = (psi, inertia, np.cos(theta + beta), np.sin(theta + beta), np.cos(beta))
    for a in out:
        a.flags.writeable = False  # shared between calls through the cache
    return out


def half_order_coefficients(samples: np.ndarray, harmonics: int) -> np.ndarray:
    """c_n = (1/N) Σ f_k e^{−inφ_k}, n = 0..harmonics, φ = (ψ + 360°)/2 (i.e. rfft/N, §6.5)."""
    coeffs = np.fft.rfft(samples) / samples.size
    if harmonics > coeffs.size - 1:
        raise ValueError(f"{harmonics} harmonics exceed the {coeffs.size - 1} the sampling resolves")
    return coeffs[: harmonics + 1]


def half_order_series(coeffs: np.ndarray, phase_rad) -> np.ndarray:
    """f(φ) ≈ c_0 + 2 Re Σ_{n≥1} c_n e^{inφ}."""
    n = np.arange(coeffs.size)
    terms = coeffs[None, :] * np.exp(1j * np.outer(np.atleast_1d(phase_rad), n))
    terms[:, 1:] *= 2.0
    return terms.sum(axis=1).real
