"""The breathing-crack integrator on systems with exact solutions (physics.md §5.5, T5.1, T5.2, T5.4),
and the compiled loop against the Python reference."""

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from simulate.transient import (
    BreathingSystem,
    HHTScheme,
    SwitchRule,
    breathing_transient,
    hermite_root,
)

W1, W2 = 2 * math.pi * 10, 2 * math.pi * 7  # k1 = ω1² for x > threshold, k2 = ω2² below
PERIOD = math.pi / W1 + math.pi / W2  # T5.1: 0.121429 s


def sdof(alpha=0.0):
    zero = np.zeros((1, 1))
    return BreathingSystem(np.eye(1), (np.array([[W2**2]]), np.array([[W1**2]])), (zero, zero),
                           HHTScheme(alpha))


def no_load(t):
    return np.zeros(1)


# ----------------------------------------------------------------------------- T5.1


def crossing_error(alpha, steps_per_period, periods=20):
    dt = PERIOD / steps_per_period
    r = breathing_transient(sdof(alpha), no_load, [0.0], [1.0], dt, periods * steps_per_period,
                            SwitchRule(np.array([1.0]), 0.0, 0.0))
    x, t = r.displacement[:, 0], r.time_s
    down = np.flatnonzero((x[:-1] > 0) & (x[1:] <= 0))
    # Sub-step crossing time from the cubic Hermite through the bracketing steps.
    v = r.velocity[:, 0]
    times = np.array([t[k] + dt * hermite_root(x[k], dt * v[k], x[k + 1], dt * v[k + 1]) for k in down])
    exact = math.pi / W1 + np.arange(times.size) * PERIOD
    return np.max(np.abs(times - exact)) / PERIOD


def test_t5_1_bilinear_period_and_frequency():
    assert PERIOD == pytest.approx(0.121429, abs=1e-6)
    assert 1 / PERIOD == pytest.approx(2 * 10 * 7 / 17, rel=1e-12)  # f_bl = 2 f1 f2/(f1 + f2)


@pytest.mark.parametrize("alpha,tolerance", [(0.0, 1e-4), (-0.3, 1.5e-4)])
def test_t5_1_bilinear_free_vibration_crossings(alpha, tolerance):
    coarse = crossing_error(alpha, 1000)
    fine = crossing_error(alpha, 2000)
    assert coarse <= tolerance
    assert 3.0 < coarse / fine < 5.0  # second order: about 4× per halving


def test_t5_1_amplitudes():
    dt = PERIOD / 2000
    r = breathing_transient(sdof(), no_load, [0.0], [1.0], dt, 2000 * 3, SwitchRule(np.array([1.0])))
    x = r.displacement[:, 0]
    assert x.max() == pytest.approx(1 / W1, rel=1e-4)
    assert -x.min() == pytest.approx(1 / W2, rel=1e-4)


# ----------------------------------------------------------------------------- T5.2


X_S = 0.3 / W1


def exact_force_jump(t_end):
    """Piecewise-harmonic exact solution: k1 above x_s, k2 below, x0 = 0, v0 = 1, m = 1."""
    t, x, v = 0.0, 0.0, 1.0
    while True:
        above = x > X_S or (x == X_S and v > 0)
        w = W1 if above else W2
        # Motion about the origin in this region: x = A cos(wτ) + B sin(wτ).
        a, b = x, v / w
        amp, phase = math.hypot(a, b), math.atan2(b, a)  # x = amp cos(wτ − phase)
        target = math.acos(max(-1.0, min(1.0, X_S / amp)))
        # Next τ > 0 with wτ − phase = ±target (mod 2π) at which x leaves the region.
        candidates = []
        for s in (target, -target):
            tau = ((s + phase) % (2 * math.pi)) / w
            if tau < 1e-12:
                tau += 2 * math.pi / w
            vel = -amp * w * math.sin(w * tau - phase)
            if (above and vel < 0) or (not above and vel > 0):
                candidates.append(tau)
        tau = min(candidates) if amp > X_S else math.inf
        if t + tau >= t_end:
            tau = t_end - t
            return (amp * math.cos(w * tau - phase), -amp * w * math.sin(w * tau - phase))
        t += tau
        x, v = X_S, -amp * w * math.sin(w * tau - phase)


def force_jump_error(dt, event_location, alpha=0.0):
    n = int(round(1.0 / dt))
    r = breathing_transient(sdof(alpha), no_load, [0.0], [1.0], dt, n,
                            SwitchRule(np.array([1.0]), X_S, 0.0), event_location=event_location)
    x, v = r.final[0][0], r.final[1][0]
    xe, ve = exact_force_jump(n * dt)
    return math.hypot((x - xe) * W1, v - ve)  # velocity units, v0 = 1


def test_t5_2_force_jump_converges_at_second_order_with_event_location():
    errors = [force_jump_error(1 / m, True) for m in (1000, 2000, 4000, 8000)]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 3.0), errors
    errors_hht = [force_jump_error(1 / m, True, -0.3) for m in (1000, 2000, 4000)]
    assert np.all(np.array(errors_hht[:-1]) / np.array(errors_hht[1:]) > 3.0), errors_hht


def test_t5_2_without_event_location_only_first_order():
    errors = [force_jump_error(1 / m, False) for m in (1000, 2000, 4000, 8000)]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios < 2.6), errors
    assert errors[-1] > 5 * force_jump_error(1 / 8000, True)


# ----------------------------------------------------------------------------- T5.4


def test_t5_4_energy_constant_between_switches_and_jumps_by_the_stiffness_change():
    rng = np.random.default_rng(3)
    n = 6
    a = rng.normal(size=(n, n))
    k_open = 400.0 * (a @ a.T + n * np.eye(n))
    c = rng.normal(size=(n, 2))
    k_closed = k_open + 2e4 * c @ c.T  # PSD change not aligned with g: the force jumps
    m = np.diag(rng.uniform(0.5, 2.0, n))
    zero = np.zeros((n, n))
    system = BreathingSystem(m, (k_closed, k_open), (zero, zero), HHTScheme(0.0))
    g = rng.normal(size=n)
    u0 = rng.normal(size=n) * 0.1
    r = breathing_transient(system, lambda t: np.zeros(n), u0, np.zeros(n), 1e-3, 4000,
                            SwitchRule(g, 0.0, 0.0))
    assert r.switch_times_s.size > 10
    stiff = np.where(r.state[:, None, None] == 1, k_open, k_closed)
    energy = 0.5 * np.einsum("ti,ij,tj->t", r.velocity, m, r.velocity) + \
        0.5 * np.einsum("ti,tij,tj->t", r.displacement, stiff, r.displacement)
    changed = np.flatnonzero(np.diff(r.state) != 0) + 1
    segments = np.split(np.arange(energy.size), changed)
    for seg in segments:
        assert np.ptp(energy[seg]) <= 1e-8 * energy.max()
    # Each jump equals ±½ u*ᵀ(K_a − K_b) u* at the located switch: a loss on opening.
    assert changed.size == r.switch_displacements.shape[0]
    for idx, u_star in zip(changed, r.switch_displacements):
        jump = 0.5 * u_star @ (k_closed - k_open) @ u_star
        expected = -jump if r.state[idx] == 1 else jump
        assert energy[idx] - energy[idx - 1] == pytest.approx(expected, rel=1e-6, abs=1e-9 * energy.max())


# ----------------------------------------------------------------------------- compiled path


def test_compiled_loop_matches_the_python_reference_on_the_crankshaft():
    from simulate.assembly import Crack
    from simulate.crankshaft import load_crankshaft
    from simulate.engine import load_engine
    from simulate.loads import OperatingPoint
    from simulate.simulation import SolverSettings, prepare, time_grid

    data = Path(__file__).resolve().parents[2] / "data"
    crank = load_crankshaft(data / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(data / "engines" / "paper_engine.toml")
    point, settings = OperatingPoint(1500.0), SolverSettings()
    run = prepare(crank, engine, point, Crack(16, 0.4), settings)
    dt, per_cycle = time_grid(point, settings)
    n = per_cycle // 2  # half a cycle holds several switches
    outputs = np.array(list(run.output_dofs.values()))
    results = [breathing_transient(run.system, run.load, run.u0, np.zeros_like(run.u0), dt, n,
                                   run.switch, outputs=outputs, compiled=flag) for flag in (True, False)]
    fast, ref = results
    assert fast.switch_times_s.size == ref.switch_times_s.size >= 2
    assert np.allclose(fast.switch_times_s, ref.switch_times_s, rtol=0, atol=1e-9 * dt)
    scale = np.abs(ref.acceleration).max(axis=0)
    assert np.all(np.abs(fast.acceleration - ref.acceleration).max(axis=0) < 1e-8 * scale)


def test_banded_kernels_against_dense_algebra():
    from simulate import kernels
    from simulate.transient import _Banded, row_band

    rng = np.random.default_rng(0)
    n, w = 40, 5
    dense = np.zeros((n, n))
    for k in range(w + 1):
        d = rng.normal(size=n - k)
        dense += np.diag(d, -k) + (np.diag(d, k) if k else 0)
    dense += n * np.eye(n)  # diagonally dominant: SPD
    a = sp.csr_matrix(dense)
    b = rng.normal(size=n)
    fac = _Banded(a, w)
    work = np.zeros(n + 2 * w)
    kernels.band_cholesky_solve(fac.rows, fac.cols, fac.inv_diag, b, work)
    assert np.allclose(work[w:w + n], np.linalg.solve(dense, b), rtol=1e-12, atol=1e-12)
    x, y = rng.normal(size=n), rng.normal(size=n)
    pad = lambda z: np.concatenate([np.zeros(w), z, np.zeros(w)])  # noqa: E731
    out = np.zeros(n)
    kernels.band_matvec2(row_band(a, w), pad(x), row_band(2 * a, w), pad(y), out)
    assert np.allclose(out, dense @ x + 2 * dense @ y, rtol=1e-12, atol=1e-12)


def test_an_indefinite_effective_matrix_is_a_solver_error_not_a_traceback():
    # What an open state with negative stiffness gave before its crack option pair was refused
    # (the paper's crack model on the intact web): one line, exit status 1 from the CLI.
    from simulate.errors import SolverError
    from simulate.transient import _Banded

    indefinite = sp.csr_matrix(np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 1.0], [0.0, 1.0, -3.0]]))
    with pytest.raises(SolverError, match="not positive definite .*row 3"):
        _Banded(indefinite, 1)
    assert _Banded(sp.csr_matrix(np.diag([1.0, 2.0, 3.0])), 1).solve(np.ones(3)) == pytest.approx([1, 0.5, 1 / 3])
