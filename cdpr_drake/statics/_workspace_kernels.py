"""Compiled per-pose workspace tests (numba); the public API is :mod:`cdpr_drake.statics.workspace`.

Capacity margin by the hyperplane-shifting method (Bouchard, Gosselin and
Moore; Gouttefarde and Krut): the available wrench set {A f : f_min <= f <= f_max}
is a zonotope whose facet normals are the generalized cross products of every
5 columns of A. The required set {-w_g - d : d in a box} lies inside it iff for
every normal c the zonotope's support exceeds the box's; the least such gap,
divided by |c|, is the capacity margin (positive inside, in mixed N / N m).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from cdpr_drake.kinematics._kernels import cable_geometry, rpy_to_R

_JIT = dict(cache=True, nogil=True)


@njit(**_JIT)
def _det5(M):
    """Determinant of a 5 x 5 matrix by Gaussian elimination with partial pivoting (M is overwritten)."""
    det = 1.0
    for c in range(5):
        piv = c
        big = abs(M[c, c])
        for r in range(c + 1, 5):
            if abs(M[r, c]) > big:
                big = abs(M[r, c])
                piv = r
        if big == 0.0:
            return 0.0
        if piv != c:
            for q in range(5):
                M[c, q], M[piv, q] = M[piv, q], M[c, q]
            det = -det
        det *= M[c, c]
        for r in range(c + 1, 5):
            factor = M[r, c] / M[c, c]
            for q in range(c, 5):
                M[r, q] -= factor * M[c, q]
    return det


@njit(**_JIT)
def facet_normal(Acol, combo, out, M):
    """Generalized cross product of the 5 columns ``combo`` of A (6, n) into out (6,)."""
    for k in range(6):
        rr = 0
        for r in range(6):
            if r == k:
                continue
            for q in range(5):
                M[rr, q] = Acol[r, combo[q]]
            rr += 1
        sign = 1.0 if k % 2 == 0 else -1.0
        out[k] = sign * _det5(M)


@njit(**_JIT)
def _margin_one(Acol, fmin, fmax, wc, rbox, combos):
    """(capacity margin, wrench closure) of one structure matrix A (6, n)."""
    n = Acol.shape[1]
    c = np.empty(6)
    M = np.empty((5, 5))
    proj = np.empty(n)
    margin = math.inf
    closure = True
    any_facet = False
    scale = 0.0
    for r in range(6):
        for j in range(n):
            scale = max(scale, abs(Acol[r, j]))
    for t in range(combos.shape[0]):
        facet_normal(Acol, combos[t], c, M)
        norm = math.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2 + c[3] ** 2 + c[4] ** 2 + c[5] ** 2)
        if norm < 1e-12 * scale**5:
            continue
        any_facet = True
        h_plus = 0.0
        h_minus = 0.0
        pos = False
        neg = False
        for j in range(n):
            s = 0.0
            for r in range(6):
                s += c[r] * Acol[r, j]
            proj[j] = s
            h_plus += s * (fmax[j] if s > 0 else fmin[j])
            h_minus += -s * (fmin[j] if s > 0 else fmax[j])
            if s > 1e-12 * norm * scale:
                pos = True
            elif s < -1e-12 * norm * scale:
                neg = True
        if not (pos and neg):
            closure = False
        cw = 0.0
        spread = 0.0
        for r in range(6):
            cw += c[r] * wc[r]
            spread += abs(c[r]) * rbox[r]
        margin = min(margin, (h_plus - cw - spread) / norm, (h_minus + cw - spread) / norm)
    if not any_facet:
        return -math.inf, False
    return margin, closure


@njit(parallel=True, **_JIT)
def capacity_margins(U, S, r, k, poses, fmin, fmax, wc, rbox, combos, margin, closure):
    """Per pose (N, 6): capacity margin and wrench closure; wc (N, 6) the required cable wrench centre."""
    N = poses.shape[0]
    m = U.shape[0]
    for j in prange(N):
        R = np.empty((3, 3))
        l = np.empty(m)
        nv = np.empty((m, 3))
        b = np.empty((m, 3))
        Acol = np.empty((6, m))
        rpy_to_R(poses[j, 3], poses[j, 4], poses[j, 5], R)
        cable_geometry(U, S, r, k, poses[j, :3], R, l, nv, b)
        for i in range(m):
            Acol[0, i], Acol[1, i], Acol[2, i] = -nv[i, 0], -nv[i, 1], -nv[i, 2]
            Acol[3, i] = -(b[i, 1] * nv[i, 2] - b[i, 2] * nv[i, 1])
            Acol[4, i] = -(b[i, 2] * nv[i, 0] - b[i, 0] * nv[i, 2])
            Acol[5, i] = -(b[i, 0] * nv[i, 1] - b[i, 1] * nv[i, 0])
        margin[j], closure[j] = _margin_one(Acol, fmin, fmax, wc[j], rbox, combos)


@njit(**_JIT)
def _segment_distance(p1, q1, p2, q2):
    """Minimum distance between segments [p1, q1] and [p2, q2] (Ericson, Real-Time Collision Detection)."""
    d1 = q1 - p1
    d2 = q2 - p2
    rr = p1 - p2
    a = d1 @ d1
    e = d2 @ d2
    f = d2 @ rr
    c = d1 @ rr
    b = d1 @ d2
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-300 else 0.0
    t = (b * s + f) / e if e > 1e-300 else 0.0
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0) if a > 1e-300 else 0.0
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0) if a > 1e-300 else 0.0
    diff = p1 + s * d1 - (p2 + t * d2)
    return math.sqrt(diff @ diff)


@njit(**_JIT)
def _segment_hits_box(p, q, lo, hi):
    """True if segment [p, q] (in the box's frame) passes through the open box (lo, hi)."""
    t0, t1 = 0.0, 1.0
    for a in range(3):
        d = q[a] - p[a]
        if abs(d) < 1e-300:
            if p[a] <= lo[a] or p[a] >= hi[a]:
                return False
            continue
        ta, tb = (lo[a] - p[a]) / d, (hi[a] - p[a]) / d
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 >= t1:
            return False
    return t1 - t0 > 1e-9


@njit(parallel=True, **_JIT)
def interference(U, S, r, k, poses, box_lo, box_hi, pairs, min_cable_distance, platform_hit):
    """Per pose: the least distance between cable segments (pairs (K, 2) of cables
    that share no anchor) and whether a cable passes through the platform box.

    Each cable is the segment U_i -> B_i (with a pulley, its chord, within
    the pulley radius of the free cable).
    """
    N = poses.shape[0]
    m = U.shape[0]
    for j in prange(N):
        R = np.empty((3, 3))
        l = np.empty(m)
        nv = np.empty((m, 3))
        b = np.empty((m, 3))
        rpy_to_R(poses[j, 3], poses[j, 4], poses[j, 5], R)
        cable_geometry(U, S, r, k, poses[j, :3], R, l, nv, b)
        B = np.empty((m, 3))
        for i in range(m):
            for a in range(3):
                B[i, a] = poses[j, a] + b[i, a]
        # Each cable as the segment U_i -> B_i (with a pulley: its chord, which
        # differs from the free cable by at most the pulley radius).
        T = U
        best = math.inf
        for t in range(pairs.shape[0]):
            i1, i2 = pairs[t, 0], pairs[t, 1]
            best = min(best, _segment_distance(T[i1], B[i1], T[i2], B[i2]))
        min_cable_distance[j] = best
        hit = False
        for i in range(m):
            # The cable in P coordinates: from S_i outwards to R^T (T_i - p).
            q = np.empty(3)
            for a in range(3):
                q[a] = (
                    R[0, a] * (T[i, 0] - poses[j, 0])
                    + R[1, a] * (T[i, 1] - poses[j, 1])
                    + R[2, a] * (T[i, 2] - poses[j, 2])
                )
            if _segment_hits_box(S[i], q, box_lo, box_hi):
                hit = True
                break
        platform_hit[j] = hit
