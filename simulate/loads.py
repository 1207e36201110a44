"""The engine's load vector on the crankshaft model, in the rotating frame (physics.md §6.4–6.6).

F(t) = F_static + Re Σ_{n=1}^{N} F̂_n e^{i n ω t / 2}: gas and inertia forces of each cylinder as
half-order series on its pin, plus the constant centrifugal load and the load torque (the n = 0
terms). The series is evaluated exactly at any t, sub-step times included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .assembly import RX, UY, UZ, Model
from .crankshaft import Throw
from .engine import Engine, half_order_coefficients, pin_forces
from .errors import InputError

PAPER_HARMONICS = 40


@dataclass(frozen=True)
class Cylinder:
    """One cylinder's combustion where it differs from its neighbours' (scatter, a weak cylinder,
    a misfire): its own peak pressure and peak angle (None: the operating point's / engine's), or
    no combustion at all (``misfire``: the motored cycle)."""

    peak_pressure_pa: float | None = None
    peak_angle_deg: float | None = None
    misfire: bool = False


@dataclass(frozen=True)
class OperatingPoint:
    """Speed, load and excitation bandwidth of one simulation.

    ``harmonics`` is the number of half-orders kept in the load series (the paper keeps 40);
    ``None`` keeps every harmonic up to ``band_half_orders`` (the analysis band).
    ``cylinders`` (one :class:`Cylinder` per cylinder, in cylinder order) gives each cylinder its
    own combustion; ``None``: identical cylinders (the paper's setting).
    """

    speed_rpm: float
    peak_pressure_pa: float | None = None
    harmonics: int | None = PAPER_HARMONICS
    band_half_orders: int = 240
    cylinders: tuple[Cylinder, ...] | None = None

    def __post_init__(self):
        if not (isinstance(self.speed_rpm, (int, float)) and math.isfinite(self.speed_rpm)
                and self.speed_rpm > 0):
            raise InputError(f"speed_rpm = {self.speed_rpm}: must be a finite number > 0")
        if self.harmonics is not None and self.harmonics < 1:
            raise InputError(f"harmonics = {self.harmonics}: must be ≥ 1 or 'all'")

    @property
    def omega_rad_s(self) -> float:
        return self.speed_rpm * 2.0 * math.pi / 60.0

    @property
    def cycle_s(self) -> float:
        """One four-stroke cycle, 720° of crank angle."""
        return 120.0 / self.speed_rpm

    @property
    def n_harmonics(self) -> int:
        return self.band_half_orders if self.harmonics is None else self.harmonics


# Steps of one engine cycle's grid beyond which a run does not fit a laptop's memory: the fast
# solver keeps its particular solution and outputs on the grid, the reference records its analysed
# cycles. 4 million steps is an engine cycle at 3 rpm on the fast solver's 10 µs grid, 6 rpm at the
# reference's 5 µs: far below any running engine (cranking is ~200 rpm).
MAX_STEPS_PER_CYCLE = 4_000_000


def cycle_grid(cycle_s: float, max_step_s: float) -> tuple[float, int]:
    """The largest step ≤ ``max_step_s`` (s) that divides one engine cycle of ``cycle_s`` (s)
    exactly (no spectral leakage), and the steps per cycle; a one-line InputError naming the speed
    where the grid would exceed MAX_STEPS_PER_CYCLE (before anything is allocated)."""
    steps = math.ceil(cycle_s / max_step_s - 1e-9)
    if steps > MAX_STEPS_PER_CYCLE:
        raise InputError(f"speed_rpm = {120.0 / cycle_s:g}: one engine cycle ({cycle_s:g} s) is {steps:,} steps of "
                         f"{max_step_s:g} s, more than the {MAX_STEPS_PER_CYCLE:,} a run holds in memory; the lowest "
                         f"speed at this step is {120.0 / (MAX_STEPS_PER_CYCLE * max_step_s):.3g} rpm")
    return cycle_s / steps, steps


@dataclass(frozen=True, eq=False)
class HarmonicLoad:
    """F(t) = static + Re(coefficients · e^{i n ω t/2}) on ``dofs`` (n = 1..N)."""

    omega_rad_s: float
    static: np.ndarray  # (n_dof,)
    dofs: np.ndarray  # (n_loaded,)
    coefficients: np.ndarray  # (n_loaded, N) complex, harmonic n = column + 1

    @property
    def n_harmonics(self) -> int:
        return self.coefficients.shape[1]

    def __call__(self, t: float) -> np.ndarray:
        f = self.static.copy()
        n = np.arange(1, self.n_harmonics + 1)
        f[self.dofs] += (self.coefficients @ np.exp(0.5j * self.omega_rad_s * t * n)).real
        return f

    def harmonic(self, n: int) -> np.ndarray:
        """Complex amplitude F̂_n (n ≥ 1) as a full vector."""
        f = np.zeros(self.static.size, complex)
        f[self.dofs] = self.coefficients[:, n - 1]
        return f


def throws(model: Model) -> list[Throw]:
    return [m for m in model.mesh.crankshaft.members if isinstance(m, Throw)]


def check_firing(engine: Engine, model: Model) -> None:
    """Cylinder j sits on throw j; its firing TDC must find pin j pointing at the head (§6.4)."""
    shaft_throws = throws(model)
    if len(shaft_throws) != engine.n_cylinders:
        raise InputError(f"engine {engine.name!r}: firing.order has {engine.n_cylinders} cylinders "
                         f"but the crankshaft has {len(shaft_throws)} throws")
    for j, (throw, tdc) in enumerate(zip(shaft_throws, engine.firing_tdc_deg()), start=1):
        # Pin j is at fixed angle φ_j + ωt; TDC when that is 0 (mod 360°).
        if abs(math.remainder(tdc + throw.angle_deg, 360.0)) > 1e-6:
            raise InputError(f"engine {engine.name!r}: firing.order puts cylinder {j}'s TDC at "
                             f"{tdc:g}° but its pin ({throw.label}) is at {throw.angle_deg:g}°")


def _pin_node_shares(model: Model, throw: Throw) -> list[tuple[int, float]]:
    """(node, share) of a uniform load on the throw's pin: consistent nodal shares (§6.6)."""
    pins = [e for e in model.mesh.elements if e.member == throw.label and e.role == "pin"]
    return [(node, share / len(pins)) for element in pins
            for node, share in zip(element.nodes, (1 / 6, 2 / 3, 1 / 6))]


def centrifugal_load_per_omega2(engine: Engine, model: Model) -> np.ndarray:
    """The constant centrifugal load divided by ω² (N s² = kg m per dof): the body's,
    F_c = ω² M_body p_⊥ (exact for straight elements, §6.6), and the rotating share of each rod's
    mass, half at each pin end."""
    mesh, dofs = model.mesh, model.dofs
    f = np.zeros(model.n_dof)
    for throw in throws(model):
        phi = math.radians(throw.angle_deg)
        e_r = (math.cos(phi), math.sin(phi))  # (Y, Z) of the pin direction
        for pos in ("pin_start", "pin_end"):
            node = mesh.node(throw.label, pos)
            for k, comp in enumerate((UY, UZ)):
                f[dofs.index(node, comp)] += 0.5 * engine.rotating_mass_kg * throw.crank_radius_m * e_r[k]
    p_perp = np.zeros(model.n_dof)
    xyz = mesh.coordinates_m[dofs.nodes - 1]
    base = 6 * np.arange(dofs.nodes.size)
    p_perp[base + UY], p_perp[base + UZ] = xyz[:, 1], xyz[:, 2]
    return f + (model.mass - model.pin_lump_mass) @ p_perp


def _torque_dof(engine: Engine, model: Model) -> int:
    """The dof (θ_X at the flywheel) where the load torque acts (D16)."""
    try:
        node = model.mesh.node(engine.torque_member, engine.torque_position)
    except KeyError:
        raise InputError(f"engine {engine.name!r}: load.torque_member = {engine.torque_member!r} "
                         f"at {engine.torque_position!r}: no such member position") from None
    return model.dofs.index(node, RX)


def load_directions(engine: Engine, model: Model) -> np.ndarray:
    """Columns spanning the engine load of *every* operating point (n_dof, 2·throws + 2).

    Each pin carries its cylinder's force with fixed nodal shares, in Y and Z (two columns a
    throw); the constant part adds the centrifugal load (one fixed vector times ω²) and the load
    torque (one dof). Whatever the speed, pressure, cylinder scatter or harmonics, F_static and
    every F̂_n lie in this span: a reduced basis corrected for it serves every operating point
    of the engine (simulate/fast.py)."""
    check_firing(engine, model)
    cols = []
    for throw in throws(model):
        for comp in (UY, UZ):
            col = np.zeros(model.n_dof)
            for node, w in _pin_node_shares(model, throw):
                col[model.dofs.index(node, comp)] += w
            cols.append(col)
    torque = np.zeros(model.n_dof)
    torque[_torque_dof(engine, model)] = 1.0
    return np.column_stack(cols + [centrifugal_load_per_omega2(engine, model), torque])


def engine_load(engine: Engine, model: Model, point: OperatingPoint) -> HarmonicLoad:
    """Assemble the rotating-frame load of every cylinder, centrifugal load and load torque."""
    check_firing(engine, model)
    dofs = model.dofs
    omega = point.omega_rad_s
    shaft_throws = throws(model)
    radius = shaft_throws[0].crank_radius_m
    n_h = point.n_harmonics
    if point.cylinders is not None and len(point.cylinders) != engine.n_cylinders:
        raise InputError(f"operating point: {len(point.cylinders)} cylinder settings for an engine "
                         f"with {engine.n_cylinders} cylinders")

    def coefficients(cyl: Cylinder):  # (c_r, c_t) of one cylinder's pin forces (§6.5)
        peak = point.peak_pressure_pa if cyl.peak_pressure_pa is None else cyl.peak_pressure_pa
        forces = pin_forces(engine, radius, point.speed_rpm, peak, peak_angle_deg=cyl.peak_angle_deg,
                            motored=cyl.misfire)
        return half_order_coefficients(forces.radial_n, n_h), half_order_coefficients(forces.tangential_n, n_h)

    if point.cylinders is None:  # identical cylinders: one pressure cycle serves all
        per_cylinder = [coefficients(Cylinder())] * engine.n_cylinders
    else:
        per_cylinder = [coefficients(c) for c in point.cylinders]
    n = np.arange(1, n_h + 1)

    static = np.zeros(model.n_dof)
    rows: dict[int, np.ndarray] = {}

    def add(dof: int, dc: float, harmonics: np.ndarray) -> None:
        static[dof] += dc
        rows[dof] = rows.get(dof, 0.0) + harmonics

    for throw, tdc, (c_r, c_t) in zip(shaft_throws, engine.firing_tdc_deg(), per_cylinder):
        phi = math.radians(throw.angle_deg)
        e_r = np.array([math.cos(phi), math.sin(phi)])  # (Y, Z) of the pin direction
        e_t = np.array([-math.sin(phi), math.cos(phi)])  # X × e_r
        # Cylinder phase φ_j = (ωt − Φ_j + 360°)/2: harmonic n carries e^{in(360° − Φ_j)/2} (§6.5).
        phase = np.exp(0.5j * n * math.radians(360.0 - tdc))
        radial_h, tangential_h = 2.0 * c_r[1:] * phase, 2.0 * c_t[1:] * phase
        for node, w in _pin_node_shares(model, throw):
            for k, comp in enumerate((UY, UZ)):
                # F_j = −F_r e_r + F_t e_t
                add(dofs.index(node, comp), w * (-c_r[0].real * e_r[k] + c_t[0].real * e_t[k]),
                    w * (-radial_h * e_r[k] + tangential_h * e_t[k]))

    # Centrifugal load of the body and of the rods' rotating mass (§6.6).
    static += omega**2 * centrifugal_load_per_omega2(engine, model)
    # Load torque at the flywheel balancing the mean gas torque, so θ_X does not drift (D16).
    static[_torque_dof(engine, model)] -= radius * sum(c_t[0].real for _, c_t in per_cylinder)

    load_dofs = np.array(sorted(rows), dtype=int)
    coefficients = np.array([rows[d] for d in load_dofs])
    return HarmonicLoad(omega, static, load_dofs, coefficients)
