"""Compiled inner loop of the HHT-α integrator (numba), the same algorithm as transient.py's steps.

At ~456 dofs one step is a few thousand flops: NumPy/SciPy call overhead, not arithmetic,
dominated the pure-Python loop (~80 µs/step). Here the whole run between two crack switches is one
compiled call, with the symmetric matrices in LAPACK's lower band storage (no gathers, contiguous
inner loops). ``fastmath`` lets reductions vectorise (1.6× faster than strict IEEE order). Its
reassociation can make a process that compiles these kernels and one that loads them from numba's
cache round differently in the last digits (it did for the fast solver's kernels); the reference
solver makes no datasets, so it keeps the speed, and simulate/fast.py, which does, is compiled
without fastmath. The Python path in :mod:`simulate.transient` stays as the reference it is tested
against; events (sub-steps, switching) are always handled there.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def band_cholesky_solve(rows, cols, inv_diag, b, work):
    """Solve L Lᵀ x = b for banded L (bandwidth w); the result is ``work[w:w+n]``.

    ``rows[i, c]`` = L[i, i−w+c] and ``cols[j, k]`` = L[j+1+k, j] (c, k = 0..w−1, zero outside the
    matrix), ``inv_diag`` = 1/diag(L); ``work`` has w zeros of padding at both ends, so every
    inner loop is a contiguous dot product (vectorisable).
    """
    n = b.size
    w = rows.shape[1]
    for i in range(n):  # L y = b, by rows
        s = b[i]
        for c in range(w):
            s -= rows[i, c] * work[i + c]
        work[w + i] = s * inv_diag[i]
    for j in range(n - 1, -1, -1):  # Lᵀ x = y, by columns of L
        s = work[w + j]
        for k in range(w):
            s -= cols[j, k] * work[w + j + 1 + k]
        work[w + j] = s * inv_diag[j]


@njit(cache=True, fastmath=True)
def band_matvec2(rows_a, x_pad, rows_b, y_pad, out):
    """out = A x + B y for banded A, B in row storage ``rows[i, c]`` = A[i, i−w+c] (c = 0..2w);
    x_pad, y_pad carry w zeros of padding at both ends."""
    n = out.size
    width = rows_a.shape[1]
    for i in range(n):
        s = 0.0
        for c in range(width):
            s += rows_a[i, c] * x_pad[i + c] + rows_b[i, c] * y_pad[i + c]
        out[i] = s


@njit(cache=True, fastmath=True)
def harmonic_load(t, omega, static, dofs, coef_re, coef_im, out):
    """out = static + Re Σ_n c_n e^{i n ω t/2} on ``dofs`` (n = 1..N), phasors by recurrence."""
    for i in range(static.size):
        out[i] = static[i]
    z_re, z_im = np.cos(0.5 * omega * t), np.sin(0.5 * omega * t)
    p_re, p_im = z_re, z_im
    for n in range(coef_re.shape[1]):
        for r in range(dofs.size):
            out[dofs[r]] += coef_re[r, n] * p_re - coef_im[r, n] * p_im
        p_re, p_im = p_re * z_re - p_im * z_im, p_re * z_im + p_im * z_re


@njit(cache=True, fastmath=True)
def hht_segment(n_start, n_end, dt, alpha, beta, gamma, state,
                u, v, a, f0,
                k_rows0, d_rows0, k_rows1, d_rows1,
                l_rows0, l_cols0, l_inv0, l_rows1, l_cols1, l_inv1,
                omega, static, load_dofs, coef_re, coef_im,
                g_idx, g_val, g_offset, eps, switching,
                out_idx, record_from, rec_u, rec_v, rec_a, rec_s):
    """Advance steps n_start..n_end−1 in place; stop before committing a step that switches.

    The step is transient.BreathingSystem.step (HHT-α, acceleration form). Returns the index of
    the step whose end state calls for a switch (u, v, a, f0 still at its start), or n_end.
    Recording matches transient.breathing_transient.
    """
    n_dof = u.size
    w = (k_rows0.shape[1] - 1) // 2
    wl = l_rows0.shape[1]
    up = np.empty(n_dof)
    vp = np.empty(n_dof)
    cu = np.zeros(n_dof + 2 * w)
    cv = np.zeros(n_dof + 2 * w)
    kd = np.empty(n_dof)
    rhs = np.empty(n_dof)
    work = np.zeros(n_dof + 2 * wl)
    f1 = np.empty(n_dof)
    h2 = dt * dt
    for n in range(n_start, n_end):
        harmonic_load((n + 1) * dt, omega, static, load_dofs, coef_re, coef_im, f1)
        for i in range(n_dof):
            up[i] = u[i] + dt * v[i] + h2 * (0.5 - beta) * a[i]
            vp[i] = v[i] + dt * (1.0 - gamma) * a[i]
            cu[w + i] = (1.0 + alpha) * up[i] - alpha * u[i]
            cv[w + i] = (1.0 + alpha) * vp[i] - alpha * v[i]
        if state == 0:
            band_matvec2(k_rows0, cu, d_rows0, cv, kd)
        else:
            band_matvec2(k_rows1, cu, d_rows1, cv, kd)
        for i in range(n_dof):
            rhs[i] = (1.0 + alpha) * f1[i] - alpha * f0[i] - kd[i]
        if state == 0:
            band_cholesky_solve(l_rows0, l_cols0, l_inv0, rhs, work)
        else:
            band_cholesky_solve(l_rows1, l_cols1, l_inv1, rhs, work)
        if switching:
            g1 = -g_offset
            for r in range(g_idx.size):
                j = g_idx[r]
                g1 += g_val[r] * (up[j] + beta * h2 * work[wl + j])
            if (state == 0 and g1 > eps) or (state == 1 and g1 < -eps):
                return n
        for i in range(n_dof):
            a1 = work[wl + i]
            u[i] = up[i] + beta * h2 * a1
            v[i] = vp[i] + gamma * dt * a1
            a[i] = a1
            f0[i] = f1[i]
        if n >= record_from:
            k = n - record_from
            for r in range(out_idx.size):
                rec_u[k, r] = u[out_idx[r]]
                rec_v[k, r] = v[out_idx[r]]
                rec_a[k, r] = a[out_idx[r]]
            rec_s[k] = state
    return n_end
