"""Fast breathing-crack solver: exact piecewise propagation in a reduced modal basis (issue 5).

The reference (:mod:`simulate.transient`) integrates the full model with HHT-α. Here, per
crankshaft and crack (the set-up, :func:`prepare_fast_model`; cases that differ only in their
operating point share it through a :class:`FastModelCache`) and then per operating point:

1. **Reduction.** Closed-state modes up to ``cutoff_hz`` plus static-correction (residual
   flexibility) vectors for everything the truncated modes would otherwise answer quasi-statically:
   the range of the crack's stiffness change K_b − K_a (rank ≤ 6, on the crack element's dofs),
   the directions every engine load lies in whatever the operating point
   (:func:`simulate.loads.load_directions`: pin forces, centrifugal load, load torque) and the
   switching vector g. One Rayleigh–Ritz solve makes the basis Ψ M-orthonormal; the rigid-body
   modes (rotation about X, axial translation with bearings) are kept apart: the crack and the
   bearings do not see them.
   In Ψ both crack states are exact projections, K_b = K_a + (rank ≤ 6).
2. **Exact propagation.** Each state s is the first-order system ż = A_s z + B f(t) with
   z = (q, q̇); A_s = V_s Λ_s V_s⁻¹ is part of the set-up (:func:`state_eigen`). With the load's
   half-order series (per operating point, :func:`state_space`), its periodic particular
   solution is known in closed form (one division per mode and harmonic), and between crack
   switches the departure from it evolves as h(t) = e^{Λ_s (t − t₀)} h(t₀): no time-step error at
   all. Switch times are located on the exact g(t) (Newton in a bracket); at a switch the state
   is carried over exactly, z is continuous.
3. **Fast start.** The run starts on the closed state's periodic steady state (frequency domain),
   then steps whole engine cycles until the steady-state check of physics.md §7 passes; the
   cycles used are reported.

Channel signals are sampled on the same uniform grid the switch detection uses (a whole number of
samples per cycle, at most ``check_step_s`` apart), and analysed exactly as the reference's:
:func:`simulate.spectra.order_spectrum`, crack index, fixed-frame transform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit

from .errors import InputError
from .spectra import CHANNELS, PAPER_IN_BAND, crack_index, fixed_frame_bending, steady_state_error

# Output rows: accelerations of the torsion and axial channels, (u, v, a) of the bending node.
OUTPUT_ROWS = ("torsion_a", "axial_a", "y_u", "y_v", "y_a", "z_u", "z_v", "z_a")
CLOSED, OPEN = 0, 1
STEADY_SAMPLES = 512  # samples per cycle compared by the steady-state check while settling
MAX_SWITCHES_PER_STEP = 100000  # beyond this the switching is Zeno-like: the run stops with an error


@dataclass(frozen=True)
class FastSettings:
    """Reduction, switch-detection grid and cycle control of the fast solver.

    cutoff_hz          closed-state modes kept (the rest enter through static corrections)
    check_step_s       largest spacing of the switch-detection and sampling grid: two crossings
                       inside one step leave no sign change on it. On the webs that chatter the 10 µs
                       grid alone misses some (3,000 rpm, web 5 a/h 0.2: 246 switches a cycle against
                       270), which moves the worst axial line by up to 3.6% of the exact solution and
                       R_c by ≤ 0.5%; the pair probe below finds them (as a 2.5 µs grid does)
    pair_band_relative  a step whose ends both lie within this fraction of max|g| of the band edge,
                       and whose chord lies within dt²/8 · a bound on |g̈| of it, is probed for two
                       switches inside it (the quintic on g, ġ, g̈ at the ends, confirmed on g): on
                       the 10 µs grid the same switches and lines (to 1e-9) as a 0.625 µs grid, for a
                       few percent of CPU (benchmarks/fast_vs_reference.py, bench_solvers.py; 0.005
                       already suffices on web 5 at 3,000 rpm). 0: off, the solver before 2026-12-24
                       and every dataset protocol that does not ask for it (solver.pair_band_relative)
    max_cycles         give up (``steady`` False) after this many engine cycles
    analysed_cycles    cycles analysed once steady (the response is then cycle-periodic)
    steady_tolerance   physics.md §7: RMS change between the last two cycles over the RMS
    hysteresis_relative  ε_g / max|g| of the closed-state steady state (§5.4, as the reference)
    """

    cutoff_hz: float = 20000.0
    check_step_s: float = 1e-5
    max_cycles: int = 40
    analysed_cycles: int = 2
    steady_tolerance: float = 1e-6
    hysteresis_relative: float = 1e-6
    pair_band_relative: float = 0.05

    def __post_init__(self):
        for name in ("cutoff_hz", "check_step_s", "steady_tolerance"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise InputError(f"fast solver {name} = {value}: must be a finite number > 0")
        if not (0.0 <= self.pair_band_relative <= 1.0):
            raise InputError(f"fast solver pair_band_relative = {self.pair_band_relative}: must lie in [0, 1]")
        if self.analysed_cycles < 1 or self.max_cycles < self.analysed_cycles + 1:
            raise InputError(f"fast solver analysed_cycles = {self.analysed_cycles}, max_cycles = "
                             f"{self.max_cycles}: need 1 ≤ analysed_cycles < max_cycles")


# ----------------------------------------------------------------------------- reduction


def _m_orthonormalize(vectors: np.ndarray, mass, against: np.ndarray, drop: float = 1e-8) -> np.ndarray:
    """Columns of ``vectors`` made M-orthonormal to ``against`` (M-orthonormal) and to each other.

    Block Gram–Schmidt twice against ``against``, then the symmetric orthonormalisation of what is
    left (eigenvectors of its M-Gram matrix), dropping directions below ``drop`` of their norm.
    """
    x = vectors / np.sqrt(np.maximum(np.einsum("ij,ij->j", vectors, mass @ vectors), 1e-300))
    m_against = mass @ against
    for sweep in range(2):  # the second sweep cleans the round-off the first one amplified
        for _ in range(2):
            x = x - against @ (m_against.T @ x)
        gram = x.T @ (mass @ x)
        w, u = np.linalg.eigh(0.5 * (gram + gram.T))
        keep = w > (drop**2 if sweep == 0 else 0.5)
        x = x @ (u[:, keep] / np.sqrt(w[keep]))
    return x


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """Ritz basis and the reduced matrices of both crack states."""

    basis: np.ndarray  # Ψ (n_dof, r), M-orthonormal, elastic
    rigid: np.ndarray  # Φ_r (n_dof, n_rigid), M-orthonormal
    stiffness: tuple[np.ndarray, np.ndarray]  # Ψᵀ K_s Ψ
    damping: tuple[np.ndarray, np.ndarray]  # Ψᵀ D_s Ψ
    rigid_damping: np.ndarray  # Φ_rᵀ D Φ_r (the same in both states)
    n_modes: int  # closed-state modes among the r vectors (the rest are static corrections)


def closed_modes(stiffness, mass, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of (K_a, M) up to ``cutoff_hz`` (rigid modes included), M-orthonormal."""
    k = stiffness.toarray() if sp.issparse(stiffness) else np.asarray(stiffness)
    m = mass.toarray() if sp.issparse(mass) else np.asarray(mass)
    return sla.eigh(k, m, subset_by_value=(-np.inf, (2 * math.pi * cutoff_hz) ** 2))


def load_pattern_directions(load) -> np.ndarray:
    """Directions spanning one load's spatial patterns and its static part (n_dof, k): what the
    reduction needs when nothing more is known of the load (matrix-level use). A crankshaft's
    engine load has a span valid at every operating point, :func:`simulate.loads.load_directions`."""
    n = load.static.size
    patterns = np.zeros((n, 2 * load.coefficients.shape[1]))
    patterns[load.dofs] = np.hstack([load.coefficients.real, load.coefficients.imag])
    u, s, _ = np.linalg.svd(patterns[load.dofs], full_matrices=False)
    dirs = np.zeros((n, int(np.sum(s > 1e-12 * s.max())) + 1))
    dirs[load.dofs, :-1] = u[:, : dirs.shape[1] - 1]
    dirs[:, -1] = load.static
    return dirs


def reduce_model(mass, stiffness: tuple, damping: tuple, load_dirs: np.ndarray, switch_vector: np.ndarray | None,
                 rigid: np.ndarray, cutoff_hz: float, dashpots=None, modes=None) -> ReducedModel:
    """Closed-state modes ≤ cutoff + static corrections (crack, the load's directions
    ``load_dirs`` (n_dof, k), g, the dofs of non-proportional ``dashpots``), Ritz-solved."""
    m = sp.csr_matrix(mass)
    k_a, k_b = (sp.csr_matrix(k) for k in stiffness)
    n = m.shape[0]
    lam, phi = closed_modes(k_a, m, cutoff_hz) if modes is None else modes
    elastic = lam > (2 * math.pi * 1.0) ** 2
    phi = phi[:, elastic]
    # Right-hand sides whose quasi-static answer the truncated modes must not lose.
    delta = (k_b - k_a).tocsc()
    cols = np.unique(delta.nonzero()[1])
    rhs = []
    if cols.size:
        block = delta[:, cols].toarray()
        u, s, _ = np.linalg.svd(block, full_matrices=False)
        rhs.append(u[:, s > 1e-10 * s.max()] if s.size and s.max() > 0 else np.zeros((n, 0)))
    rhs.append(np.asarray(load_dirs, float))
    # Non-proportional damping (the bearing dashpots) loads its dofs with D u̇: corrections there too.
    if dashpots is not None and sp.csr_matrix(dashpots).nnz:
        dash_cols = np.unique(sp.csr_matrix(dashpots).nonzero()[1])
        rhs.append(np.eye(n)[:, dash_cols])
    if switch_vector is not None:
        rhs.append(np.asarray(switch_vector, float)[:, None])
    rhs = np.hstack(rhs)
    # (K_a + σM) is SPD despite the rigid modes. The right-hand sides lose their rigid-body part
    # first (F − MΦ_rΦ_rᵀF): left in, it would come back divided by σ and drown the elastic answer.
    rhs = rhs - m @ (rigid @ (rigid.T @ rhs))
    sigma = (2 * math.pi * 1.0) ** 2
    solve = spla.splu((k_a + sigma * m).tocsc())
    static = solve.solve(rhs)
    corrections = _m_orthonormalize(static, m, np.hstack([rigid, phi]))
    basis0 = np.hstack([phi, corrections])
    k_r = basis0.T @ (k_a @ basis0)
    lam_r, q = np.linalg.eigh(0.5 * (k_r + k_r.T))
    basis = basis0 @ q
    d_a, d_b = (sp.csr_matrix(d) for d in damping)
    red_k = tuple(0.5 * (x + x.T) for x in (basis.T @ (k @ basis) for k in (k_a, k_b)))
    red_d = tuple(0.5 * (x + x.T) for x in (basis.T @ (d @ basis) for d in (d_a, d_b)))
    coupling = rigid.T @ (d_a @ basis)
    scale = max(float(np.abs(red_d[0]).max()), 1e-300)
    if rigid.size and np.abs(coupling).max() > 1e-8 * scale:
        from .errors import SolverError

        raise SolverError("damping couples the rigid-body modes to the elastic ones; the fast solver "
                          "assumes they are uncoupled (bearing dashpots on the shaft axis)")
    return ReducedModel(basis, rigid, red_k, red_d, rigid.T @ (d_a @ rigid), int(phi.shape[1]))


# ----------------------------------------------------------------------------- per-state spectra


@dataclass(frozen=True, eq=False)
class StateSpace:
    """Both states in their eigencoordinates, with their periodic particular solutions.

    A real state z = V h has h_p(j) = conj(h_j) for each conjugate pair of eigenvalues, so only
    one of each pair is carried (Im λ > 0, and the real eigenvalues): m ≈ r coordinates per state
    instead of 2r, padded with inert ones (h ≡ 0) to the larger state's count. A real output is then
    y = Re Σ_j w_j c_j h_j with w_j = 2 for a pair, 1 for a real eigenvalue.
    """

    lam: np.ndarray  # (2, m) eigenvalues carried (padding: −1)
    g_row: np.ndarray  # (2, m) w_j × g in eigencoordinates
    out_rows: np.ndarray  # (2, n_out, m) w_j × output rows
    pair: np.ndarray  # (2, m) 1 where the coordinate stands for a conjugate pair (w_j = 1 + pair_j)
    transfer: np.ndarray  # (2, 2m, 2m) real: [Re h; Im h] of s → of 1 − s
    jump: np.ndarray  # (2, 2m, 2(N+1)) real: [Re; Im] of the jump = this × [cos nΩ₁t; sin nΩ₁t]
    g_hat: np.ndarray  # (2, N+1) particular g (n = 0 static)
    out_hat: np.ndarray  # (2, n_out, N+1) particular outputs incl. the rigid-body part
    omega_half: float  # Ω_1 = ω/2


def _output_matrix(n_dof: int, output_dofs: dict) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Selection rows of the output dofs and (row, derivative order) of each OUTPUT_ROWS entry."""
    dofs = [output_dofs["torsion"], output_dofs["axial"], output_dofs["bending_y"], output_dofs["bending_z"]]
    spec = [(0, 2), (1, 2), (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2)]
    return np.array(dofs), spec


def _conjugate_pairs(ev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices carried (one of each conjugate pair, Im > 0, and every real eigenvalue) and, for
    each index of ``ev``, its conjugate partner's (itself for a real one).

    LAPACK's real eigensolver returns each pair consecutively, Im > 0 first, as exact conjugates
    (eigenvectors too): that is what makes h_p(j) = conj(h_j) exact for a real state."""
    partner = np.arange(ev.size)
    first = np.flatnonzero(ev.imag > 0.0)
    if first.size and (first[-1] + 1 >= ev.size or np.any(ev[first + 1] != np.conj(ev[first]))):
        from .errors import SolverError

        raise SolverError("fast solver: the eigenvalues of a reduced crack state are not in conjugate pairs")
    partner[first], partner[first + 1] = first + 1, first
    return np.flatnonzero(ev.imag >= 0.0), partner


@dataclass(frozen=True, eq=False)
class StateEigen:
    """The part of :class:`StateSpace` that does not depend on the load: both states'
    eigendecompositions, output and g rows, and the carry-over matrices of a switch."""

    lam: tuple  # per state: every eigenvalue (2r,)
    vec: tuple  # per state: V (2r, 2r)
    vinv: tuple  # per state: V⁻¹
    g_row: tuple  # per state: g in eigencoordinates (2r,)
    out_hat_rows: tuple  # per state: (n_out, 2r) rows that turn ŵ into particular outputs
    kept: tuple  # per state: the coordinates carried
    partner: tuple  # per state: each index's conjugate partner
    t_full: tuple  # per state s: V_{1−s}⁻¹ V_s (None for a linear run)
    carried: tuple  # (lam_h, g_h, rows_h, pair, transfer) as StateSpace holds them
    spec: list  # (row of out_sel, derivative order) of each OUTPUT_ROWS entry
    out_sel: np.ndarray  # the output dofs

    @property
    def switching(self) -> bool:
        """Two states (a crack that can open); False: the linear run, one state."""
        return self.t_full[CLOSED] is not None


def state_eigen(reduced: ReducedModel, switch_vector, output_dofs: dict) -> StateEigen:
    """Both crack states in their eigencoordinates (the load-independent half of :func:`state_space`)."""
    psi, r = reduced.basis, reduced.basis.shape[1]
    g_q = psi.T @ switch_vector if switch_vector is not None else np.zeros(r)
    sel, spec = _output_matrix(psi.shape[0], output_dofs)
    c_q = psi[sel]  # (4, r)
    lam, g_row, out_rows, vinv_all, vec_all, out_hat_rows = [], [], [], [], [], []
    for s in (CLOSED, OPEN):
        if s == OPEN and switch_vector is None:  # linear run: the open state is the closed one
            for values in (lam, vinv_all, vec_all, g_row, out_rows, out_hat_rows):
                values.append(values[0])
            break
        a = np.block([[np.zeros((r, r)), np.eye(r)], [-reduced.stiffness[s], -reduced.damping[s]]])
        ev, vec = sla.eig(a)
        vinv = np.linalg.inv(vec)
        if not np.all(ev.real < 0):
            from .errors import SolverError

            raise SolverError("a reduced crack state is not asymptotically stable (an undamped elastic "
                              "mode): the fast solver needs damping on every elastic mode")
        lam.append(ev)
        vinv_all.append(vinv)
        vec_all.append(vec)
        g_row.append(g_q @ vec[:r])
        rows, hat_rows = [], []
        for row, order in spec:
            c = c_q[row]
            if order == 0:
                rows.append(c @ vec[:r])
            elif order == 1:
                rows.append(c @ vec[r:])
            else:  # q̈ = (A z)_lower + f: homogeneous part V Λ, forced part added in out_hat
                rows.append(c @ (vec[r:] * ev[None, :]))
            hat_rows.append(rows[-1] if order < 2 else c @ vec[r:])  # the forced part: iΩ v̂
        out_rows.append(np.array(rows))
        out_hat_rows.append(np.array(hat_rows))
    # The coordinates carried, padded to one count m for both states.
    kept, partner = zip(*(_conjugate_pairs(ev) for ev in lam))
    m = max(k.size for k in kept)
    n_out = len(spec)
    lam_h = np.full((2, m), -1.0 + 0j)
    g_h = np.zeros((2, m), complex)
    rows_h = np.zeros((2, n_out, m), complex)
    pair = np.zeros((2, m))
    for s in (CLOSED, OPEN):
        k = kept[s]
        is_pair = lam[s][k].imag > 0.0
        weight = np.where(is_pair, 2.0, 1.0)
        lam_h[s, : k.size] = lam[s][k]
        g_h[s, : k.size] = weight * g_row[s][k]
        rows_h[s, :, : k.size] = weight * out_rows[s][:, k]
        pair[s, : k.size] = is_pair
    # A switch s → 1 − s carries z over (h' = V'⁻¹ V h: over every index j of the full list,
    # h_j = conj(h_partner(j)), so in the carried ones h' = P Re h + Q Im h).
    transfer = np.zeros((2, 2 * m, 2 * m))
    t_all = [None, None]
    for s in (CLOSED, OPEN):
        new = 1 - s
        k_old, k_new = kept[s], kept[new]
        if switch_vector is None:  # one state: carrying it over is the identity
            transfer[s] = np.eye(2 * m)
            continue
        t_full = vinv_all[new] @ vec_all[s]  # (2r, 2r)
        t_all[s] = t_full
        rows_t = t_full[k_new]
        mate = rows_t[:, partner[s][k_old]]
        old_pair = (lam[s][k_old].imag > 0.0)[None, :]
        p_mat = rows_t[:, k_old] + np.where(old_pair, mate, 0.0)
        q_mat = np.where(old_pair, 1j * (rows_t[:, k_old] - mate), 0.0)  # a real h has Im h = 0
        real_new = (lam[new][k_new].imag == 0.0)[:, None]  # their h stays real: Im rows exactly 0
        n1, n0 = k_new.size, k_old.size
        transfer[s, :n1, :n0], transfer[s, :n1, m: m + n0] = p_mat.real, q_mat.real
        transfer[s, m: m + n1, :n0] = np.where(real_new, 0.0, p_mat.imag)
        transfer[s, m: m + n1, m: m + n0] = np.where(real_new, 0.0, q_mat.imag)
    return StateEigen(tuple(lam), tuple(vec_all), tuple(vinv_all), tuple(g_row), tuple(out_hat_rows), kept,
                      partner, tuple(t_all), (lam_h, g_h, rows_h, pair, transfer), spec, sel)


def state_space(reduced: ReducedModel, eigen: StateEigen, load) -> StateSpace:
    """Both states with the periodic particular solutions of ``load`` (and the jumps they make at
    a switch), on the eigencoordinates of ``eigen`` (:func:`state_eigen` of ``reduced``)."""
    psi, r, spec = reduced.basis, reduced.basis.shape[1], eigen.spec
    n_h = load.coefficients.shape[1]
    omega_half = 0.5 * load.omega_rad_s
    big_omega = omega_half * np.arange(n_h + 1)
    # Load harmonics in Ψ: column n = 0 static, n ≥ 1 complex amplitudes (F = Re Σ F̂_n e^{iΩ_n t}).
    f_hat = np.zeros((r, n_h + 1), complex)
    f_hat[:, 0] = psi.T @ load.static
    f_hat[:, 1:] = psi[load.dofs].T @ load.coefficients
    linear = not eigen.switching
    w_hat = []
    for s in (CLOSED, OPEN):
        if s == OPEN and linear:
            w_hat.append(w_hat[0])
            break
        fw = eigen.vinv[s][:, r:] @ f_hat  # input matrix in eigencoordinates times the load, (2r, N+1)
        w_hat.append(fw / (1j * big_omega[None, :] - eigen.lam[s][:, None]))  # periodic particular solution
    # Particular outputs: from the state harmonics, with acceleration (iΩ)² q̂ = iΩ v̂ (exact).
    out_hat = np.zeros((2, len(spec), n_h + 1), complex)
    g_hat = np.zeros((2, n_h + 1), complex)
    for s in (CLOSED, OPEN):
        out_hat[s] = eigen.out_hat_rows[s] @ w_hat[s]
        for i, (_, order) in enumerate(spec):
            if order == 2:
                out_hat[s, i] *= 1j * big_omega
        g_hat[s] = eigen.g_row[s] @ w_hat[s]
    # Rigid-body part (the same in both states): q̈ + D_r q̇ = Φ_rᵀ F, periodic solution.
    if reduced.rigid.size:
        phi_r = reduced.rigid
        fr = np.zeros((phi_r.shape[1], n_h + 1), complex)
        fr[:, 0] = phi_r.T @ load.static
        fr[:, 1:] = phi_r[load.dofs].T @ load.coefficients
        qr = np.zeros_like(fr)
        w = big_omega[1:, None, None]
        systems = -w * w * np.eye(phi_r.shape[1]) + 1j * w * reduced.rigid_damping  # (N, n_r, n_r)
        qr[:, 1:] = np.linalg.solve(systems, fr[:, 1:].T[..., None])[..., 0].T
        cr = phi_r[eigen.out_sel]
        for i, (row, order) in enumerate(spec):
            out_hat[:, i] += cr[row] @ (qr * (1j * big_omega[None, :]) ** order)
    lam_h, g_h, rows_h, pair, transfer = eigen.carried
    m = lam_h.shape[1]
    # The jump of the particular solution at a switch s → 1 − s, in the new state's carried
    # coordinates: V'⁻¹ Re Σ_n Δẑ_n e^{iΩ_n t} = Σ_n A_n cos nΩ₁t + B_n sin nΩ₁t.
    jump = np.zeros((2, 2 * m, 2 * (n_h + 1)))
    for s in (CLOSED, OPEN):
        if linear:  # one state: nothing jumps
            continue
        new = 1 - s
        k_new = eigen.kept[new]
        d_full = (eigen.t_full[s] @ w_hat[s] - w_hat[new]).T  # V'⁻¹(V ŵ − V' ŵ'), (N+1, 2r), new coordinates
        d_mate = np.conj(d_full[:, eigen.partner[new][k_new]])
        a_mat = 0.5 * (d_full[:, k_new] + d_mate)  # (N+1, m_new)
        b_mat = 0.5j * (d_full[:, k_new] - d_mate)
        real_new = (eigen.lam[new][k_new].imag == 0.0)[:, None]  # their h stays real: Im rows exactly 0
        n1, nh = k_new.size, n_h + 1
        jump[s, :n1, :nh], jump[s, :n1, nh:] = a_mat.T.real, b_mat.T.real
        jump[s, m: m + n1, :nh] = np.where(real_new, 0.0, a_mat.T.imag)
        jump[s, m: m + n1, nh:] = np.where(real_new, 0.0, b_mat.T.imag)
    return StateSpace(lam_h, g_h, rows_h, pair, transfer, jump, g_hat, out_hat, omega_half)


def _on_grid(hat: np.ndarray, k: int) -> np.ndarray:
    """Re Σ_n hat[..., n] e^{2πi n j/k} at j = 0..k−1 (a periodic particular solution sampled)."""
    n_h = hat.shape[-1] - 1
    if n_h >= k // 2:
        raise ValueError("grid too coarse for the load's harmonics")
    # Re(ĥ_n e^{iθ}) = ½(ĥ_n e^{iθ} + conj): a real inverse transform of ĥ₀.real, ĥ_n/2 (n ≥ 1).
    half = np.zeros(hat.shape[:-1] + (k // 2 + 1,), complex)
    half[..., 0] = hat[..., 0].real
    half[..., 1: n_h + 1] = 0.5 * hat[..., 1:]
    return np.fft.irfft(half, n=k, axis=-1) * k


# ----------------------------------------------------------------------------- compiled cycle


# Compiled without fastmath: its reassociation made a process that compiles these kernels and one that
# loads them from numba's cache round differently (1e-11 on chattering webs after thousands of
# switches), which a resumed or --reuse'd dataset's bit-for-bit probe refuses. Cost: ≤ 6% (4a2ca90's
# README: web 7 7.16 → 7.57 s, the quiet cases −6…+2%).
@njit(cache=True)
def _series(coef, omega_half, t):
    """Σ_n coef[n] e^{iΩ_n t} (complex), n = 0..N, by phasor recurrence; and its t-derivative."""
    z = complex(math.cos(omega_half * t), math.sin(omega_half * t))
    p = complex(1.0, 0.0)
    s = complex(0.0, 0.0)
    d = complex(0.0, 0.0)
    for n in range(coef.size):
        s += coef[n] * p
        d += coef[n] * p * (1j * omega_half * n)
        p *= z
    return s, d


@njit(cache=True)
def _carry(transfer, jump, h, omega_half, t, x, cs, out):
    """out = the departure in the other state just after a switch at t (StateSpace.transfer, .jump).

    Real arithmetic on [Re h; Im h] and [cos nΩ₁t; sin nΩ₁t] (phasors by recurrence): two BLAS
    matrix–vector products, the largest cost of a switch while settling."""
    m = h.size
    for j in range(m):
        x[j] = h[j].real
        x[m + j] = h[j].imag
    nh = cs.size // 2
    z = complex(math.cos(omega_half * t), math.sin(omega_half * t))
    p = complex(1.0, 0.0)
    for n in range(nh):
        cs[n] = p.real
        cs[nh + n] = p.imag
        p *= z
    y = np.dot(transfer, x) + np.dot(jump, cs)
    for j in range(m):
        out[j] = complex(y[j], y[m + j])


@njit(cache=True)
def _g_at(h, lam, g_row, g_hat, omega_half, t0, tau, h_tau):
    """g and ġ at t0 + τ for the departure h given at t0; h_tau receives the departure there.

    Also returns Σ_j |Re| + |Im| of the modal terms, the scale of their rounding error: g is a
    sum of m + N + 1 terms that cancel to a small g near a switch."""
    gh = complex(0.0, 0.0)
    dh = complex(0.0, 0.0)
    size = 0.0
    for j in range(h.size):
        x = np.exp(lam[j] * tau) * h[j]
        h_tau[j] = x
        e = x * g_row[j]
        gh += e
        dh += lam[j] * e
        size += abs(e.real) + abs(e.imag)  # not |e|: hypot would cost as much as the exponential
    gp, dp = _series(g_hat, omega_half, t0 + tau)
    return gh.real + gp.real, dh.real + dp.real, size


@njit(cache=True)
def _jet_modal_sums(h, lam, g_row):
    """Σ_j g_j λ_j h_j and Σ_j g_j λ_j² h_j (complex): the modal part of ġ and g̈ for the departure h."""
    d = complex(0.0, 0.0)
    dd = complex(0.0, 0.0)
    for j in range(h.size):
        e = g_row[j] * h[j] * lam[j]
        d += e
        dd += lam[j] * e
    return d, dd


@njit(cache=True)
def _g_jet(h, lam, g_row, g_hat, omega_half, t):
    """ġ and g̈ at t for the departure h given at t itself: no exponential to evaluate."""
    d, dd = _jet_modal_sums(h, lam, g_row)
    z = complex(math.cos(omega_half * t), math.sin(omega_half * t))
    p = complex(1.0, 0.0)
    for n in range(g_hat.size):
        w = 1j * omega_half * n
        c = g_hat[n] * p * w
        d += c
        dd += c * w
        p *= z
    return d.real, dd.real


@njit(cache=True)
def _hermite5(p0, d0, c0, p1, d1, c1, x):
    """The quintic on [0, 1] with value, slope and curvature p, d, c at both ends."""
    x2 = x * x
    x3 = x2 * x
    x4 = x3 * x
    x5 = x4 * x
    h0 = 1.0 - 10.0 * x3 + 15.0 * x4 - 6.0 * x5
    h1 = x - 6.0 * x3 + 8.0 * x4 - 3.0 * x5
    h2 = 0.5 * (x2 - 3.0 * x3 + 3.0 * x4 - x5)
    h3 = 10.0 * x3 - 15.0 * x4 + 6.0 * x5
    h4 = -4.0 * x3 + 7.0 * x4 - 3.0 * x5
    h5 = 0.5 * (x3 - 2.0 * x4 + x5)
    return p0 * h0 + d0 * h1 + c0 * h2 + p1 * h3 + d1 * h4 + c1 * h5


HERMITE_SAMPLES = 16  # where the start guess looks for the quintic's first sign change


@njit(cache=True)
def _hermite_guess(p0, d0, c0, p1, d1, c1):
    """x ∈ (0, 1): the first root of the quintic Hermite interpolant (p0, p1 of opposite signs)."""
    a, fa = 0.0, p0
    b = 1.0
    for i in range(1, HERMITE_SAMPLES + 1):
        b = i / HERMITE_SAMPLES
        fb = _hermite5(p0, d0, c0, p1, d1, c1, b) if i < HERMITE_SAMPLES else p1
        if (fb < 0.0) != (fa < 0.0):
            break
        a, fa = b, fb
    for _ in range(40):  # bisection on the polynomial: scalar work only
        m = 0.5 * (a + b)
        fm = _hermite5(p0, d0, c0, p1, d1, c1, m)
        if (fm < 0.0) == (fa < 0.0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


ROUNDOFF = 1e-14  # |g − target| below this × Σ|terms| is g's own rounding error: converged


@njit(cache=True)
def _locate(h, h_end, lam, g_row, g_hat, omega_half, t0, dt, target, g0, g1, h_tau):
    """τ ∈ (0, dt] with g(t0 + τ) = target, g0/g1 on either side: safeguarded Newton.

    ``h`` and ``h_end`` are the departures at t0 and t0 + dt (same state). The start is the first
    root of the quintic matching g, ġ, g̈ at both ends (those cost no exponential; each Newton
    step costs m), and the iteration stops at g's rounding-error level: without it, the steps
    after convergence chase rounding noise (bisecting) for ~10 more evaluations a switch.
    h_tau is left holding the departure at t0 + τ (each Newton step evaluates it anyway)."""
    lo, hi = 0.0, dt
    f_lo = g0 - target
    d0, c0 = _g_jet(h, lam, g_row, g_hat, omega_half, t0)
    d1, c1 = _g_jet(h_end, lam, g_row, g_hat, omega_half, t0 + dt)
    tau = dt * _hermite_guess(f_lo, d0 * dt, c0 * dt * dt, g1 - target, d1 * dt, c1 * dt * dt)
    series_size = 0.0  # the particular part's share of the rounding scale
    for n in range(g_hat.size):
        series_size += abs(g_hat[n].real) + abs(g_hat[n].imag)
    evaluated = -1.0
    for _ in range(60):
        g, dg, size = _g_at(h, lam, g_row, g_hat, omega_half, t0, tau, h_tau)
        evaluated = tau
        f = g - target
        if abs(f) <= ROUNDOFF * (size + series_size) + 1e-300:
            break
        if (f < 0.0) == (f_lo < 0.0):
            lo, f_lo = tau, f
        else:
            hi = tau
        step = tau - f / dg if dg != 0.0 else -1.0
        if lo < step < hi:
            if abs(step - tau) < 1e-15 * dt:
                tau = step
                break
            tau = step
        else:
            tau = 0.5 * (lo + hi)
        if hi - lo < 1e-15 * dt:
            break
    if tau != evaluated:  # stopped on a step (not evaluated yet): the departure at τ
        for j in range(h.size):
            h_tau[j] = h[j] * np.exp(lam[j] * tau)
    return tau


PAIR_SAMPLES = 16  # where the pair probe looks for the quintic's extremum inside a step


@njit(cache=True)
def _curvature_bound(h, curv_modal, curv_particular):
    """A bound on |g̈| over any later time in the same state, for the departure h now.

    g̈ = Re Σ_j g_j λ_j² h_j e^{λ_j τ} + Re Σ_n ĝ_n (inΩ₁)² e^{inΩ₁t}; every carried mode decays
    (Re λ_j < 0), so |g̈| ≤ Σ_j |g_j λ_j²| (|Re h_j| + |Im h_j|) + Σ_n |ĝ_n| (nΩ₁)², with
    curv_modal = |g_j λ_j²| and curv_particular the second sum (|Re| + |Im| ≥ |·|: no hypot)."""
    bound = curv_particular
    for j in range(h.size):
        bound += curv_modal[j] * (abs(h[j].real) + abs(h[j].imag))
    return bound


@njit(cache=True)
def _jet_modal(h, lam, g_row):
    """The modal part of ġ and g̈ for the departure h (the particular part comes from a grid)."""
    d, dd = _jet_modal_sums(h, lam, g_row)
    return d.real, dd.real


@njit(cache=True)
def _pair_probe(h, lam, g_row, g_hat, omega_half, t0, dt, target, g0, d0, c0, g1, d1, c1, rising, h_tau):
    """(τ, g(τ)) with τ ∈ (0, dt) where g is past ``target`` although both ends of the step are
    not (g0, g1); τ = 0 where no such point shows.

    Two switches inside one step leave no sign change on the grid: g crosses the band and comes
    back. The quintic matching g, ġ, g̈ at both ends (as _locate's start) shows such an
    excursion; its extreme sample is then checked on g itself, so a false alarm costs one
    evaluation and changes nothing. ``rising``: the closed state, which leaves when g rises past
    target (the open one leaves when it falls past it). d, c: ġ and g̈ at the ends; h_tau
    receives the departure at τ."""
    sign = 1.0 if rising else -1.0  # work on sign·(g − target): an excursion is a positive value
    p0 = sign * (g0 - target)
    p1 = sign * (g1 - target)
    best, x_best = 0.0, -1.0
    for i in range(1, PAIR_SAMPLES):
        x = i / PAIR_SAMPLES
        v = _hermite5(p0, sign * d0 * dt, sign * c0 * dt * dt, p1, sign * d1 * dt, sign * c1 * dt * dt, x)
        if v > best:
            best, x_best = v, x
    if x_best < 0.0:
        return 0.0, g1
    tau = x_best * dt
    g, _, _ = _g_at(h, lam, g_row, g_hat, omega_half, t0, tau, h_tau)
    if sign * (g - target) > 0.0:
        return tau, g
    return 0.0, g1


EVENT_BLOCK = 256  # boundary terms held per state before one matrix product adds them to the lines


@njit(cache=True)
def _flush_boundary_terms(acc, ev_h, ev_sign, ev_t, count, omega_half):
    """acc[j, k] += Σ_e sign_e · h_ej e^{−iΩ_k t_e}, acc[j, K + k] the same with e^{+iΩ_k t_e},
    over the first ``count`` held events (acc is (m, 2K)).

    Over an interval in state s, ∫ e^{λ(t−ta)} e^{∓iΩt} dt · h_a = (h_b e^{∓iΩ t_b} − h_a e^{∓iΩ t_a})
    / (λ ∓ iΩ): the boundary terms (an interval's end +, its start −) add up per state and are
    divided once per cycle (_finish_lines; the + half serves the conjugate partners not carried).
    Held in blocks and added as one product (BLAS): a chattering web has thousands of them per
    cycle, each m × 2K.
    """
    if count == 0:
        return
    n_k = acc.shape[1] // 2
    phasors = np.empty((count, 2 * n_k), np.complex128)
    for e in range(count):
        r = complex(math.cos(omega_half * ev_t[e]), -math.sin(omega_half * ev_t[e]))
        p = complex(ev_sign[e], 0.0)
        for k in range(n_k):
            phasors[e, k] = p
            phasors[e, n_k + k] = p.conjugate()
            p *= r
    acc += np.dot(ev_h[:count].T, phasors)


@njit(cache=True)
def _boundary_term(bounds, ev_h, ev_sign, ev_t, counts, state, h, t, omega_half, sign):
    """Hold the boundary term sign · h e^{−iΩ_k t} of state ``state``; add the block when full."""
    e = counts[state]
    ev_h[state, e, :] = h
    ev_sign[state, e] = sign
    ev_t[state, e] = t
    counts[state] = e + 1
    if e + 1 == ev_h.shape[1]:
        _flush_boundary_terms(bounds[state], ev_h[state], ev_sign[state], ev_t[state], e + 1, omega_half)
        counts[state] = 0


@njit(cache=True)
def _open_set_terms(s_open, ta, tb, omega_half, n_h):
    """s_open[m + offset] += ∫_ta^tb e^{imΩ₁t} dt, m = −(N + K − 1) .. N, offset = N + K − 1."""
    offset = s_open.size - 1 - n_h
    d = tb - ta
    za = complex(math.cos(omega_half * ta), math.sin(omega_half * ta))
    zb = complex(math.cos(omega_half * tb), math.sin(omega_half * tb))
    # m ≥ 1 by recurrence; m ≤ −1 by conjugation; m = 0 is the length.
    pa, pb = za, zb
    s_open[offset] += d
    for m in range(1, offset + 1):
        g = (pb - pa) * complex(0.0, -1.0 / (m * omega_half))  # ÷ imΩ₁
        if m <= n_h:
            s_open[offset + m] += g
        s_open[offset - m] += g.conjugate()
        pa *= za
        pb *= zb


@njit(cache=True)
def advance_cycle(state, h, t_start, dt, k_steps, lam, expo, g_row, g_grid, g_hat, transfer,
                  jump, out_rows, out_grid, out_hat, omega_half, eps, switching, record_every,
                  out_buf, want_lines, bounds, s_open, switch_times, max_switches, pair_band, dg_grid,
                  ddg_grid, curv_modal, curv_particular):
    """One engine cycle of k_steps grid steps from t_start (a cycle boundary).

    ``h`` (departure from state ``state``'s periodic solution, eigencoordinates) is updated in
    place. Every ``record_every``-th grid point's outputs go to out_buf[:, k // record_every]
    (record_every = 0: none); with ``want_lines`` the interval boundary terms (per state, ``bounds``
    (2, m, 2K)) and the open set's ∫ e^{imΩ₁t} dt (``s_open``) accumulate for _finish_lines.
    With ``pair_band`` > 0, a step whose ends both lie within pair_band of the band edge is also
    probed for two switches inside it (_pair_probe; dg_grid, ddg_grid: the particular solution's ġ
    and g̈ on the grid; curv_modal, curv_particular: the bound on |g̈| that spares most such steps
    the probe); 0: only sign changes on the grid are seen.
    Returns (state, switches, which are written to switch_times).
    """
    n = h.size
    work = np.empty(n, np.complex128)
    x_real = np.empty(2 * n)
    cs = np.empty(jump.shape[2])
    t_int = t_start  # start of the current interval (between switches)
    n_h = out_hat.shape[2] - 1
    block = EVENT_BLOCK if want_lines else 1
    ev_h = np.empty((2, block, n), np.complex128)
    ev_sign = np.empty((2, block))
    ev_t = np.empty((2, block))
    counts = np.zeros(2, np.int64)
    if want_lines:  # the open interval's length is added when it ends
        _boundary_term(bounds, ev_h, ev_sign, ev_t, counts, state, h, t_start, omega_half, -1.0)
    n_sw = 0
    h0 = np.empty(n, np.complex128)
    probe = np.empty(n, np.complex128)  # the departure where _pair_probe found g past the band
    g_now = 0.0  # g at the current grid point
    for j in range(n):
        g_now += (g_row[state, j] * h[j]).real
    g_now += g_grid[state, 0]
    for k in range(k_steps):
        if record_every > 0 and k % record_every == 0:
            col = k // record_every
            for i in range(out_buf.shape[0]):
                acc = complex(0.0, 0.0)
                for j in range(n):
                    acc += out_rows[state, i, j] * h[j]
                out_buf[i, col] = acc.real + out_grid[state, i, k]
        kn = k + 1 if k + 1 < k_steps else 0
        e_s = expo[state]
        g_s = g_row[state]
        g_end = 0.0
        for j in range(n):  # to the step's end in the current state, and g there
            x = h[j]
            h0[j] = x
            x = x * e_s[j]
            h[j] = x
            g_end += g_s[j].real * x.real - g_s[j].imag * x.imag
        g_end += g_grid[state, kn]
        crossed = switching and ((state == 0 and g_end > eps) or (state == 1 and g_end < -eps))
        if not crossed:
            edge = eps if state == 0 else -eps
            if not (switching and pair_band > 0.0 and abs(g_now - edge) < pair_band
                    and abs(g_end - edge) < pair_band):
                g_now = g_end
                continue
            # No crossing is possible where the band lies farther from the chord than |g̈| can bend
            # g in one step (dt²/8 · max|g̈|; every mode decays, so |g̈| ≤ Σ|g_j λ_j²| |h_j| + the
            # particular part's bound, |Re| + |Im| ≥ |·|): most near-band steps stop here.
            gap = edge - max(g_now, g_end) if state == 0 else min(g_now, g_end) - edge
            if gap > 0.125 * _curvature_bound(h0, curv_modal[state], curv_particular[state]) * dt * dt:
                g_now = g_end
                continue
        t0 = t_start + k * dt
        tau0 = 0.0  # time already covered in this step
        g_start = g_now
        for n_here in range(MAX_SWITCHES_PER_STEP + 1):  # switches within this step (chatter)
            if n_here == MAX_SWITCHES_PER_STEP:
                # Leaving the step with g on the wrong side would pump energy into the system
                # (switching out of phase with g): stop instead (Zeno-like chatter).
                return state, -1
            rest = dt - tau0
            target = eps if state == 0 else -eps
            h_far = h  # the bracket's far end: the step's end, or a point of a pair found inside
            g_far = g_end
            if (state == 0 and g_end > eps) or (state == 1 and g_end < -eps):
                pass
            elif pair_band > 0.0 and abs(g_start - target) < pair_band and abs(g_end - target) < pair_band:
                if tau0 == 0.0:  # from the grid point: the particular part's derivatives from their grids
                    d0, c0 = _jet_modal(h0, lam[state], g_row[state])
                    d0 += dg_grid[state, k]
                    c0 += ddg_grid[state, k]
                else:  # from a switch inside the step
                    d0, c0 = _g_jet(h0, lam[state], g_row[state], g_hat[state], omega_half, t0 + tau0)
                d1, c1 = _jet_modal(h, lam[state], g_row[state])
                tau_in, g_in = _pair_probe(h0, lam[state], g_row[state], g_hat[state], omega_half, t0 + tau0,
                                           rest, target, g_start, d0, c0, g_end, d1 + dg_grid[state, kn],
                                           c1 + ddg_grid[state, kn], state == 0, probe)
                if tau_in <= 0.0:
                    break
                h_far, g_far, rest = probe, g_in, tau_in
            else:
                break
            tau = _locate(h0, h_far, lam[state], g_row[state], g_hat[state], omega_half, t0 + tau0, rest,
                          target, g_start, g_far, work)  # work: the departure at the switch
            ts = t0 + tau0 + tau
            if want_lines:  # the interval in the old state ends here
                _boundary_term(bounds, ev_h, ev_sign, ev_t, counts, state, work, ts, omega_half, 1.0)
                if state == 1:
                    _open_set_terms(s_open, t_int, ts, omega_half, n_h)
            _carry(transfer[state], jump[state], work, omega_half, ts, x_real, cs, h0)  # z continuous
            state = 1 - state
            t_int = ts
            if want_lines:  # and one in the new state starts
                _boundary_term(bounds, ev_h, ev_sign, ev_t, counts, state, h0, ts, omega_half, -1.0)
            tau0 += tau
            if n_sw < max_switches:
                switch_times[n_sw] = ts
            n_sw += 1
            g_start = target
            remaining = dt - tau0
            g_end = 0.0
            for j in range(n):
                h[j] = h0[j] * np.exp(lam[state, j] * remaining)
                g_end += (g_row[state, j] * h[j]).real
            g_end += g_grid[state, kn]
        g_now = g_end
    if want_lines:
        t_end = t_start + k_steps * dt
        _boundary_term(bounds, ev_h, ev_sign, ev_t, counts, state, h, t_end, omega_half, 1.0)
        if state == 1:
            _open_set_terms(s_open, t_int, t_end, omega_half, n_h)
        for s in range(2):
            _flush_boundary_terms(bounds[s], ev_h[s], ev_sign[s], ev_t[s], counts[s], omega_half)
    return state, n_sw


# ----------------------------------------------------------------------------- driver


def _channel_signals(buf: np.ndarray, omega: float, times: np.ndarray) -> dict[str, np.ndarray]:
    """The six channels of physics.md §7 from the OUTPUT_ROWS record (n_rows, n_samples)."""
    u = buf[[2, 5]].T
    v = buf[[3, 6]].T
    a = buf[[4, 7]].T
    fixed = fixed_frame_bending(omega, times, u, v, a)
    return {"torsion": buf[0], "axial": buf[1], "bending_y": buf[4], "bending_z": buf[7],
            "bending_y_fixed": fixed[:, 0], "bending_z_fixed": fixed[:, 1]}


def _finish_lines(ss: StateSpace, bounds: np.ndarray, s_open: np.ndarray, cycle_s: float) -> np.ndarray:
    """Line coefficients c_k = (1/T)∫_cycle y e^{−iΩ_k t} dt of every OUTPUT_ROWS entry, exactly.

    Homogeneous part: y = Σ_j c_j h_j over the full eigenvalue list (real, since the list is closed
    under conjugation), so Σ_s Σ_carried c_sj (boundary terms)_sjk / (λ_sj − iΩ_k) plus, for each
    pair's partner not carried, the conjugate of c_sj (boundary terms with e^{+iΩ_k t})_sjk /
    (λ_sj + iΩ_k). Particular part: the closed state's periodic solution over the whole cycle,
    plus (open − closed) over the open set.
    """
    n_lines = bounds.shape[2] // 2
    omega_k = ss.omega_half * np.arange(n_lines)
    lines = np.zeros((ss.out_rows.shape[1], n_lines), complex)
    for s in (CLOSED, OPEN):
        lam = ss.lam[s][:, None]
        direct = bounds[s][:, :n_lines] / (lam - 1j * omega_k[None, :])
        mirror = bounds[s][:, n_lines:] / (lam + 1j * omega_k[None, :])
        rows = ss.out_rows[s] / (1.0 + ss.pair[s])[None, :]  # without w_j (exact: w_j is 1 or 2)
        lines += rows @ direct + np.conj((rows * ss.pair[s][None, :]) @ mirror)
    n_h = ss.out_hat.shape[2] - 1
    closed = np.zeros_like(lines)
    top = min(n_h, n_lines - 1)
    closed[:, : top + 1] = 0.5 * ss.out_hat[CLOSED][:, : top + 1] * cycle_s
    closed[:, 0] = ss.out_hat[CLOSED][:, 0].real * cycle_s
    lines += closed
    delta = ss.out_hat[OPEN] - ss.out_hat[CLOSED]  # (n_out, N+1)
    offset = s_open.size - 1 - n_h
    n = np.arange(n_h + 1)[:, None]
    k = np.arange(n_lines)[None, :]
    direct = s_open[n - k + offset]  # (N+1, K): S(n − k)
    mirror = s_open[-n - k + offset]  # S(−n − k)
    lines += 0.5 * (delta @ direct + delta.conj() @ mirror)
    return lines / cycle_s


def line_phasors(coef: np.ndarray, omega: float, band: int) -> dict[str, np.ndarray]:
    """Complex half-order lines c_k, k = 0..band, of every channel, from the line coefficients
    c_k = (1/T)∫ y e^{−iΩ_k t} dt of the OUTPUT_ROWS (k = 0..band + 2): y = c₀ + 2 Re Σ c_k e^{iΩ_k t}.

    The fixed frame (D17): y_f = R(ωt)[a + 2ωJv − ω²u], and cos/sin(ωt) move line k to k ± 2.
    """
    u, v, a = coef[[2, 5]], coef[[3, 6]], coef[[4, 7]]
    rel = a + 2.0 * omega * np.array([-v[1], v[0]]) - omega**2 * u  # (2, band + 3)

    def at(x, k):  # line k of a real signal, negative k by conjugation
        return x[k] if k >= 0 else np.conj(x[-k])

    fixed = np.zeros((2, band + 1), complex)
    for k in range(band + 1):
        ry_m, ry_p, rz_m, rz_p = at(rel[0], k - 2), at(rel[0], k + 2), at(rel[1], k - 2), at(rel[1], k + 2)
        fixed[0, k] = 0.5 * (ry_m + ry_p) - (rz_m - rz_p) / 2j
        fixed[1, k] = (ry_m - ry_p) / 2j + 0.5 * (rz_m + rz_p)
    top = band + 1
    return {"torsion": coef[0, :top], "axial": coef[1, :top], "bending_y": coef[4, :top],
            "bending_z": coef[7, :top], "bending_y_fixed": fixed[0], "bending_z_fixed": fixed[1]}


def _line_spectra(coef: np.ndarray, omega: float, band: int) -> dict[str, np.ndarray]:
    """Half-order amplitudes A(k), k = 0..band: A₀ = |c₀|, A_k = 2|c_k| (see :func:`line_phasors`)."""
    def amp(c):
        a = 2.0 * np.abs(c)
        a[0] *= 0.5
        return a

    return {ch: amp(c) for ch, c in line_phasors(coef, omega, band).items()}


def band_limited_cycle(phasors: np.ndarray, samples: int) -> np.ndarray:
    """One engine cycle on ``samples`` points from its lines k ≤ K only — what an ideal
    anti-aliased acquisition of the band records (the exact response rings far above it)."""
    spectrum = np.zeros(samples // 2 + 1, complex)
    spectrum[: phasors.size] = samples * phasors
    return np.fft.irfft(spectrum, n=samples)


def _check_switches(n_sw: int, t_cycle: float) -> None:
    from .errors import SolverError

    if n_sw < 0:
        raise SolverError(f"fast solver: more than {MAX_SWITCHES_PER_STEP} crack switches within one "
                           f"step in the cycle from t = {t_cycle:.4g} s (Zeno-like chatter); use "
                           "--solver reference or a larger hysteresis")


@dataclass(frozen=True, eq=False)
class SteadyResponse:
    """The breathing system's cycle-periodic response (the last, analysed cycle)."""

    line_coefficients: np.ndarray  # (n_out rows, band + 3) complex: (1/T)∫ y e^{−iΩ_k t} dt, exact
    signals: np.ndarray  # (n_out rows, n_samples) over the analysed cycle
    sample_times_s: np.ndarray
    switch_times_s: np.ndarray
    cycles: int  # engine cycles simulated, the analysed one included
    steady: bool
    steady_errors: np.ndarray  # per output row: RMS change of the last two settling cycles / RMS
    reduced_size: int
    closed_line_coefficients: np.ndarray | None = None  # the same lines of the closed (linear) state


def closed_lines(ss: StateSpace, n_lines: int) -> np.ndarray:
    """Line coefficients c_k (k < n_lines) of the closed state's periodic response: the crack held
    shut, i.e. the healthy twin at this operating point (c₀ = ŷ₀, c_k = ŷ_k/2)."""
    hat = ss.out_hat[CLOSED]
    lines = np.zeros((hat.shape[0], n_lines), complex)
    top = min(hat.shape[1] - 1, n_lines - 1)
    lines[:, : top + 1] = 0.5 * hat[:, : top + 1]
    lines[:, 0] = hat[:, 0].real
    return lines


@dataclass(frozen=True, eq=False)
class FastSetup:
    """What a breathing-crack run needs before the load is known: the reduced model and both
    states' eigendecompositions. It serves every operating point whose load lies in the span the
    basis was corrected for (:func:`simulate.loads.load_directions` for an engine)."""

    reduced: ReducedModel
    eigen: StateEigen


def fast_setup(mass, stiffness: tuple, damping: tuple, load_dirs: np.ndarray, switch_vector, rigid: np.ndarray,
               output_dofs: dict, cutoff_hz: float, dashpots=None, modes=None) -> FastSetup:
    """Reduction (:func:`reduce_model`) and eigendecomposition (:func:`state_eigen`) of both states."""
    reduced = reduce_model(mass, stiffness, damping, load_dirs, switch_vector, rigid, cutoff_hz, dashpots, modes)
    return FastSetup(reduced, state_eigen(reduced, switch_vector, output_dofs))


def breathing_steady_state(mass, stiffness: tuple, damping: tuple, load, switch_vector, hysteresis_relative: float,
                           rigid: np.ndarray, output_dofs: dict, cycle_s: float, band: int,
                           fast: FastSettings = FastSettings(), dashpots=None,
                           error_metric=None, modes=None) -> SteadyResponse:
    """Periodic response of M ü + D_s u̇ + K_s u = F(t), s switched by g·u (§5.1), from matrices.

    ``load`` is a :class:`simulate.loads.HarmonicLoad` whose half-order 1 has period ``cycle_s``;
    ``switch_vector`` None is the linear (closed) system; ``output_dofs`` names the dofs of
    OUTPUT_ROWS (keys torsion, axial, bending_y, bending_z). ``error_metric(pair, n)`` returns the
    steady-state errors of two concatenated settling cycles (default: per output row); ``modes``
    are the closed state's (eigenvalues, M-orthonormal vectors) up to the cutoff, if known. The
    basis is corrected for this load's own patterns (:func:`load_pattern_directions`).
    """
    setup = fast_setup(mass, stiffness, damping, load_pattern_directions(load), switch_vector, rigid,
                       output_dofs, fast.cutoff_hz, dashpots, modes)
    return steady_response(setup, load, hysteresis_relative, cycle_s, band, fast, error_metric)


def steady_response(setup: FastSetup, load, hysteresis_relative: float, cycle_s: float, band: int,
                    fast: FastSettings = FastSettings(), error_metric=None) -> SteadyResponse:
    """:func:`breathing_steady_state` on a prepared :class:`FastSetup` (the load's half-order
    series must lie in the span the setup's basis was corrected for)."""
    reduced = setup.reduced
    ss = state_space(reduced, setup.eigen, load)
    from .loads import cycle_grid

    dt, k_steps = cycle_grid(cycle_s, fast.check_step_s)
    if 2 * band >= k_steps:
        raise InputError(f"band of {band} half-orders exceeds the Nyquist frequency of the {dt:.3g} s grid")
    g_grid = _on_grid(ss.g_hat, k_steps)
    # The pair probe's: the particular ġ, g̈ on the grid, and the terms of its bound on |g̈|.
    dg_grid = ddg_grid = curv_modal = np.zeros((2, 1))
    curv_particular = np.zeros(2)
    if fast.pair_band_relative > 0.0 and setup.eigen.switching:
        w = 1j * ss.omega_half * np.arange(ss.g_hat.shape[-1])
        dg_grid, ddg_grid = _on_grid(ss.g_hat * w, k_steps), _on_grid(ss.g_hat * w * w, k_steps)
        curv_modal = np.ascontiguousarray(np.abs(ss.g_row * ss.lam ** 2))
        curv_particular = np.sum(np.abs(ss.g_hat * w * w), axis=-1)
    out_grid = np.ascontiguousarray(_on_grid(ss.out_hat, k_steps))
    switching = setup.eigen.switching
    eps = pair_band = 0.0
    if switching:  # ε_g as the reference sets it: closed steady state, 2048 samples of a cycle (§5.4)
        g_scale = float(np.max(np.abs(_on_grid(ss.g_hat[0], 2048))))
        eps = hysteresis_relative * g_scale
        pair_band = fast.pair_band_relative * g_scale
    expo = np.exp(ss.lam * dt)
    h = np.zeros(ss.lam.shape[1], complex)  # start on the closed state's periodic solution
    state = CLOSED
    if switching and g_grid[0, 0] > eps:  # open from the start: carry the state over at t = 0
        y = ss.jump[CLOSED][:, : ss.g_hat.shape[1]].sum(axis=1)  # the jump at t = 0 (cos = 1, sin = 0)
        h = y[: ss.lam.shape[1]] + 1j * y[ss.lam.shape[1]:]
        state = OPEN
    n_out = len(OUTPUT_ROWS)
    n_lines = band + 3  # k ≤ band + 2: the fixed frame shifts lines by ±2
    record_every = max(1, k_steps // STEADY_SAMPLES)
    n_coarse = math.ceil(k_steps / record_every)
    switch_times = []
    errors = np.full(n_out, np.inf)
    max_sw = 100000
    sw_buf = np.empty(max_sw)
    n_state = ss.lam.shape[1]
    no_bounds = np.zeros((2, n_state, 1), complex)
    no_open = np.zeros(1, complex)
    if error_metric is None:
        def error_metric(pair, n, times):
            return np.array([steady_state_error(row, n) for row in pair])
    previous = None
    steady, used = False, 0
    # The analysed cycle's signal samples: every ``every``-th grid point (at least 8 per period of
    # the band's top line).
    every = max(1, k_steps // (8 * band))
    n_sig = math.ceil(k_steps / every)
    if not switching:  # linear: the start is the periodic solution itself, h ≡ 0 — nothing to settle
        lines = closed_lines(ss, n_lines)
        return SteadyResponse(lines, np.ascontiguousarray(out_grid[CLOSED][:, ::every]),
                              every * dt * np.arange(n_sig), np.zeros(0), 1, True, np.zeros(n_out),
                              int(reduced.basis.shape[1]), lines)
    while used < fast.max_cycles - 1:  # settle: coarse samples, compared cycle to cycle (§7)
        buf = np.empty((n_out, n_coarse))
        state, n_sw = advance_cycle(state, h, used * cycle_s, dt, k_steps, ss.lam, expo, ss.g_row,
                                    g_grid, ss.g_hat, ss.transfer, ss.jump, ss.out_rows, out_grid,
                                    ss.out_hat, ss.omega_half, eps, switching, record_every, buf, False,
                                    no_bounds, no_open, sw_buf, max_sw, pair_band, dg_grid, ddg_grid,
                                    curv_modal, curv_particular)
        _check_switches(n_sw, used * cycle_s)
        switch_times.extend(sw_buf[: min(n_sw, max_sw)])
        used += 1
        if previous is not None:
            phase = record_every * dt * np.arange(n_coarse)
            times = np.concatenate([(used - 2) * cycle_s + phase, (used - 1) * cycle_s + phase])
            errors = np.asarray(error_metric(np.hstack([previous, buf]), n_coarse, times))
            if np.all(errors < fast.steady_tolerance):
                steady = True
                break
        previous = buf
    # The analysed cycle: the exact line integrals (no aliasing) and the signal samples.
    buf = np.empty((n_out, n_sig))
    bounds = np.zeros((2, n_state, 2 * n_lines), complex)
    n_h = ss.out_hat.shape[2] - 1
    s_open = np.zeros(2 * n_h + n_lines, complex)
    t0 = used * cycle_s
    state, n_sw = advance_cycle(state, h, t0, dt, k_steps, ss.lam, expo, ss.g_row, g_grid, ss.g_hat,
                                ss.transfer, ss.jump, ss.out_rows, out_grid, ss.out_hat, ss.omega_half,
                                eps, switching, every, buf, True, bounds, s_open, sw_buf, max_sw, pair_band,
                                dg_grid, ddg_grid, curv_modal, curv_particular)
    _check_switches(n_sw, t0)
    switch_times.extend(sw_buf[: min(n_sw, max_sw)])
    used += 1
    return SteadyResponse(_finish_lines(ss, bounds, s_open, cycle_s), buf, t0 + every * dt * np.arange(n_sig),
                          np.array(switch_times), used, steady, errors, int(reduced.basis.shape[1]),
                          closed_lines(ss, n_lines))


@dataclass(frozen=True, eq=False)
class FastModel:
    """A crankshaft with its crack, ready for any operating point of its engine: assembled
    states, damping (Rayleigh fit on the closed state's first flexible mode) and the
    :class:`FastSetup`, whose basis is corrected for every load the engine can make."""

    states: object  # simulate.simulation.AssembledStates
    setup: FastSetup


def prepare_fast_model(crankshaft, engine, crack=None, damping_spec=None, cutoff_hz: float = FastSettings.cutoff_hz):
    """Everything of :func:`run_fast` that does not depend on the operating point."""
    from .damping import DampingSpec
    from .loads import load_directions
    from .simulation import assemble_states

    damping_spec = DampingSpec() if damping_spec is None else damping_spec
    modes = []

    def first_mode_hz(model):  # one eigensolution serves the Rayleigh fit and the reduction
        modes.append(closed_modes(model.stiffness, model.mass, cutoff_hz))
        lam = modes[0][0]
        flexible = lam[lam > (2 * math.pi * 1.0) ** 2]
        if flexible.size == 0:
            # The Rayleigh fit is anchored on the first flexible mode (physics.md §4.5), and a
            # reduction without a single flexible mode is no model of the crankshaft.
            from .modal import modal_analysis

            lowest = modal_analysis(model, 1).modes[0].frequency_hz
            raise InputError(f"cutoff_hz = {cutoff_hz:g}: below the crankshaft's first flexible mode "
                             f"({lowest:.1f} Hz); the fast solver keeps the modes up to the cutoff")
        return math.sqrt(flexible[0]) / (2 * math.pi)

    states = assemble_states(crankshaft, engine, crack, damping_spec, first_mode_hz)
    setup = fast_setup(states.mass, states.stiffness, states.damping, load_directions(engine, states.model),
                       states.switch_vector, states.rigid, states.output_dofs, cutoff_hz,
                       states.model.bearing_damping if damping_spec.dashpots else None, modes[0])
    return FastModel(states, setup)


class FastModelCache:
    """The :class:`FastModel` of the last ``size`` (crankshaft, engine, crack, damping, cutoff)
    asked for. Cases that differ only in their operating point (speed, pressure, cylinders,
    harmonics, band, hysteresis) share one: a run through the cache is bit for bit the run
    without it, since the same set-up is computed from the same inputs either way."""

    def __init__(self, size: int = 4):
        self.size = size
        self._models: dict = {}
        self.hits = self.misses = 0

    def get(self, crankshaft, engine, crack, damping_spec, cutoff_hz: float) -> FastModel:
        key = (crankshaft, engine, crack, damping_spec, cutoff_hz)
        model = self._models.pop(key, None)
        if model is None:
            self.misses += 1
            model = prepare_fast_model(crankshaft, engine, crack, damping_spec, cutoff_hz)
            if len(self._models) >= self.size:
                self._models.pop(next(iter(self._models)))  # the least recently used
        else:
            self.hits += 1
        self._models[key] = model  # most recently used last
        return model


def run_fast(crankshaft, engine, point, crack=None, settings=None, fast: FastSettings = FastSettings(),
             cache: FastModelCache | None = None):
    """One simulation with the fast solver; the same :class:`SimulationResult` as the reference's.
    With a ``cache``, cases on the same crankshaft, engine and crack share their set-up."""
    from .loads import engine_load
    from .simulation import SimulationResult, SolverSettings

    settings = settings or SolverSettings()
    if cache is None:
        model = prepare_fast_model(crankshaft, engine, crack, settings.damping, fast.cutoff_hz)
    else:
        model = cache.get(crankshaft, engine, crack, settings.damping, fast.cutoff_hz)
    run = model.states
    load = engine_load(engine, run.model, point)
    omega = point.omega_rad_s

    def channel_errors(pair, n, times):  # physics.md §7 on the six channels
        sig = _channel_signals(pair, omega, times)
        return [steady_state_error(sig[ch], n) for ch in CHANNELS]

    resp = steady_response(model.setup, load, settings.hysteresis_relative, point.cycle_s,
                           point.band_half_orders, fast, channel_errors)
    acc = _channel_signals(resp.signals, omega, resp.sample_times_s)
    phasors = line_phasors(resp.line_coefficients, omega, point.band_half_orders)
    half = _line_spectra(resp.line_coefficients, omega, point.band_half_orders)
    closed_phasors = line_phasors(resp.closed_line_coefficients, omega, point.band_half_orders)
    closed_half = _line_spectra(resp.closed_line_coefficients, omega, point.band_half_orders)
    in_band = {ch: min(PAPER_IN_BAND + (2 if ch.endswith("_fixed") else 0), point.band_half_orders)
               for ch in CHANNELS}
    errors = dict(zip(CHANNELS, (float(e) for e in resp.steady_errors)))
    if not resp.steady:
        errors = {ch: max(e, 1.0) for ch, e in errors.items()}  # flags the run as not steady
    dt_signal = float(resp.sample_times_s[1] - resp.sample_times_s[0])
    return SimulationResult(
        point=point, crack=crack, settings=settings, time_step_s=dt_signal,
        steps_per_cycle=resp.signals.shape[1], time_s=resp.sample_times_s, signals=acc, half_orders=half,
        crack_index={ch: crack_index(half[ch], in_band[ch]) for ch in CHANNELS},
        steady_state_error=errors, switch_times_s=resp.switch_times_s, rayleigh=run.rayleigh,
        output_nodes=run.output_nodes, solver="fast", cycles_simulated=resp.cycles,
        reduced_size=resp.reduced_size, closed_half_orders=closed_half, line_phasors=phasors,
        closed_line_phasors=closed_phasors, fast_settings=fast)
