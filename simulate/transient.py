"""Reference transient solver for a piecewise-linear (breathing-crack) system (physics.md §5).

M ü + D(s) u̇ + K(s) u = F(t), with s ∈ {a (closed), b (open)} switched by the sign of
g(u) = gᵀu − offset (§5.1). Time integration is HHT-α in acceleration form (D24; α = 0 is the
average-acceleration Newmark rule), with both states' effective matrices prefactorised by banded
Cholesky, switch times located on the cubic Hermite interpolant of g, sub-steps to the event, and
a hysteresis band against chatter (§5.3–5.4). The solver takes matrices, a load function and a
switching rule — no model object — so the same code runs the SDOF checks and the crankshaft.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.linalg.lapack import dpbtrf, dpbtrs

from .errors import SolverError

CLOSED, OPEN = 0, 1


@dataclass(frozen=True)
class HHTScheme:
    """Hilber–Hughes–Taylor α-method; β = (1−α)²/4, γ = (1−2α)/2; ρ∞ = (1+α)/(1−α) (§5.3)."""

    alpha: float = -0.3

    def __post_init__(self):
        if not -1.0 / 3.0 <= self.alpha <= 0.0:
            raise ValueError(f"HHT alpha = {self.alpha}: must be in [-1/3, 0]")

    @property
    def beta(self) -> float:
        return (1.0 - self.alpha) ** 2 / 4.0

    @property
    def gamma(self) -> float:
        return (1.0 - 2.0 * self.alpha) / 2.0


@dataclass(frozen=True, eq=False)
class SwitchRule:
    """Crack state from g(u) = vector·u − offset: open (b) for g ≥ 0, closed (a) below (§5.1).

    ``hysteresis`` ε: switch a→b only once g > ε and b→a once g < −ε (§5.4).
    """

    vector: np.ndarray
    offset: float = 0.0
    hysteresis: float = 1e-12


@dataclass(frozen=True, eq=False)
class TransientResult:
    time_s: np.ndarray  # (n_records,)
    displacement: np.ndarray  # (n_records, n_outputs)
    velocity: np.ndarray
    acceleration: np.ndarray
    state: np.ndarray  # crack state after each recorded step
    switch_times_s: np.ndarray
    switch_displacements: np.ndarray  # (n_switches, n_outputs): u at each located switch
    final: tuple[np.ndarray, np.ndarray, np.ndarray, int] = field(repr=False)  # (u, v, a, state)


def lower_band(matrix: sp.spmatrix, bandwidth: int) -> np.ndarray:
    """LAPACK lower band storage of a symmetric matrix: ab[k, j] = A[j+k, j]."""
    coo = sp.tril(matrix, format="coo")
    ab = np.zeros((bandwidth + 1, matrix.shape[0]))
    np.add.at(ab, (coo.row - coo.col, coo.col), coo.data)
    return ab


def row_band(matrix: sp.spmatrix, bandwidth: int) -> np.ndarray:
    """Row band storage: rows[i, c] = A[i, i − w + c], c = 0..2w (zero outside the matrix)."""
    coo = sp.coo_matrix(matrix)
    rows = np.zeros((matrix.shape[0], 2 * bandwidth + 1))
    np.add.at(rows, (coo.row, coo.col - coo.row + bandwidth), coo.data)
    return rows


class _Banded:
    """Lower banded Cholesky of an SPD matrix, with LAPACK called directly (low overhead).

    ``matrix`` is sparse, or already in lower band storage (an ndarray of shape (bw + 1, n)).
    """

    def __init__(self, matrix, bandwidth: int):
        band = matrix if isinstance(matrix, np.ndarray) else lower_band(matrix, bandwidth)
        factor, info = dpbtrf(band, lower=1)
        if info != 0:  # a one-line solver failure, never numpy's traceback (M, K(s), D(s) must be ≥ 0)
            raise SolverError(f"the reference solver's effective matrix is not positive definite "
                              f"(banded Cholesky stopped at row {info}): a stiffness or damping below zero?")
        self.factor = factor
        # The same factor laid out for kernels.band_cholesky_solve.
        w, n = factor.shape[0] - 1, factor.shape[1]
        self.rows = np.zeros((n, w))
        self.cols = np.zeros((n, w))
        for k in range(1, w + 1):
            self.rows[k:, w - k] = factor[k, : n - k]  # L[i, i−k]
            self.cols[: n - k, k - 1] = factor[k, : n - k]  # L[j+k, j]
        self.inv_diag = 1.0 / factor[0]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        x, info = dpbtrs(self.factor, rhs, lower=1)
        if info != 0:
            raise SolverError(f"the reference solver's banded solve failed (dpbtrs info {info})")
        return x


def lower_bandwidth(*matrices: sp.spmatrix) -> int:
    bw = 0
    for m in matrices:
        coo = sp.coo_matrix(m)
        if coo.nnz:
            bw = max(bw, int(np.max(np.abs(coo.row - coo.col))))
    return bw


def hermite_root(g0: float, d0: float, g1: float, d1: float, target: float = 0.0) -> float:
    """τ ∈ (0, 1) where the cubic Hermite through (g0, d0, g1, d1) reaches ``target``.

    d0, d1 are the end slopes times the step (Δt·ġ). Newton from the linear estimate, ≤ 4 steps;
    the linear estimate when Newton leaves (0, 1) (§5.3).
    """
    a0, a1 = g0 - target, g1 - target
    linear = a0 / (a0 - a1) if a0 != a1 else 0.5
    tau = linear
    for _ in range(4):
        t2, t3 = tau * tau, tau * tau * tau
        h = (2 * t3 - 3 * t2 + 1) * a0 + (t3 - 2 * t2 + tau) * d0 + (-2 * t3 + 3 * t2) * a1 + (t3 - t2) * d1
        dh = (6 * t2 - 6 * tau) * a0 + (3 * t2 - 4 * tau + 1) * d0 + (-6 * t2 + 6 * tau) * a1 + (3 * t2 - 2 * tau) * d1
        if dh == 0.0:
            break
        tau -= h / dh
    if not 0.0 < tau < 1.0:
        tau = min(max(linear, 1e-9), 1.0 - 1e-9)
    return tau


class BreathingSystem:
    """Matrices of both crack states with their prefactorised effective matrices for a step h."""

    def __init__(self, mass, stiffness: tuple, damping: tuple, scheme: HHTScheme = HHTScheme()):
        self.mass = sp.csr_matrix(mass)
        self.stiffness = tuple(sp.csr_matrix(k) for k in stiffness)
        self.damping = tuple(sp.csr_matrix(d) for d in damping)
        self.scheme = scheme
        self.bandwidth = lower_bandwidth(self.mass, *self.stiffness, *self.damping)
        # One product [K_s D_s]·[x; y] per step: K_s x + D_s y.
        self.kd = tuple(sp.hstack([k, d], format="csr") for k, d in zip(self.stiffness, self.damping))
        self._mass_factor = _Banded(self.mass, self.bandwidth)
        self._factors: dict[tuple[int, float], _Banded] = {}
        # Lower bands of M, D_s, K_s: an event's sub-step factor is then a few vector operations
        # plus one dpbtrf (a busy chattering run locates thousands of events).
        self._bands = (lower_band(self.mass, self.bandwidth),
                       tuple(lower_band(d, self.bandwidth) for d in self.damping),
                       tuple(lower_band(k, self.bandwidth) for k in self.stiffness))

    def effective(self, state: int, h: float) -> _Banded:
        """S_s(h) = M + (1+α)γh D_s + (1+α)βh² K_s, cached per (state, h)."""
        key = (state, h)
        if key not in self._factors:
            a, b, g = self.scheme.alpha, self.scheme.beta, self.scheme.gamma
            m_band, d_bands, k_bands = self._bands
            band = m_band + (1 + a) * g * h * d_bands[state] + (1 + a) * b * h * h * k_bands[state]
            if len(self._factors) > 8:  # sub-step factors are used once: keep the cache small
                self._factors = {k: v for k, v in self._factors.items() if k[1] == h}
            self._factors[key] = _Banded(band, self.bandwidth)
        return self._factors[key]

    def acceleration(self, state: int, u, v, f) -> np.ndarray:
        """a = M⁻¹ (F − D_s v − K_s u): the equation of motion at one instant."""
        return self._mass_factor.solve(f - self.kd[state] @ np.concatenate([u, v]))

    def step(self, state: int, u, v, a, f0, f1, h: float):
        """One HHT-α step of length h from (u, v, a) with loads F(t) = f0, F(t + h) = f1."""
        al, be, ga = self.scheme.alpha, self.scheme.beta, self.scheme.gamma
        up = u + h * v + (h * h * (0.5 - be)) * a
        vp = v + (h * (1.0 - ga)) * a
        combined = np.concatenate([(1 + al) * up - al * u, (1 + al) * vp - al * v])
        rhs = (1 + al) * f1 - al * f0 - self.kd[state] @ combined
        a1 = self.effective(state, h).solve(rhs)
        return up + (be * h * h) * a1, vp + (ga * h) * a1, a1


class _Switching:
    """The switching rule bound to its sparse selection (g has a handful of non-zeros)."""

    def __init__(self, switch: SwitchRule):
        vec = np.asarray(switch.vector, float)
        self.idx = np.flatnonzero(vec)
        self.val = vec[self.idx]
        self.offset, self.eps = float(switch.offset), float(switch.hysteresis)

    def g(self, x) -> float:
        return float(self.val @ x[self.idx]) - self.offset

    def rate(self, v) -> float:
        return float(self.val @ v[self.idx])

    def next_state(self, state: int, g1: float) -> int:
        if state == CLOSED and g1 > self.eps:
            return OPEN
        if state == OPEN and g1 < -self.eps:
            return CLOSED
        return state


def _advance(system: BreathingSystem, load, sw: _Switching | None, state: int, u, v, a, f0,
             t0: float, dt: float, event_location: bool):
    """One step t0 → t0 + dt with switch detection, event location and sub-steps (§5.3).

    Returns (u1, v1, a1, f1, state, None) or, when it switched, (…, (time, u at the switch)).
    """
    f1 = load(t0 + dt)
    u1, v1, a1 = system.step(state, u, v, a, f0, f1, dt)
    if sw is None:
        return u1, v1, a1, f1, state, None
    g1 = sw.g(u1)
    new = sw.next_state(state, g1)
    if new == state:
        return u1, v1, a1, f1, state, None
    if not event_location:
        return u1, v1, a1, f1, new, (t0 + dt, u1)
    target = sw.eps if new == OPEN else -sw.eps
    tau = hermite_root(sw.g(u), dt * sw.rate(v), g1, dt * sw.rate(v1), target)
    ts = t0 + tau * dt
    fs = load(ts)  # the Fourier series is evaluated exactly at the event
    us, vs, _ = system.step(state, u, v, a, f0, fs, tau * dt)
    as_ = system.acceleration(new, us, vs, fs)  # the acceleration jumps with the stiffness
    u1, v1, a1 = system.step(new, us, vs, as_, fs, f1, (1.0 - tau) * dt)
    return u1, v1, a1, f1, new, (ts, us)  # at most one switch per step (§5.4)


def breathing_transient(system: BreathingSystem, load: Callable[[float], np.ndarray], u0, v0,
                        dt: float, n_steps: int, switch: SwitchRule | None = None,
                        outputs: np.ndarray | None = None, record_from: int = 0,
                        event_location: bool = True, initial_state: int | None = None,
                        progress: Callable[[int], None] | None = None,
                        compiled: bool | None = None) -> TransientResult:
    """Integrate n_steps of size dt; record u, v, a at ``outputs`` for steps ≥ ``record_from``.

    Without ``switch`` the system stays in the closed state (a linear run). ``progress`` is called
    with the number of steps done, about every 1000 steps. ``compiled`` runs the steps between
    events in the numba kernel (default: when ``load`` is a harmonic series with ``static``,
    ``dofs``, ``coefficients`` and ``omega_rad_s``); ``False`` is the pure-Python reference.
    """
    u = np.array(u0, float)
    v = np.array(v0, float)
    n_dof = u.size
    out = np.arange(n_dof) if outputs is None else np.asarray(outputs, int)
    sw = None if switch is None else _Switching(switch)
    if initial_state is not None:
        state = initial_state
    elif sw is None:
        state = CLOSED
    else:
        state = OPEN if sw.g(u) >= 0.0 else CLOSED
    f0 = load(0.0)
    a = system.acceleration(state, u, v, f0)

    n_rec = max(n_steps - record_from, 0)
    rec_u = np.empty((n_rec, out.size))
    rec_v = np.empty_like(rec_u)
    rec_a = np.empty_like(rec_u)
    rec_s = np.empty(n_rec, np.int8)
    switches: list[float] = []
    switch_u: list[np.ndarray] = []

    def record(n):
        if n >= record_from:
            k = n - record_from
            rec_u[k], rec_v[k], rec_a[k], rec_s[k] = u[out], v[out], a[out], state

    is_harmonic = all(hasattr(load, name) for name in ("static", "dofs", "coefficients", "omega_rad_s"))
    if compiled is None:
        compiled = is_harmonic
    if compiled and not is_harmonic:
        raise ValueError("the compiled loop needs a harmonic-series load")

    n = 0
    if compiled:
        from . import kernels

        sc = system.scheme
        bands = [row_band(m, system.bandwidth) for m in
                 (system.stiffness[0], system.damping[0], system.stiffness[1], system.damping[1])]
        fac = [system.effective(CLOSED, dt), system.effective(OPEN, dt)]
        factors = [x for f in fac for x in (f.rows, f.cols, f.inv_diag)]
        f0c = np.array(f0, float)
        coef = np.ascontiguousarray(load.coefficients)
        args_load = (float(load.omega_rad_s), np.asarray(load.static, float),
                     np.asarray(load.dofs, np.int64), np.ascontiguousarray(coef.real),
                     np.ascontiguousarray(coef.imag))
        args_g = ((sw.idx.astype(np.int64), sw.val, sw.offset, sw.eps, True) if sw is not None
                  else (np.zeros(0, np.int64), np.zeros(0), 0.0, 0.0, False))
        chunk = 20000
        while n < n_steps:
            stop = min(n + chunk, n_steps)
            m = kernels.hht_segment(
                n, stop, dt, sc.alpha, sc.beta, sc.gamma, state, u, v, a, f0c,
                *bands, *factors,
                *args_load, *args_g, out.astype(np.int64), record_from, rec_u, rec_v, rec_a, rec_s)
            if m < stop:  # step m switches: the reference code handles the event
                u, v, a, f0c, state, event = _advance(system, load, sw, state, u, v, a, f0c,
                                                      m * dt, dt, event_location)
                u, v, a, f0c = (np.ascontiguousarray(x) for x in (u, v, a, f0c))
                switches.append(event[0])
                switch_u.append(event[1][out])
                record(m)
                m += 1
            n = m
            if progress is not None and n == stop:  # once per completed chunk, not per event
                progress(n)
    else:
        for n in range(n_steps):
            u, v, a, f0, state, event = _advance(system, load, sw, state, u, v, a, f0, n * dt, dt,
                                                 event_location)
            if event is not None:
                switches.append(event[0])
                switch_u.append(event[1][out])
            record(n)
            if progress is not None and (n + 1) % 1000 == 0:
                progress(n + 1)
    times = (np.arange(record_from, n_steps) + 1) * dt
    return TransientResult(times, rec_u, rec_v, rec_a, rec_s, np.array(switches),
                           np.array(switch_u).reshape(len(switches), out.size), (u, v, a, state))


def static_initial_state(stiffness, mass, force: np.ndarray, rigid_modes: np.ndarray) -> np.ndarray:
    """u with K u = F − M Φ Φᵀ F and Φᵀ M u = 0 (rigid modes Φ, M-orthonormal, removed; D21)."""
    k = stiffness.toarray() if sp.issparse(stiffness) else np.asarray(stiffness)
    m_phi = mass @ rigid_modes
    augmented = k + m_phi @ m_phi.T
    f = force - m_phi @ (rigid_modes.T @ force)
    return sla.solve(augmented, f, assume_a="sym")
