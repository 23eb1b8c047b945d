"""Compiled tension distribution (numba): the exact minimum-norm tensions for n - 6 <= 2.

Private: the public API is :func:`cdpr_drake.statics.tensions.tension_distribution`.
A (6, n) is the structure matrix, w (6,) the external wrench on the platform
(N, N m, about Po in W), f (n,) the tensions (N); A f + w = 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_JIT = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")


@njit(**_JIT)
def _feasible_in_null_space(N, lo, hi, lam, tol):
    """True if lo - tol <= N lam <= hi + tol (N (n, r), lam (r,))."""
    for i in range(N.shape[0]):
        v = 0.0
        for c in range(N.shape[1]):
            v += N[i, c] * lam[c]
        if v < lo[i] - tol or v > hi[i] + tol:
            return False
    return True


@njit(**_JIT)
def min_norm_tensions(A, w, fmin, fmax, out):
    """The minimum 2-norm tensions f (n,) with A f + w = 0 and fmin <= f <= fmax, exactly, for n - 6 <= 2.

    With f = f_p + N lam (f_p = -A^+ w, N an orthonormal null-space basis of A,
    (n, r)), ||f||^2 = ||f_p||^2 + ||lam||^2: the answer is the point of the
    polytope {lam : fmin - f_p <= N lam <= fmax - f_p} nearest the origin, which
    is the origin, the foot of the origin on one face, or a vertex (r = 2), or
    an interval's point nearest 0 (r = 1). Every candidate is checked; the
    nearest feasible one wins. Returns 1 (feasible), 0 (no tensions exist) or
    -1 (not handled here: A rank-deficient or r > 2; use a QP solver).
    """
    n = A.shape[1]
    r = n - 6
    if r < 0 or r > 2:
        return -1
    U, s, Vt = np.linalg.svd(A)
    if s[5] <= 1e-10 * s[0]:
        return -1
    c = np.empty(6)
    for k in range(6):
        acc = 0.0
        for j in range(6):
            acc += U[j, k] * w[j]
        c[k] = acc / s[k]
    f_p = np.zeros(n)
    for i in range(n):
        for k in range(6):
            f_p[i] -= Vt[k, i] * c[k]
    N = np.empty((n, max(r, 1)))
    for i in range(n):
        for k in range(r):
            N[i, k] = Vt[6 + k, i]
    lo, hi = fmin - f_p, fmax - f_p
    tol = 1e-9 * max(1.0, np.max(np.abs(fmax)))
    best = np.zeros(max(r, 1))
    found = False
    if r == 0:
        found = _feasible_in_null_space(np.zeros((n, 1)), lo, hi, best, tol)
    elif r == 1:
        L, H = -np.inf, np.inf
        ok = True
        for i in range(n):
            a = N[i, 0]
            if abs(a) <= 1e-14:
                if lo[i] > tol or hi[i] < -tol:
                    ok = False
            elif a > 0:
                L, H = max(L, lo[i] / a), min(H, hi[i] / a)
            else:
                L, H = max(L, hi[i] / a), min(H, lo[i] / a)
        if ok and L <= H + tol:
            best[0] = min(max(0.0, L), H)
            found = _feasible_in_null_space(N, lo, hi, best, tol)
    else:
        # Rows a_k . lam <= b_k: N_i lam <= hi_i and -N_i lam <= -lo_i.
        m = 2 * n
        a = np.empty((m, 2))
        b = np.empty(m)
        for i in range(n):
            a[i, 0], a[i, 1], b[i] = N[i, 0], N[i, 1], hi[i]
            a[n + i, 0], a[n + i, 1], b[n + i] = -N[i, 0], -N[i, 1], -lo[i]
        lam = np.zeros(2)
        best_norm = np.inf
        if _feasible_in_null_space(N, lo, hi, lam, tol):
            found, best_norm = True, 0.0
        else:
            for k in range(m):
                q = a[k, 0] * a[k, 0] + a[k, 1] * a[k, 1]
                if q <= 1e-28:
                    continue
                lam[0], lam[1] = a[k, 0] * b[k] / q, a[k, 1] * b[k] / q
                norm = lam[0] * lam[0] + lam[1] * lam[1]
                if norm < best_norm and _feasible_in_null_space(N, lo, hi, lam, tol):
                    best[0], best[1], best_norm, found = lam[0], lam[1], norm, True
            for k in range(m):
                for j in range(k + 1, m):
                    det = a[k, 0] * a[j, 1] - a[k, 1] * a[j, 0]
                    if abs(det) <= 1e-12:
                        continue
                    lam[0] = (b[k] * a[j, 1] - a[k, 1] * b[j]) / det
                    lam[1] = (a[k, 0] * b[j] - b[k] * a[j, 0]) / det
                    norm = lam[0] * lam[0] + lam[1] * lam[1]
                    if norm < best_norm and _feasible_in_null_space(N, lo, hi, lam, tol):
                        best[0], best[1], best_norm, found = lam[0], lam[1], norm, True
    if not found:
        for i in range(n):
            out[i] = np.nan
        return 0
    for i in range(n):
        v = f_p[i]
        for k in range(r):
            v += N[i, k] * best[k]
        out[i] = min(max(v, fmin[i]), fmax[i])
    return 1


@njit(**_JIT)
def min_norm_tensions_batch_bounds(A, w, fmin, fmax, out, codes):
    """:func:`min_norm_tensions` over poses with each pose's own limits: fmin, fmax (N, n)."""
    for j in range(A.shape[0]):
        codes[j] = min_norm_tensions(A[j], w[j], fmin[j], fmax[j], out[j])


@njit(**_JIT)
def min_norm_tensions_batch(A, w, fmin, fmax, out, codes):
    """:func:`min_norm_tensions` over poses: A (N, 6, n), w (N, 6); out (N, n), codes (N,)."""
    for j in range(A.shape[0]):
        codes[j] = min_norm_tensions(A[j], w[j], fmin, fmax, out[j])
