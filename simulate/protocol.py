"""Dataset protocols: a TOML config → a validated :class:`DatasetConfig` → one draw per sample.

A protocol (``data/configs/*.toml``; every key is documented in ``data/README.md``) says what
varies from one simulation to the next and over which range: crack presence, web and depth;
speed and load; cylinder-to-cylinder combustion scatter, weak and misfiring cylinders; bearing,
damping and section tolerances; measurement noise. :func:`draw_sample` turns (config, sample
index) into every drawn value, from a random stream of its own —
``SeedSequence(seed, spawn_key=(index,))`` — so a sample does not depend on which worker or
chunk simulates it, nor on how many samples came before. :func:`sample_case` builds the
simulation case of a draw.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .assembly import Crack, locate_crack
from .batch import Case
from .crack import CRACK_MODELS, crack_model_options, depth_limit
from .crankshaft import Crankshaft, load_crankshaft
from .damping import DampingSpec
from .engine import CYCLE_SAMPLES, Engine, closed_cycle_pressure, load_engine
from .errors import InputError
from .fast import FastSettings
from .loads import Cylinder, OperatingPoint, cycle_grid
from .mesh import build_mesh
from .simulation import SolverSettings
from .spectra import CHANNELS, PAPER_IN_BAND
from .tomlread import Table, read_toml
from .variation import throws, with_bearing_scatter, with_throw_tolerances

# Samples one protocol may ask for: 400 hours of generate on 2 cores at 25,000 an hour, and a
# file of ~130 GB (the acceptance protocol's 45,000 are 85 minutes).
MAX_SAMPLES = 10_000_000

WEB_SETS = ("pin_side", "journal_side", "all")
BASE_DAMPING = DampingSpec()


@dataclass(frozen=True)
class DatasetConfig:
    """A validated dataset protocol (SI units inside; the TOML is in rpm, MPa, degrees)."""

    source: str  # the file it came from
    text: str  # the TOML, verbatim (stored in every dataset file)
    seed: int
    samples: int
    crankshaft_file: str
    engine_file: str
    crankshaft: Crankshaft
    engine: Engine
    crack_model: str
    closed_element: str  # crack option closed_element: "paper" (D11) or "intact" (simulate/crack.py)
    web_set: str
    webs: tuple[int, ...]  # crack element numbers; web index = position in this tuple
    healthy_fraction: float
    depth_range: tuple[float, float]
    rpm_range: tuple[float, float]
    rpm_jitter: float  # relative, uniform ±: the tachometer's error on the reported speed
    peak_pressure_range_pa: tuple[float, float]
    harmonics: int | None  # None: every half-order up to the band
    pressure_scatter: float  # relative, uniform ±, per cylinder
    angle_scatter_deg: float  # uniform ±, per cylinder, on the peak-pressure angle
    weak_probability: float
    weak_factor_range: tuple[float, float]
    misfire_probability: float
    bearing_stiffness_tolerance: float  # relative, uniform ±, per bearing
    damping_tolerance: float  # relative, uniform ±, on the Rayleigh ratios
    dashpot_tolerance: float  # relative, uniform ±, on the bearing dashpots
    section_tolerance: float  # relative, uniform ±, per throw and dimension
    half_orders: int  # K: lines k = 1..K are stored
    channels: tuple[str, ...]
    snr_db_range: tuple[float, float] | None  # None: no noise
    hysteresis_relative: float
    steady_tolerance: float
    max_cycles: int
    chunk_size: int
    # The fast solver's switch-pair probe (FastSettings.pair_band_relative): off unless a config asks
    # (solver.pair_band_relative), so that every protocol written before it keeps its bits.
    pair_band_relative: float = 0.0
    max_hz: float | None = None  # a band fixed in Hz: lines above max_hz at the sample's speed are not simulated (NaN)
    min_half_orders: int = 0  # with max_hz: a sample carries at least this many lines (the band's union)

    @property
    def digest(self) -> str:
        """SHA-256 of the verbatim config and the sample count (``--samples`` may override it):
        a resumed run must continue the same protocol."""
        return hashlib.sha256(f"{self.text}\n# samples = {self.samples}".encode("utf-8")).hexdigest()

    @property
    def n_chunks(self) -> int:
        return math.ceil(self.samples / self.chunk_size)

    def chunk(self, number: int) -> range:
        return range(number * self.chunk_size, min((number + 1) * self.chunk_size, self.samples))

    @property
    def fast_settings(self) -> FastSettings:
        return FastSettings(max_cycles=self.max_cycles, steady_tolerance=self.steady_tolerance,
                            pair_band_relative=self.pair_band_relative)


def crack_webs(crankshaft: Crankshaft, web_set: str) -> tuple[int, ...]:
    """Web elements that can carry a fillet crack: ``pin_side`` (the web meets the pin),
    ``journal_side`` (it meets a journal), or ``all``; in element order."""
    mesh = build_mesh(crankshaft)
    found = []
    for e in mesh.elements:
        if e.role != "web":
            continue
        try:
            site = locate_crack(mesh, Crack(e.number, 0.0))
        except InputError:  # a middle web section: no fillet
            continue
        neighbours = {x.role for x in mesh.elements if x is not e and site.cracked_node in (x.nodes[0], x.nodes[2])}
        side = "pin_side" if "pin" in neighbours else "journal_side"
        if web_set in ("all", side):
            found.append(e.number)
    return tuple(found)


def _range(t: Table, key: str, default=..., minimum: float | None = None, maximum: float | None = None,
           scale: float = 1.0) -> tuple[float, float]:
    value = t.raw(key, default, "[low, high]")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value, value]
    if not (isinstance(value, list) and len(value) == 2):
        raise t.fail(key, "must be [low, high] (or one number)")
    low, high = (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan for v in value)
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise InputError(f"{t.where}: {t.field(key)} = {value!r}: must be two finite numbers, low ≤ high")
    if minimum is not None and low < minimum or maximum is not None and high > maximum:
        raise InputError(f"{t.where}: {t.field(key)} = {value!r}: must lie within "
                         f"[{minimum if minimum is not None else '-inf'}, {maximum if maximum is not None else 'inf'}]")
    return low * scale, high * scale


def load_config(path: str | Path) -> DatasetConfig:
    """Read and validate a dataset protocol; InputError (one line, naming the key) otherwise."""
    path = Path(path)
    data = read_toml(path, "dataset config")
    text = path.read_text(encoding="utf-8")
    where = str(path)
    top = Table(data, "", where)
    seed = top.integer("seed", minimum=0)
    samples = top.integer("samples", minimum=1, maximum=MAX_SAMPLES)
    crank_file = (path.parent / top.text("crankshaft")).resolve()
    crankshaft = load_crankshaft(crank_file)
    engine_key = top.text("engine", "")
    if engine_key:
        engine_file = (path.parent / engine_key).resolve()
    elif crankshaft.engine_path is not None:
        engine_file = crankshaft.engine_path.resolve()
    else:
        raise top.fail("engine", f"missing: {crank_file.name} names no engine file")
    engine = load_engine(engine_file)

    crack = top.table("crack")
    crack_model = crack.text("model", "default", choices=tuple(CRACK_MODELS))
    closed_element = crack.text("closed_element", "paper", choices=("paper", "intact"))
    try:  # a pair the crack element cannot make (simulate/crack.py), refused before any sample
        crack_model_options(crack_model, closed_element)
    except InputError as exc:
        raise crack.fail("closed_element", f"cannot go with crack.model = {crack_model!r}: "
                                           f"{str(exc).split(': ', 1)[1]}") from None
    web_value = crack.raw("webs", "pin_side", "'pin_side', 'journal_side', 'all' or a list of elements")
    if isinstance(web_value, str):
        if web_value not in WEB_SETS:
            raise crack.fail("webs", f"must be one of {', '.join(map(repr, WEB_SETS))} or a list of elements")
        web_set, webs = web_value, crack_webs(crankshaft, web_value)
    elif isinstance(web_value, list) and web_value and all(isinstance(w, int) and not isinstance(w, bool)
                                                            for w in web_value):
        allowed = crack_webs(crankshaft, "all")
        bad = [w for w in web_value if w not in allowed]
        if bad or len(set(web_value)) != len(web_value):
            raise crack.fail("webs", f"element {bad[0] if bad else web_value} cannot carry a fillet crack "
                                     f"or is repeated (fillet webs: {list(allowed)})")
        web_set, webs = "list", tuple(web_value)
    else:
        raise crack.fail("webs", "must be 'pin_side', 'journal_side', 'all' or a list of element numbers")
    if not webs:
        raise crack.fail("webs", f"the crankshaft has no {web_set} webs")
    healthy = crack.number("healthy_fraction", 0.3, minimum=0.0, maximum=1.0)
    depth = _range(crack, "depth", [0.02, 0.5], minimum=0.0,
                   maximum=round(depth_limit(CRACK_MODELS[crack_model])[0], 4))
    if depth[0] <= 0.0 and healthy < 1.0:
        raise crack.fail("depth", "cracked depths must be > 0 (healthy samples come from healthy_fraction)")

    op = top.table("operating")
    rpm = _range(op, "rpm", minimum=1e-9)
    if rpm[0] <= 0:
        raise op.fail("rpm", "speeds must be > 0")
    rpm_jitter = op.number("rpm_jitter", 0.0, minimum=0.0, maximum=0.2)
    peak = _range(op, "peak_pressure_mpa", engine.peak_pressure_pa / 1e6, minimum=1e-9, scale=1e6)
    harmonics_value = op.raw("harmonics", 40, "a number of half-orders or 'all'")
    if harmonics_value == "all":
        harmonics = None
    elif isinstance(harmonics_value, int) and not isinstance(harmonics_value, bool) and harmonics_value >= 1:
        harmonics = harmonics_value
    else:
        raise op.fail("harmonics", "must be an integer ≥ 1 or 'all'")

    cyl = top.table("cylinders", {})
    pressure_scatter = cyl.number("peak_pressure_scatter", 0.0, minimum=0.0, maximum=0.5)
    angle_scatter = cyl.number("peak_angle_scatter_deg", 0.0, minimum=0.0, maximum=20.0)
    weak_p = cyl.number("weak_probability", 0.0, minimum=0.0, maximum=1.0)
    weak = _range(cyl, "weak_factor", [0.6, 0.85], minimum=0.05, maximum=1.0)
    misfire_p = cyl.number("misfire_probability", 0.0, minimum=0.0, maximum=1.0)

    tol = top.table("tolerances", {})
    bearing_tol = tol.number("bearing_stiffness", 0.0, minimum=0.0, maximum=0.9)
    damping_tol = tol.number("damping", 0.0, minimum=0.0, maximum=0.9)
    dashpot_tol = tol.number("dashpot", 0.0, minimum=0.0, maximum=0.9)
    section_tol = tol.number("section", 0.0, minimum=0.0, maximum=0.1)

    spec = top.table("spectra", {})
    # The engine load's Fourier series resolves CYCLE_SAMPLES/2 half-orders (§6.5); a line above it has no load term.
    half_orders = spec.integer("half_orders", 240, minimum=1, maximum=CYCLE_SAMPLES // 2)
    channel_list = spec.raw("channels", list(CHANNELS), "a list of channel names")
    if (not isinstance(channel_list, list) or not channel_list
            or any(c not in CHANNELS for c in channel_list) or len(set(channel_list)) != len(channel_list)):
        raise spec.fail("channels", f"must list distinct channels among {', '.join(CHANNELS)}")
    if harmonics is not None and harmonics > half_orders:
        raise op.fail("harmonics", f"must be ≤ spectra.half_orders = {half_orders}")
    max_hz = spec.number("max_hz", positive=True) if spec.has("max_hz") else None
    if max_hz is not None:
        # The learned inputs and R_c use the paper's in-band k ≤ 40 at every speed (learn.data.IN_BAND).
        need = (PAPER_IN_BAND + 1) * rpm[1] / 120.0
        if max_hz < need:
            raise spec.fail("max_hz", f"must reach half-order {PAPER_IN_BAND + 1} at the top speed "
                                      f"{rpm[1]:g} rpm (≥ {need:g} Hz)")
    min_lines = 0
    if spec.has("min_half_orders"):
        if max_hz is None:
            raise spec.fail("min_half_orders", "only extends a band fixed in Hz: set spectra.max_hz too")
        min_lines = spec.integer("min_half_orders", 0, minimum=1)
        if min_lines > half_orders:
            raise spec.fail("min_half_orders", f"must be ≤ spectra.half_orders = {half_orders}")
    if max_hz is not None:
        top_lines = band_lines(half_orders, max_hz, rpm[1], min_lines)
        if harmonics is not None and harmonics > top_lines:
            raise op.fail("harmonics", f"must fit the band at the top speed ({top_lines} half-orders carried at "
                                       f"{rpm[1]:g} rpm with spectra.max_hz = {max_hz:g} Hz)")

    noise = top.table("noise", {})
    snr = _range(noise, "snr_db", None, minimum=-20.0, maximum=200.0) if noise.has("snr_db") else None
    noise.raw("snr_db", None)

    solver = top.table("solver", {})
    hysteresis = solver.number("hysteresis_relative", 1e-6, positive=True, maximum=0.1)
    steady_tol = solver.number("steady_tolerance", FastSettings().steady_tolerance, positive=True, maximum=1e-3)
    max_cycles = solver.integer("max_cycles", FastSettings().max_cycles, minimum=3)
    chunk_size = solver.integer("chunk_size", 16, minimum=1)
    pair_band = solver.number("pair_band_relative", 0.0, minimum=0.0, maximum=1.0)
    for t in (crack, op, cyl, tol, spec, noise, solver, top):
        t.done()

    # Every drawn load must burn: a weak cylinder's peak above the motored peak (calibration).
    radius = throws(crankshaft)[0].crank_radius_m
    motored = float(np.max(closed_cycle_pressure(engine, radius, 0.0, 0.0)[1]))
    lowest = peak[0] * (1.0 - pressure_scatter) * (weak[0] if weak_p > 0 else 1.0)
    if lowest <= 1.15 * motored:  # near the motored peak no burn puts p_max at the angle asked
        raise InputError(f"{where}: operating.peak_pressure_mpa: the lowest drawn peak ({lowest / 1e6:.3g} MPa, "
                         f"after scatter and weak_factor) must exceed 1.15 × the motored peak {motored / 1e6:.3g} MPa")
    # Both ends of the speed range on the fast solver's grid (simulate.loads.cycle_grid, and the
    # band's Nyquist check of simulate.fast.steady_response), or every sample out there would fail.
    step = FastSettings().check_step_s
    for speed in rpm:
        try:
            _, steps = cycle_grid(120.0 / speed, step)
        except InputError as exc:
            raise op.fail("rpm", f"{speed:g} rpm: {str(exc).split(': ', 1)[1]}") from None
        lines = simulated_lines(half_orders, max_hz, speed, min_lines)
        if 2 * lines >= steps:
            raise op.fail("rpm", f"{speed:g} rpm: {lines} simulated half-orders exceed the Nyquist frequency of the "
                                 f"fast solver's {step:g} s grid (fewer than {(steps + 1) // 2} at that speed)")
    return DatasetConfig(
        source=where, text=text, seed=seed, samples=samples, crankshaft_file=str(crank_file),
        engine_file=str(engine_file), crankshaft=crankshaft, engine=engine, crack_model=crack_model,
        closed_element=closed_element, web_set=web_set, webs=webs, healthy_fraction=healthy, depth_range=depth, rpm_range=rpm,
        rpm_jitter=rpm_jitter, peak_pressure_range_pa=peak, harmonics=harmonics,
        pressure_scatter=pressure_scatter, angle_scatter_deg=angle_scatter, weak_probability=weak_p,
        weak_factor_range=weak, misfire_probability=misfire_p, bearing_stiffness_tolerance=bearing_tol,
        damping_tolerance=damping_tol, dashpot_tolerance=dashpot_tol, section_tolerance=section_tol,
        half_orders=half_orders, channels=tuple(channel_list), snr_db_range=snr,
        hysteresis_relative=hysteresis, steady_tolerance=steady_tol, max_cycles=max_cycles,
        chunk_size=chunk_size, pair_band_relative=pair_band, max_hz=max_hz, min_half_orders=min_lines)


def simulated_lines(half_orders: int, max_hz: float | None, rpm: float, min_lines: int = 0) -> int:
    """The half-orders a sample at ``rpm`` is simulated to: its band (:func:`band_lines`), and with
    a band fixed in Hz two lines beyond it — a fixed-frame line k is made of rotating-frame lines
    k ± 2 (the shaft turns at half-order 2, D17), so the band's top fixed-frame lines are whole."""
    if max_hz is None:
        return half_orders
    return min(half_orders, band_lines(half_orders, max_hz, rpm, min_lines) + 2)


def band_lines(half_orders: int, max_hz: float | None, rpm: float, min_lines: int = 0) -> int:
    """How many lines k = 1..K one sample carries: all K, or those at most max_hz at its speed
    (half-order k is at k·rpm/120 Hz; a band fixed in Hz reaches 3 kHz at 600 rpm as at 3,000),
    but at least ``min_lines`` (the union of a Hz band and a half-order band: 3 kHz at low speed,
    240 half-orders at high speed)."""
    if max_hz is None:
        return half_orders
    in_hz = int(math.floor(max_hz * 120.0 / rpm * (1.0 + 1e-12)))
    return max(1, min(half_orders, max(in_hz, min_lines)))


# ----------------------------------------------------------------------------- one sample


@dataclass(frozen=True)
class SampleDraw:
    """Every random value of one sample (labels, operating point, nuisances)."""

    index: int
    cracked: bool
    element: int  # the crack's web element; for a healthy sample the web whose element is
    #               swapped for a closed (depth 0) crack element, so both classes share the mesh
    web_index: int  # position of ``element`` in config.webs
    depth_ratio: float  # 0 for healthy samples
    rpm: float
    rpm_measured: float
    peak_pressure_pa: float
    cylinder_peak_pressure_pa: tuple[float, ...]
    cylinder_peak_angle_deg: tuple[float, ...]
    weak_cylinder: int  # 1-based, 0 = none
    misfire_cylinder: int  # 1-based, 0 = none
    bearing_stiffness_factors: tuple[float, ...]
    damping_factor: float
    dashpot_factor: float
    section_factors: tuple[tuple[float, float, float], ...]  # per throw: web width, web thickness, pin ⌀
    snr_db: float  # nan: no noise

    def noise_rng(self, seed: int) -> np.random.Generator:
        """The noise's own stream (drawing noise never shifts the other draws)."""
        return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(self.index, 1)))


def draw_sample(config: DatasetConfig, index: int) -> SampleDraw:
    """All random values of sample ``index``; always drawn in the same order and number."""
    if not 0 <= index < config.samples:
        raise IndexError(f"sample {index} outside 0..{config.samples - 1}")
    rng = np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(index,)))
    n_cyl = config.engine.n_cylinders
    n_bearings = len(config.crankshaft.bearings)
    n_throws = len(throws(config.crankshaft))

    def sym(tol, size=None):  # uniform on [1 − tol, 1 + tol]
        return 1.0 + tol * rng.uniform(-1.0, 1.0, size)

    cracked = bool(rng.uniform() >= config.healthy_fraction)
    web_index = int(rng.integers(len(config.webs)))
    depth = float(rng.uniform(*config.depth_range))
    rpm = float(rng.uniform(*config.rpm_range))
    rpm_measured = rpm * float(sym(config.rpm_jitter))
    peak = float(rng.uniform(*config.peak_pressure_range_pa))
    pressures = peak * sym(config.pressure_scatter, n_cyl)
    angles = config.engine.peak_pressure_angle_deg + config.angle_scatter_deg * rng.uniform(-1.0, 1.0, n_cyl)
    weak_draw, weak_cyl, weak_factor = rng.uniform(), int(rng.integers(n_cyl)), rng.uniform(*config.weak_factor_range)
    misfire_draw, misfire_cyl = rng.uniform(), int(rng.integers(n_cyl))
    weak = weak_cyl + 1 if weak_draw < config.weak_probability else 0
    misfire = misfire_cyl + 1 if misfire_draw < config.misfire_probability else 0
    if weak:
        pressures[weak - 1] *= weak_factor
    bearings = sym(config.bearing_stiffness_tolerance, n_bearings)
    damping = float(sym(config.damping_tolerance))
    dashpot = float(sym(config.dashpot_tolerance))
    sections = sym(config.section_tolerance, (n_throws, 3))
    snr = float(rng.uniform(*config.snr_db_range)) if config.snr_db_range else math.nan
    return SampleDraw(
        index=index, cracked=cracked, element=config.webs[web_index], web_index=web_index,
        depth_ratio=depth if cracked else 0.0, rpm=rpm, rpm_measured=rpm_measured, peak_pressure_pa=peak,
        cylinder_peak_pressure_pa=tuple(float(p) for p in pressures),
        cylinder_peak_angle_deg=tuple(float(a) for a in angles), weak_cylinder=weak,
        misfire_cylinder=misfire, bearing_stiffness_factors=tuple(float(b) for b in bearings),
        damping_factor=damping, dashpot_factor=dashpot,
        section_factors=tuple(tuple(float(x) for x in row) for row in sections), snr_db=snr)


def sample_case(config: DatasetConfig, draw: SampleDraw) -> Case:
    """The simulation of one draw: the scattered crankshaft, the engine's operating point, the
    crack (closed, at depth 0, for a healthy sample), damping and hysteresis."""
    crank = with_bearing_scatter(config.crankshaft, draw.bearing_stiffness_factors, draw.dashpot_factor)
    if config.section_tolerance > 0:
        crank = with_throw_tolerances(crank, draw.section_factors)
    identical = (config.pressure_scatter == 0 and config.angle_scatter_deg == 0
                 and config.weak_probability == 0 and config.misfire_probability == 0)
    cylinders = None if identical else tuple(
        Cylinder(p, a, misfire=(j + 1 == draw.misfire_cylinder))
        for j, (p, a) in enumerate(zip(draw.cylinder_peak_pressure_pa, draw.cylinder_peak_angle_deg)))
    band = simulated_lines(config.half_orders, config.max_hz, draw.rpm, config.min_half_orders)
    point = OperatingPoint(draw.rpm, draw.peak_pressure_pa, config.harmonics, band, cylinders)
    damping = DampingSpec(ratio_first=BASE_DAMPING.ratio_first * draw.damping_factor,
                          ratio_upper=BASE_DAMPING.ratio_upper * draw.damping_factor,
                          upper_hz=BASE_DAMPING.upper_hz, dashpots=BASE_DAMPING.dashpots)
    settings = SolverSettings(hysteresis_relative=config.hysteresis_relative, damping=damping)
    crack = Crack(draw.element, draw.depth_ratio, crack_model_options(config.crack_model, config.closed_element))
    return Case(crank, config.engine, point, crack, settings)
