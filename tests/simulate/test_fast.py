"""The fast breathing-crack solver (simulate/fast.py) against exact and independent solutions."""

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.integrate import solve_ivp

from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.damping import DampingSpec
from simulate.engine import load_engine
from simulate.fast import FastModelCache, FastSettings, breathing_steady_state, reduce_model, run_fast
from simulate.harmonic import linear_steady_state
from simulate.loads import HarmonicLoad, OperatingPoint, engine_load, load_directions
from simulate.simulation import SolverSettings, assemble_run, run_simulation
from simulate.spectra import ROTATING_CHANNELS, amplitude_spectrum

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.fixture(scope="module")
def files():
    return (load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml"),
            load_engine(DATA / "engines" / "paper_engine.toml"))


def test_reduced_basis_is_exact_statically_and_in_band(files):
    # One basis, corrected for the engine's load directions, serves every operating point: the
    # reduced harmonic response equals the full model's at three speeds (one with its own
    # pressure and all harmonics) in both crack states, statically and in band.
    run = assemble_run(*files, OperatingPoint(1500.0), Crack(16, 0.2))
    red = reduce_model(run.mass, run.stiffness, run.damping, load_directions(files[1], run.model),
                       run.switch_vector, run.rigid, 20000.0, run.model.bearing_damping)
    psi, r = red.basis, red.basis.shape[1]
    assert np.allclose(psi.T @ (run.mass @ psi), np.eye(r), atol=1e-12)
    sel = np.array(list(run.output_dofs.values()))
    for point in (OperatingPoint(1500.0), OperatingPoint(600.0),
                  OperatingPoint(2900.0, peak_pressure_pa=4.5e6, harmonics=None)):
        load = engine_load(files[1], run.model, point)
        for s in (0, 1):  # both crack states: the static load and three harmonics
            k, d, m = run.stiffness[s], run.damping[s], run.mass
            for n in (0, 4, 16, 40):
                w = 0.5 * n * load.omega_rad_s
                f = load.harmonic(n) if n else load.static.astype(complex)
                if n == 0:  # statically the rigid-body part is held by nothing: compare elastic parts
                    f = f - m @ (red.rigid @ (red.rigid.T @ f))
                    full = spla.spsolve(sp.csc_matrix(k + 1e-6 * m, dtype=complex), f)
                    full = full - red.rigid @ (red.rigid.T @ (m @ full))
                    u = psi @ np.linalg.solve(red.stiffness[s], psi.T @ f)
                else:
                    full = spla.spsolve(sp.csc_matrix(k - w * w * m + 1j * w * d, dtype=complex), f)
                    q = np.linalg.solve(red.stiffness[s] - w * w * np.eye(r) + 1j * w * red.damping[s], psi.T @ f)
                    qr = np.linalg.solve(-w * w * np.eye(red.rigid.shape[1]) + 1j * w * red.rigid_damping,
                                         red.rigid.T @ f)
                    u = psi @ q + red.rigid @ qr
                assert np.allclose(u[sel], full[sel], rtol=1e-6, atol=1e-9 * np.abs(full[sel]).max()), (point, s, n)


def test_a_cached_set_up_gives_the_same_bits_at_every_operating_point(files):
    # Cases on one crankshaft, engine and crack share their set-up; each result must be the one
    # the case gets alone, bit for bit, whatever ran before it.
    cache = FastModelCache(size=2)
    crack = Crack(16, 0.3)
    points = (OperatingPoint(1500.0), OperatingPoint(2800.0, peak_pressure_pa=5e6, harmonics=None),
              OperatingPoint(900.0, harmonics=12))
    for point in points:
        shared, alone = run_fast(*files, point, crack, cache=cache), run_fast(*files, point, crack)
        for ch in shared.half_orders:
            assert np.array_equal(shared.half_orders[ch], alone.half_orders[ch])
            assert np.array_equal(shared.signals[ch], alone.signals[ch])
        assert np.array_equal(shared.switch_times_s, alone.switch_times_s) and shared.switch_times_s.size
    assert (cache.misses, cache.hits) == (1, 2)
    # Another crack, the healthy shaft and other damping are entries of their own; beyond
    # ``size`` the least recently used goes.
    run_fast(*files, points[0], Crack(16, 0.2), cache=cache)
    run_fast(*files, points[0], None, cache=cache)
    run_fast(*files, points[0], crack, cache=cache)
    assert (cache.misses, cache.hits) == (4, 2)
    damped = SolverSettings(damping=DampingSpec(ratio_first=0.03))
    assert not np.array_equal(run_fast(*files, points[0], crack, damped, cache=cache).half_orders["torsion"],
                              run_fast(*files, points[0], crack, cache=cache).half_orders["torsion"])
    assert cache.misses == 5


def test_linear_run_equals_the_frequency_domain_steady_state(files):
    point = OperatingPoint(1500.0)
    fast = run_fast(*files, point, None)
    run = assemble_run(*files, point, None)
    sel = np.array([run.output_dofs[c] for c in ROTATING_CHANNELS])
    exact = linear_steady_state(run.mass, run.stiffness[0], run.damping[0], run.load, run.rigid, select=sel)
    acc = exact.acceleration_amplitudes()  # (harmonics, channels)
    for i, ch in enumerate(ROTATING_CHANNELS):
        lines = fast.half_orders[ch][1:41]
        big = acc[:40, i] > 1e-3 * acc[:40, i].max()
        assert np.allclose(lines[big], acc[:40, i][big], rtol=1e-6)
    assert fast.steady and fast.cycles_simulated <= 3  # it starts on the periodic solution


def _bilinear_system(dashpot: float = 0.0):
    """Three masses on springs; the middle spring softens when g·u = u₂ − u₁ > 0 (open).

    ``dashpot`` (N s/m, mass 3 to ground) makes damping non-proportional; 1,500 overdamps a mode,
    so each state has real eigenvalues beside its conjugate pairs."""
    m = np.diag([1.0, 1.5, 1.0])
    k_closed = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]]) * 4.0e4
    soft = 0.6 * 4.0e4
    k_open = k_closed.copy()
    k_open[np.ix_([0, 1], [0, 1])] -= soft * np.array([[1.0, -1.0], [-1.0, 1.0]])
    d = 2e-4 * k_closed + 3.0 * m + np.diag([0.0, 0.0, dashpot])
    d_open = 2e-4 * k_open + 3.0 * m + np.diag([0.0, 0.0, dashpot])
    g = np.array([-1.0, 1.0, 0.0])
    omega = 2 * math.pi * 3.0  # half-order 1 = 1.5 Hz: cycle 2/3 s
    coef = np.zeros((3, 6), complex)
    coef[0, 0], coef[0, 2], coef[2, 1], coef[1, 5] = 40.0, 25.0j, 30.0, 12.0 - 5.0j
    load = HarmonicLoad(omega, np.array([5.0, 0.0, -3.0]), np.arange(3), coef)
    return m, (k_closed, k_open), (d, d_open), load, g


@pytest.mark.parametrize("dashpot", [0.0, 1500.0])
def test_bilinear_three_mass_system_against_scipy_event_integration(dashpot):
    m, (ka, kb), (da, db), load, g = _bilinear_system(dashpot)
    if dashpot:  # the fast solver carries one coordinate per conjugate pair and each real eigenvalue
        for k, d in ((ka, da), (kb, db)):
            a = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(m, k), -np.linalg.solve(m, d)]])
            assert np.sum(np.abs(np.linalg.eigvals(a).imag) < 1e-9) >= 2
    cycle = 4 * math.pi / load.omega_rad_s
    outputs = {"torsion": 0, "axial": 1, "bending_y": 2, "bending_z": 1}
    fast = breathing_steady_state(sp.csr_matrix(m), (sp.csr_matrix(ka), sp.csr_matrix(kb)),
                                  (sp.csr_matrix(da), sp.csr_matrix(db)), load, g, 0.0, np.zeros((3, 0)),
                                  outputs, cycle, 40, FastSettings(cutoff_hz=1e6, check_step_s=cycle / 4000,
                                                                    steady_tolerance=1e-9))
    assert fast.steady and fast.switch_times_s.size > 0
    # Independent: DOP853 with event location on g·u, many cycles, then one densely sampled cycle.
    minv = np.linalg.inv(m)

    def rhs(state):
        def f(t, y):
            u, v = y[:3], y[3:]
            k, d = (ka, da) if state == 0 else (kb, db)
            return np.concatenate([v, minv @ (load(t) - k @ u - d @ v)])
        return f

    def crossing(t, y):
        return g @ y[:3]

    crossing.terminal = True
    t, y, state = 0.0, np.zeros(6), 0
    n_cycles = fast.cycles + 20  # damping 3 s⁻¹ on 2/3 s cycles: the start is gone by e⁻²⁰
    t_end = n_cycles * cycle
    samples = np.linspace((n_cycles - 1) * cycle, t_end, 4096, endpoint=False)
    record = []
    while t < t_end - 1e-12:
        crossing.direction = 1.0 if state == 0 else -1.0
        sol = solve_ivp(rhs(state), (t, t_end), y, method="DOP853", rtol=1e-11, atol=1e-13,
                        events=crossing, dense_output=True)
        t_stop = sol.t[-1]
        inside = samples[(samples >= t) & (samples < t_stop)]
        if inside.size:
            record.extend(sol.sol(inside)[:3].T)
        t, y = t_stop, sol.y[:, -1]
        if sol.status == 1:
            state = 1 - state
    u = np.array(record)  # (4096, 3) displacements over the last cycle
    # Rows y_u (dof 2) and z_u (dof 1) of the fast solver's exact line coefficients.
    for row, dof in ((2, 2), (5, 1)):
        exact = 2.0 * np.abs(fast.line_coefficients[row, 1:41])
        sampled = amplitude_spectrum(u[:, dof])[1:41]
        big = sampled > 1e-3 * sampled.max()
        assert big.sum() > 5
        assert np.allclose(exact[big], sampled[big], rtol=1e-4)
        assert abs(fast.line_coefficients[row, 0].real - u[:, dof].mean()) < 1e-6 * np.abs(u[:, dof]).max()


@pytest.mark.slow
def test_fast_against_the_reference_on_the_paper_crankshaft(files):
    """Element 16, a/h = 0.2, 1500 rpm, 40 harmonics: issue 5's criterion on one case.

    Issue 5 takes the reference at half its default step for the converged truth. On the bending
    channels that is not enough to rank the solvers: their lines move by a median 4–20% from the
    half step to the quarter step (every switch makes the restoring force jump, physics.md T7.4),
    so against the half-step truth the verdict on bending_y flips with the crack element
    (passes with EXACT, 0.092 vs 0.106; fails with the default, 0.097 vs 0.079). The truth here is
    the quarter step: the fast solver's median line error must not exceed the reference's at its
    default step nor at its half step in any channel, and torsion and axial lines agree within 1%.
    """
    point, crack = OperatingPoint(1500.0), Crack(16, 0.2)
    fast = run_fast(*files, point, crack)
    ref = run_simulation(*files, point, crack, SolverSettings(cycles=10, discard_cycles=6))
    half = run_simulation(*files, point, crack, SolverSettings(cycles=10, discard_cycles=6, max_time_step_s=2.5e-6))
    quarter = run_simulation(*files, point, crack,
                             SolverSettings(cycles=10, discard_cycles=6, max_time_step_s=1.25e-6))
    assert fast.steady and ref.steady and fast.switch_times_s.size / fast.cycles_simulated == pytest.approx(6)
    for ch in quarter.half_orders:
        truth = quarter.half_orders[ch][1:]
        big = truth > 1e-3 * truth.max()

        def median_error(r):
            return np.median(np.abs(r.half_orders[ch][1:][big] / truth[big] - 1))

        assert median_error(fast) <= min(median_error(ref), median_error(half)), ch
        if ch in ("torsion", "axial"):
            assert np.allclose(fast.half_orders[ch][1:][big], truth[big], rtol=0.01)
            assert fast.crack_index[ch] == pytest.approx(half.crack_index[ch], rel=0.01)


@pytest.mark.slow
def test_chattering_web_settles(files):
    # Element 7 chatters under the rotation indicator (thousands of switches per cycle). Leaving a
    # step with g on the wrong side of the hysteresis band pumps energy in (the solver once blew
    # up that way); every switch is resolved, and the cycle-periodic state is reached.
    run = run_fast(*files, OperatingPoint(1500.0), Crack(7, 0.2))
    assert run.steady and run.switch_times_s.size / run.cycles_simulated > 1000
    ref_scale = run_fast(*files, OperatingPoint(1500.0), None).half_orders["torsion"][1:41].max()
    assert run.half_orders["torsion"][1:41].max() < 2 * ref_scale  # bounded: no energy pumping


def _worst_line_error(run, truth, ch):
    t = truth.half_orders[ch][1:]
    big = t > 1e-3 * t.max()
    return float(np.max(np.abs(run.half_orders[ch][1:][big] / t[big] - 1)))


@pytest.fixture(scope="module")
def chattering_case(files):
    """Web 5, a/h 0.2, 3000 rpm, 40 harmonics: its crack chatters (≈ 270 switches a cycle)."""
    point, crack = OperatingPoint(3000.0), Crack(5, 0.2)
    return point, crack, run_fast(*files, point, crack)


def test_switch_grid_converges_on_a_chattering_web(files, chattering_case):
    # Two crossings of the hysteresis band inside one grid step leave no sign change on the grid.
    # Without the pair probe the 10 µs grid misses some of this web's switches; from 2.5 µs down
    # every one is found and no line moves beyond rounding. The probe (the default) finds them on
    # the 10 µs grid: the same switches and the same lines as the finest grid.
    point, crack, probed = chattering_case
    coarse, fine, finer = (run_fast(*files, point, crack, fast=FastSettings(check_step_s=step, pair_band_relative=0.0))
                           for step in (1e-5, 2.5e-6, 6.25e-7))

    def analysed_switches(r):  # the last cycle's, the one the lines come from
        return r.switch_times_s[r.switch_times_s >= (r.cycles_simulated - 1) * point.cycle_s]

    assert analysed_switches(fine).size == analysed_switches(finer).size > analysed_switches(coarse).size
    for ch in fine.half_orders:
        assert _worst_line_error(fine, finer, ch) < 1e-6, ch
    assert probed.fast_settings.check_step_s == 1e-5 and probed.fast_settings.pair_band_relative > 0
    found, truth = analysed_switches(probed), analysed_switches(finer)
    assert found.size == truth.size
    cycle_phase = (found - found[0]) - (truth - truth[0])  # runs may settle in different cycle counts
    assert np.max(np.abs(cycle_phase)) < 1e-9
    for ch in probed.half_orders:
        assert _worst_line_error(probed, finer, ch) < 1e-6, ch


def _one_mode_excursion(peak):
    """g(t) = cos(ω(t − dt/2)) − 1 + peak on one step [0, dt]: both ends below 0, the middle at
    ``peak`` (a departure h = e^{−iωdt/2} of one undamped mode λ = iω, the particular part the
    constant peak − 1)."""
    omega, dt = 2 * math.pi * 20000.0, 1e-5
    lam = np.array([1j * omega])
    h = np.array([np.exp(-0.5j * omega * dt)])
    g_row = np.array([1.0 + 0j])
    g_hat = np.array([peak - 1.0 + 0j])

    def jet(t):  # g, ġ, g̈ in closed form
        z = h[0] * np.exp(lam[0] * t)
        return (z + g_hat[0]).real, (lam[0] * z).real, (lam[0] ** 2 * z).real

    return lam, h, g_row, g_hat, dt, jet


def test_curvature_bound_holds_over_any_later_time():
    # The pair probe's screen skips a step whose chord lies farther from the band than dt²/8 ·
    # max|g̈|: the bound must hold at every later time in the state. Random decaying modes and a
    # particular series, g̈ sampled densely over many of their periods.
    from simulate.fast import _curvature_bound

    rng = np.random.default_rng(7)
    omega_half = 2 * math.pi * 12.5
    for _ in range(20):
        n = 12
        lam = -rng.uniform(10.0, 3e3, n) + 1j * rng.uniform(0.0, 2 * math.pi * 2e4, n)
        h = rng.normal(size=n) + 1j * rng.normal(size=n)
        g_row = rng.normal(size=n) + 1j * rng.normal(size=n)
        g_hat = rng.normal(size=6) + 1j * rng.normal(size=6)
        w = 1j * omega_half * np.arange(6)
        bound = _curvature_bound(h, np.abs(g_row * lam ** 2), float(np.sum(np.abs(g_hat * w * w))))
        tau = np.linspace(0.0, 2e-3, 20001)
        gdd = (np.exp(np.outer(tau, lam)) @ (g_row * lam ** 2 * h)).real
        gdd += (np.exp(np.outer(tau, w)) @ (g_hat * w * w)).real
        assert np.max(np.abs(gdd)) <= bound
        assert np.max(np.abs(gdd)) > 0.05 * bound  # and it is not vacuous


@pytest.mark.parametrize("peak,found", [(0.05, True), (-0.05, False)])
def test_pair_probe_finds_an_excursion_inside_one_step(peak, found):
    # The closed state leaves when g rises past ε; here g rises past it and falls back inside one
    # step (peak > 0) or only comes near (peak < 0). The probe reports a point past the band, on g
    # itself, or nothing.
    from simulate.fast import _pair_probe

    lam, h, g_row, g_hat, dt, jet = _one_mode_excursion(peak)
    (g0, d0, c0), (g1, d1, c1) = jet(0.0), jet(dt)
    assert g0 < 0 and g1 < 0
    h_tau = np.empty(1, complex)
    tau, g = _pair_probe(h, lam, g_row, g_hat, 0.0, 0.0, dt, 0.0, g0, d0, c0, g1, d1, c1, True, h_tau)
    if found:
        assert 0 < tau < dt and g > 0
        assert g == pytest.approx(jet(tau)[0], abs=1e-12)
        assert h_tau[0] == pytest.approx(h[0] * np.exp(lam[0] * tau))
    else:
        assert tau == 0.0


def _exact(files, point, crack, step=1.25e-6, pair_band=FastSettings.pair_band_relative):
    """The full model (a cutoff above its highest mode: nothing reduced) on a switch grid."""
    return run_fast(*files, point, crack, fast=FastSettings(cutoff_hz=1e9, check_step_s=step, pair_band_relative=pair_band))


@pytest.fixture(scope="module")
def exact_chattering(files, chattering_case):
    point, crack, _ = chattering_case
    return _exact(files, point, crack)


@pytest.mark.slow
def test_pair_probe_finds_switch_pairs_of_the_full_model_a_fine_grid_misses(files, chattering_case, exact_chattering):
    # The full model's MHz modes make switch pairs inside even a 1.25 µs step here: without the
    # probe that grid sees fewer switches than a 0.3125 µs one; with it, the same switches and lines.
    point, crack, _ = chattering_case
    unprobed, finest = (_exact(files, point, crack, step, 0.0) for step in (1.25e-6, 3.125e-7))
    rate = {name: r.switch_times_s.size / r.cycles_simulated
            for name, r in (("unprobed", unprobed), ("finest", finest), ("probed", exact_chattering))}
    assert rate["unprobed"] < rate["finest"] == pytest.approx(rate["probed"], abs=1e-9)
    for ch in finest.half_orders:
        assert _worst_line_error(exact_chattering, finest, ch) < 1e-8, ch


@pytest.mark.slow
def test_fast_solver_against_the_exact_solution_on_a_chattering_web(files, chattering_case, exact_chattering):
    """Issue 5's 1% clause where the reference cannot judge it. With every mode of the 456-dof
    model in the basis (a cutoff above the highest) and a fine grid nothing is reduced or missed:
    the run is the exact propagation of the full model, the limit of the reference's step
    refinement (benchmarks/fast_vs_reference.py --truth exact). The 20 kHz reduction chatters about
    a third as often as the full model, yet with every switch of its own found (the default: the
    pair probe on the 10 µs grid) every channel's R_c is within 0.1% of it and the torsion and
    axial lines within 1%; without the probe, R_c is within 1%. (The truth's own probe is checked
    against a finer grid above.)"""
    point, crack, run = chattering_case
    exact = exact_chattering
    unprobed = run_fast(*files, point, crack, fast=FastSettings(pair_band_relative=0.0))
    assert exact.reduced_size > 4 * run.reduced_size  # the whole model, not a reduction of it
    assert exact.switch_times_s.size / exact.cycles_simulated > 2 * run.switch_times_s.size / run.cycles_simulated
    for ch in ("torsion", "axial"):
        assert _worst_line_error(run, exact, ch) < 0.01, ch
    for ch in run.crack_index:
        assert unprobed.crack_index[ch] == pytest.approx(exact.crack_index[ch], rel=1e-2), ch
        assert run.crack_index[ch] == pytest.approx(exact.crack_index[ch], rel=1e-3), ch


def test_undamped_system_is_a_clear_solver_error():
    from simulate.errors import SolverError

    m, k, _, load, g = _bilinear_system()
    zero = sp.csr_matrix((3, 3))
    with pytest.raises(SolverError, match="asymptotically stable"):
        breathing_steady_state(sp.csr_matrix(m), tuple(sp.csr_matrix(x) for x in k), (zero, zero), load, g,
                               0.0, np.zeros((3, 0)), {"torsion": 0, "axial": 1, "bending_y": 2, "bending_z": 1},
                               4 * math.pi / load.omega_rad_s, 40, FastSettings(cutoff_hz=1e6))


def test_linear_shortcut_equals_stepping_cycles_that_never_switch():
    """A linear run returns its periodic solution without stepping (it starts on it); the slow
    path — the same system with a crack whose hysteresis band is never reached, stepped cycle by
    cycle until the §7 check passes — must give the same lines and signals."""
    m, (ka, kb), (da, db), load, g = _bilinear_system()
    cycle = 4 * math.pi / load.omega_rad_s
    outputs = {"torsion": 0, "axial": 1, "bending_y": 2, "bending_z": 1}
    args = (sp.csr_matrix(m), (sp.csr_matrix(ka), sp.csr_matrix(kb)), (sp.csr_matrix(da), sp.csr_matrix(db)), load)
    settings = FastSettings(cutoff_hz=1e6, check_step_s=cycle / 4000, steady_tolerance=1e-9)
    linear = breathing_steady_state(*args, None, 0.0, np.zeros((3, 0)), outputs, cycle, 40, settings)
    stepped = breathing_steady_state(*args, g, 1e6, np.zeros((3, 0)), outputs, cycle, 40, settings)
    assert stepped.switch_times_s.size == 0 and stepped.cycles >= 3 and linear.cycles == 1
    assert linear.steady and stepped.steady
    scale = np.abs(stepped.line_coefficients).max()
    assert np.max(np.abs(linear.line_coefficients - stepped.line_coefficients)) < 1e-10 * scale
    assert np.allclose(linear.signals, stepped.signals, rtol=0, atol=1e-10 * np.abs(stepped.signals).max())


def test_closed_lines_are_the_healthy_twin(files):
    """The closed-state lines a cracked run reports (the dataset's noise reference, issue 6) are
    the lines of the same model with the crack at depth 0, and a linear run's own lines."""
    crank, engine = files
    point = OperatingPoint(1800.0, harmonics=None, band_half_orders=120)
    cracked = run_fast(crank, engine, point, Crack(16, 0.3))
    closed = run_fast(crank, engine, point, Crack(16, 0.0))
    for ch, lines in closed.half_orders.items():
        scale = lines.max()
        assert np.max(np.abs(closed.closed_half_orders[ch] - lines)) < 1e-9 * scale
        # Two Ritz bases (the cracked run adds the crack dofs' static corrections): equal to the
        # reduction's accuracy, not to round-off.
        assert np.max(np.abs(cracked.closed_half_orders[ch] - lines)) < 1e-7 * scale
        assert np.max(np.abs(cracked.half_orders[ch] - lines)) > 1e-3 * scale  # the crack does act
        # Their phasors too: the depth-0 run's own complex lines, in phase as in amplitude.
        twin = cracked.closed_line_phasors[ch]
        assert np.max(np.abs(twin - closed.line_phasors[ch])) < 1e-7 * scale
        assert np.allclose(2.0 * np.abs(twin[1:]), cracked.closed_half_orders[ch][1:], rtol=0, atol=1e-12 * scale)


def test_blocked_boundary_terms_equal_the_direct_sum():
    # The analysed cycle holds boundary terms in blocks and adds each block by one matrix product
    # (simulate.fast._boundary_term); the slow form is Σ_e sign_e h_e e^{∓iΩ_k t_e}, term by term
    # (columns k < K with e^{−iΩ_k t}, K + k with e^{+iΩ_k t}: the partners not carried).
    from simulate import fast

    rng = np.random.default_rng(3)
    n, k, omega_half = 7, 11, 2 * np.pi * 25.0
    events = 2 * fast.EVENT_BLOCK + 37  # two full blocks flushed on the way, a partial one at the end
    states = rng.integers(0, 2, events)
    h = rng.standard_normal((events, n)) + 1j * rng.standard_normal((events, n))
    t = np.sort(rng.random(events)) * 0.08
    sign = np.where(rng.random(events) < 0.5, -1.0, 1.0)
    bounds = np.zeros((2, n, 2 * k), complex)
    ev_h = np.empty((2, fast.EVENT_BLOCK, n), complex)
    ev_sign, ev_t = np.empty((2, fast.EVENT_BLOCK)), np.empty((2, fast.EVENT_BLOCK))
    counts = np.zeros(2, np.int64)
    for e in range(events):
        fast._boundary_term(bounds, ev_h, ev_sign, ev_t, counts, int(states[e]), h[e], t[e], omega_half, sign[e])
    for s in range(2):
        fast._flush_boundary_terms(bounds[s], ev_h[s], ev_sign[s], ev_t[s], counts[s], omega_half)
    phasor = np.exp(-1j * omega_half * np.outer(t, np.arange(k)))  # (events, k)
    for s in range(2):
        m = states == s
        for half, ph in ((slice(0, k), phasor), (slice(k, 2 * k), np.conj(phasor))):
            direct = np.einsum("e,ej,ek->jk", sign[m], h[m], ph[m])
            assert np.allclose(bounds[s][:, half], direct, rtol=1e-12, atol=1e-12 * np.abs(direct).max())


def test_quintic_hermite_start_reproduces_quintics_and_finds_the_first_root():
    # The switch search starts from the quintic matching g, ġ, g̈ at a step's two ends
    # (simulate.fast._hermite5): it must reproduce any quintic exactly, and the start guess must
    # be that quintic's first sign change in (0, 1) even when it has three.
    from simulate import fast

    rng = np.random.default_rng(5)
    for _ in range(20):
        c = rng.standard_normal(6)
        p = np.polynomial.Polynomial(c)
        d, dd = p.deriv(), p.deriv(2)
        for x in np.linspace(0.0, 1.0, 11):
            assert math.isclose(fast._hermite5(p(0), d(0), dd(0), p(1), d(1), dd(1), x), p(x),
                                rel_tol=1e-12, abs_tol=1e-12 * np.abs(c).sum())
    roots = (0.23, 0.51, 0.87)  # (x − r1)(x − r2)(x − r3)(1 + x²): three roots, the first wanted
    p = np.polynomial.Polynomial.fromroots(roots) * np.polynomial.Polynomial([1.0, 0.0, 1.0])
    d, dd = p.deriv(), p.deriv(2)
    guess = fast._hermite_guess(p(0), d(0), dd(0), p(1), d(1), dd(1))
    assert abs(guess - roots[0]) < 1e-9


def test_switch_location_converges_to_rounding_error():
    # g(τ) = Re Σ_j g_j h_j e^{λ_j τ} + Re Σ_n ĝ_n e^{iΩ_n τ}: _locate must land on g = target to
    # g's own rounding level (the root found independently by brentq on the same sum) and leave
    # the departure there in h_tau.
    from scipy.optimize import brentq

    from simulate import fast

    rng = np.random.default_rng(11)
    n = 40
    lam = -rng.uniform(50.0, 5e3, n) + 1j * rng.uniform(1e3, 3e5, n)
    h = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    g_row = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    g_hat = (rng.standard_normal(9) + 1j * rng.standard_normal(9)) * 0.1
    omega_half, t0, dt = 2 * math.pi * 12.5, 0.0123, 1e-5

    def g(tau):
        return float((g_row * h * np.exp(lam * tau)).sum().real
                     + (g_hat * np.exp(1j * omega_half * np.arange(9) * (t0 + tau))).sum().real)

    grid = np.linspace(0.0, dt, 201)
    values = np.array([g(x) for x in grid])
    i = int(np.flatnonzero(np.diff(np.sign(values - values[0])) != 0)[0])  # the first crossing
    target = 0.5 * (values[i] + values[i + 1])
    truth = brentq(lambda x: g(x) - target, grid[i], grid[i + 1], xtol=1e-30, rtol=1e-15)
    a, b = grid[i - 3] if i >= 3 else 0.0, grid[i + 4]  # a step that holds only this crossing
    h_a, h_b = h * np.exp(lam * a), h * np.exp(lam * b)
    h_tau = np.empty(n, complex)
    tau = fast._locate(h_a, h_b, lam, g_row, g_hat, omega_half, t0 + a, b - a, target, g(a), g(b), h_tau)
    slope = abs(g(truth + 1e-12) - g(truth - 1e-12)) / 2e-12
    size = np.abs(g_row * h * np.exp(lam * truth)).sum() + np.abs(g_hat).sum()
    assert abs(a + tau - truth) <= 1e-13 * size / slope + 1e-22
    assert np.allclose(h_tau, h * np.exp(lam * (a + tau)), rtol=1e-12)


_COMPILED_RUN = """
import hashlib, sys
import numpy as np
from simulate.assembly import Crack
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import run_fast
from simulate.loads import OperatingPoint
crank, engine = load_crankshaft(sys.argv[1]), load_engine(sys.argv[2])
digest = hashlib.sha256()
# A quiet web first (it triggers the compilation), then a chattering one: thousands of switches, so
# a last-digit difference grows into a visible one.
for rpm, crack in ((600.0, Crack(16, 0.2)), (3000.0, Crack(34, 0.45))):
    fast = run_fast(crank, engine, OperatingPoint(rpm, harmonics=40), crack)
    for channel in sorted(fast.half_orders):
        digest.update(np.ascontiguousarray(fast.half_orders[channel]).tobytes())
print(digest.hexdigest())
"""


def test_freshly_compiled_kernels_give_the_same_bits_as_cached_ones(tmp_path):
    """Same config → same bits, also between a process that compiles the fast solver's numba kernels
    and one that loads them from the cache (a fresh clone's first run vs its resume): the kernels
    are built without fastmath, whose reassociation made the two differ by 1e-11 on chattering webs."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), OMP_NUM_THREADS="1")
    args = [sys.executable, "-c", _COMPILED_RUN, str(DATA / "crankshafts" / "paper_4cyl.toml"),
            str(DATA / "engines" / "paper_engine.toml")]
    fresh = subprocess.run(args, env=env, capture_output=True, text=True, check=True).stdout
    assert any((tmp_path / "numba").rglob("*.nbc")), "the first run did not write the kernel cache"
    cached = subprocess.run(args, env=env, capture_output=True, text=True, check=True).stdout
    assert len(fresh.strip()) == 64 and fresh == cached
