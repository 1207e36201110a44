"""One breathing-crack simulation of a running engine, end to end (physics.md §4.5, §5, §7).

crankshaft + engine + operating point (+ crack) → assembled states K_a, K_b and D_a, D_b →
HHT-α transient from the closed-state static solution → channel signals over the last cycles →
half-order spectra and crack index. This module only wires the layers together.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Callable

import numpy as np

from .assembly import RX, UX, UY, UZ, Crack, Model, assemble, rigid_body_modes
from .crankshaft import Crankshaft
from .damping import DampingSpec, damping_matrix, rayleigh_coefficients, rayleigh_for_model
from .engine import Engine
from .errors import InputError
from .harmonic import linear_steady_state
from .loads import HarmonicLoad, OperatingPoint, cycle_grid, engine_load
from .mesh import build_mesh
from .spectra import (CHANNELS, PAPER_IN_BAND, crack_index, fixed_frame_bending, order_spectrum,
                      steady_state_error)
from .transient import BreathingSystem, HHTScheme, SwitchRule, breathing_transient, static_initial_state

STEADY_STATE_TOLERANCE = 1e-3


@dataclass(frozen=True)
class SolverSettings:
    """Time integration and record length (defaults D18, D24)."""

    max_time_step_s: float = 5e-6
    cycles: int = 16
    discard_cycles: int = 6
    hht_alpha: float = -0.3
    event_location: bool = True
    hysteresis_relative: float = 1e-6  # ε_g / max|g| of the closed-state steady state (§5.4)
    damping: DampingSpec = DampingSpec()

    def __post_init__(self):
        if not (self.max_time_step_s > 0 and math.isfinite(self.max_time_step_s)):
            raise InputError(f"time step = {self.max_time_step_s}: must be > 0")
        if self.cycles < 3:
            raise InputError(f"cycles = {self.cycles}: must be ≥ 3 (steady-state check needs 2 analysed)")
        if not 0 <= self.discard_cycles <= self.cycles - 2:
            raise InputError(f"discard_cycles = {self.discard_cycles}: must be in [0, cycles − 2]")

    @property
    def analysed_cycles(self) -> int:
        return self.cycles - self.discard_cycles


@dataclass(frozen=True, eq=False)
class SimulationResult:
    point: OperatingPoint
    crack: Crack | None
    settings: SolverSettings
    time_step_s: float
    steps_per_cycle: int
    time_s: np.ndarray  # analysed window
    signals: dict[str, np.ndarray]  # channel → acceleration over the analysed window
    half_orders: dict[str, np.ndarray]  # channel → A(k), k = 0..band
    crack_index: dict[str, float]
    steady_state_error: dict[str, float]
    switch_times_s: np.ndarray
    rayleigh: tuple[float, float, float]  # α'', β'', f₁
    output_nodes: dict[str, int] = field(default_factory=dict)
    solver: str = "reference"
    cycles_simulated: int | None = None  # engine cycles run (the fast solver stops once steady)
    reduced_size: int | None = None  # fast solver: Ritz vectors (modes + static corrections)
    # Fast solver: the half-order lines with the crack held shut — the healthy twin at this
    # operating point (sets a dataset's noise floor without looking at the crack, issue 6).
    closed_half_orders: dict[str, np.ndarray] | None = None
    # Fast solver: the complex lines c_k (y = c₀ + 2 Re Σ c_k e^{iΩ_k t}), k = 0..band.
    line_phasors: dict[str, np.ndarray] | None = None
    # Fast solver: the same complex lines with the crack held shut (the healthy twin's phasors);
    # line_phasors − closed_line_phasors is the crack's own signature at this engine and speed.
    closed_line_phasors: dict[str, np.ndarray] | None = None
    # Fast solver: its reduction and grid (simulate.fast.FastSettings), kept in the run file.
    fast_settings: object | None = None

    @property
    def steady(self) -> bool:
        return all(e < STEADY_STATE_TOLERANCE for e in self.steady_state_error.values())

    @property
    def half_order_hz(self) -> float:
        return self.point.speed_rpm / 120.0

    def parameters(self) -> dict:
        """Every input as flat SI-named attributes (for the run file)."""
        out = {f"point.{k}": v for k, v in asdict(self.point).items()}
        settings = asdict(self.settings)
        damping = settings.pop("damping")
        out.update({f"solver.{k}": v for k, v in settings.items()})
        out.update({f"damping.{k}": v for k, v in damping.items()})
        if self.crack is not None:
            out["crack.element"] = self.crack.element
            out["crack.depth_ratio"] = self.crack.depth_ratio
            out.update({f"crack.{k}": v for k, v in asdict(self.crack.options).items()})
        out.update({"time_step_s": self.time_step_s, "steps_per_cycle": self.steps_per_cycle,
                    "rayleigh.alpha_per_s": self.rayleigh[0], "rayleigh.beta_s": self.rayleigh[1],
                    "rayleigh.first_flexible_hz": self.rayleigh[2]})
        out.update({f"output_node.{k}": v for k, v in self.output_nodes.items()})
        out["solver"] = self.solver
        if self.cycles_simulated is not None:
            out["cycles_simulated"] = self.cycles_simulated
        if self.reduced_size is not None:
            out["reduced_size"] = self.reduced_size
        if self.fast_settings is not None:
            out.update({f"fast.{k}": v for k, v in asdict(self.fast_settings).items()})
        return {k: ("none" if v is None else v) for k, v in out.items()}


# Analysed steps the reference records (each output row float64, and the run file's six channels):
# 20 million is a 100-cycle record at 600 rpm and 5 µs, ~1 GB in the run file.
MAX_RECORDED_STEPS = 20_000_000


def time_grid(point: OperatingPoint, settings: SolverSettings) -> tuple[float, int]:
    """Largest step ≤ max_time_step_s that divides one cycle exactly (no spectral leakage)."""
    return cycle_grid(point.cycle_s, settings.max_time_step_s)


@dataclass(frozen=True, eq=False)
class PreparedRun:
    """Everything the integrator needs, built once per (model, operating point)."""

    model: Model
    system: BreathingSystem
    load: HarmonicLoad
    switch: SwitchRule | None
    u0: np.ndarray
    rayleigh: tuple[float, float, float]
    output_dofs: dict[str, int]
    output_nodes: dict[str, int]


@dataclass(frozen=True, eq=False)
class AssembledStates:
    """The matrices and outputs of one crankshaft with its crack, before any operating point."""

    model: Model
    mass: object
    stiffness: tuple  # (K_a closed, K_b open)
    damping: tuple  # (D_a, D_b)
    switch_vector: np.ndarray | None  # g (None without a crack or at depth 0)
    rigid: np.ndarray
    rayleigh: tuple[float, float, float]
    output_dofs: dict[str, int]
    output_nodes: dict[str, int]


@dataclass(frozen=True, eq=False)
class AssembledRun(AssembledStates):
    """The matrices, load and outputs of one simulation, before any solver choice."""

    load: HarmonicLoad


def assemble_states(crankshaft: Crankshaft, engine: Engine, crack: Crack | None,
                    damping_spec: DampingSpec = DampingSpec(),
                    first_mode_hz: Callable[[Model], float] | None = None) -> AssembledStates:
    """Both crack states, damping (§4.5) and the output dofs (§7); the load is the operating
    point's (:func:`assemble_run`).

    ``first_mode_hz(model)`` gives the first flexible frequency of the closed model for the
    Rayleigh fit (default: a modal analysis; the fast solver passes its own eigensolution).
    """
    for b in crankshaft.bearings:
        if b.stiffness_n_per_m[0] != b.stiffness_n_per_m[1] or b.damping_n_s_per_m[0] != b.damping_n_s_per_m[1]:
            # In the rotating frame an anisotropic support is 2ω-periodic (physics.md §4.3);
            # the transient solver assumes constant matrices.
            raise InputError(f"bearing {b.label!r}: anisotropic stiffness or damping (y ≠ z) is not "
                             "supported in the rotating-frame transient; give equal y and z values")
    mesh = build_mesh(crankshaft)
    model = assemble(mesh, "bearings", crack)
    k_closed = model.stiffness
    k_open = model.stiffness_open if crack is not None else model.stiffness
    if first_mode_hz is None:
        alpha, beta, f1 = rayleigh_for_model(model, damping_spec)
    else:
        f1 = first_mode_hz(model)
        alpha, beta = rayleigh_coefficients(f1, damping_spec.upper_hz, damping_spec.ratio_first,
                                            damping_spec.ratio_upper)
    dashpots = damping_spec.dashpots
    damping = (damping_matrix(model, k_closed, alpha, beta, dashpots),
               damping_matrix(model, k_open, alpha, beta, dashpots))
    g = model.switch_vector() if crack is not None and crack.depth_ratio > 0 else None
    try:
        node_ta = mesh.node(engine.torsion_axial_member, engine.torsion_axial_position)
        node_b = mesh.node(engine.bending_member, engine.bending_position)
    except KeyError as exc:
        raise InputError(f"engine {engine.name!r}: outputs name {exc} which the crankshaft lacks") from None
    d = model.dofs
    output_dofs = {"torsion": d.index(node_ta, RX), "axial": d.index(node_ta, UX),
                   "bending_y": d.index(node_b, UY), "bending_z": d.index(node_b, UZ)}
    return AssembledStates(model, model.mass, (k_closed, k_open), damping, g, rigid_body_modes(model),
                           (alpha, beta, f1), output_dofs, {"torsion_axial": node_ta, "bending": node_b})


def assemble_run(crankshaft: Crankshaft, engine: Engine, point: OperatingPoint, crack: Crack | None,
                 damping_spec: DampingSpec = DampingSpec(),
                 first_mode_hz: Callable[[Model], float] | None = None) -> AssembledRun:
    """:func:`assemble_states` with the engine load at ``point`` (§6)."""
    states = assemble_states(crankshaft, engine, crack, damping_spec, first_mode_hz)
    return AssembledRun(**{f.name: getattr(states, f.name) for f in fields(states)},
                        load=engine_load(engine, states.model, point))


def prepare(crankshaft: Crankshaft, engine: Engine, point: OperatingPoint, crack: Crack | None,
            settings: SolverSettings) -> PreparedRun:
    """Assemble both crack states, damping, loads and the initial state (D21)."""
    run = assemble_run(crankshaft, engine, point, crack, settings.damping)
    model, (k_closed, k_open), damping, load, rigid = run.model, run.stiffness, run.damping, run.load, run.rigid
    system = BreathingSystem(model.mass, (k_closed, k_open), damping, HHTScheme(settings.hht_alpha))
    switch = None
    if run.switch_vector is not None:
        g = run.switch_vector
        # ε_g from the closed state's periodic steady state, sampled over one cycle (§5.4).
        nz = np.flatnonzero(g)
        steady = linear_steady_state(model.mass, k_closed, damping[0], load, rigid, select=nz)
        times = np.linspace(0.0, point.cycle_s, 2048, endpoint=False)
        g_max = float(np.max(np.abs(steady.displacement(times) @ g[nz])))
        switch = SwitchRule(g, 0.0, settings.hysteresis_relative * g_max)
    u0 = static_initial_state(k_closed, model.mass, load(0.0), rigid)
    return PreparedRun(model, system, load, switch, u0, run.rayleigh, run.output_dofs, run.output_nodes)


def run_simulation(crankshaft: Crankshaft, engine: Engine, point: OperatingPoint,
                   crack: Crack | None = None, settings: SolverSettings = SolverSettings(),
                   progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Simulate ``settings.cycles`` engine cycles and analyse the last ones (§7)."""
    prepared = prepare(crankshaft, engine, point, crack, settings)
    dt, per_cycle = time_grid(point, settings)
    n_steps = settings.cycles * per_cycle
    if settings.analysed_cycles * per_cycle > MAX_RECORDED_STEPS:  # the record is (steps, outputs) float64
        most = settings.discard_cycles + MAX_RECORDED_STEPS // per_cycle
        raise InputError(f"cycles = {settings.cycles}: {settings.analysed_cycles} analysed cycles of {per_cycle:,} "
                         f"steps are more than the {MAX_RECORDED_STEPS:,} recorded steps a run holds in memory "
                         f"(at most {most} cycles at this speed and step)")
    if 2 * point.band_half_orders * settings.analysed_cycles >= settings.analysed_cycles * per_cycle:
        raise InputError(f"band of {point.band_half_orders} half-orders exceeds the Nyquist "
                         f"frequency of the {dt:.3g} s step")
    outputs = np.array(list(prepared.output_dofs.values()))
    result = breathing_transient(
        prepared.system, prepared.load, prepared.u0, np.zeros_like(prepared.u0), dt, n_steps,
        prepared.switch, outputs=outputs, record_from=settings.discard_cycles * per_cycle,
        event_location=settings.event_location,
        progress=None if progress is None else (lambda done: progress(done, n_steps)))
    names = list(prepared.output_dofs)
    acc = {name: result.acceleration[:, i] for i, name in enumerate(names)}
    yz = [names.index("bending_y"), names.index("bending_z")]
    fixed = fixed_frame_bending(point.omega_rad_s, result.time_s, result.displacement[:, yz],
                                result.velocity[:, yz], result.acceleration[:, yz])
    acc["bending_y_fixed"], acc["bending_z_fixed"] = fixed[:, 0], fixed[:, 1]
    n_c = settings.analysed_cycles
    half = {c: order_spectrum(acc[c], n_c, point.band_half_orders) for c in CHANNELS}
    # The fixed frame sees each rotating-frame line k at k ± 2 (±1X): its image of the excited
    # band k ≤ 40 reaches k = 42 (D17), so the fixed channels' in-band limit is 2 higher.
    in_band = {c: min(PAPER_IN_BAND + (2 if c.endswith("_fixed") else 0), point.band_half_orders)
               for c in CHANNELS}
    return SimulationResult(
        point=point, crack=crack, settings=settings, time_step_s=dt, steps_per_cycle=per_cycle,
        time_s=result.time_s, signals=acc, half_orders=half,
        crack_index={c: crack_index(half[c], in_band[c]) for c in CHANNELS},
        steady_state_error={c: steady_state_error(acc[c], per_cycle) for c in CHANNELS},
        switch_times_s=result.switch_times_s, rayleigh=prepared.rayleigh,
        output_nodes=prepared.output_nodes)
