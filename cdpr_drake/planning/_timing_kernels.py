"""Compiled reachability pass of time-optimal path timing (numba); the public API is
:mod:`cdpr_drake.planning.timing`.

At each grid point k of a path the admissible (u, x) = (s_ddot, s_dot^2) form a
convex polygon P_k: the tensions' wrench-feasible set by hyperplane shifting
(every facet of the zonotope {A f : lo <= f <= hi} is a half-plane in (u, x),
since the wrench is affine in u and x), the winches' speed and acceleration,
a path speed. The polygons are built by clipping a box with each half-plane
(Sutherland-Hodgman on a convex polygon, the new edge labelled with the
constraint that made it), in scaled variables (u / U0, x / X0) so that both
axes are of order one. TOPP-RA's two passes then clip each P_k with the next
grid point's reachable interval: backward, the controllable sets K_k;
forward, the largest u at x_k.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cdpr_drake.statics._workspace_kernels import facet_normal

_JIT = dict(cache=True, nogil=True)


BOX_U, BOX_X = 0, 1
TENSION, WINCH_SPEED, WINCH_ACCELERATION, PATH_SPEED, REACH = 2, 3, 4, 5, 6
_SAME = 1e-10
"""Scaled vertices closer than this on both axes are one vertex (the polygons span about 1 on both)."""
LABEL_BASE = 100_000
"""A label is kind * LABEL_BASE + index (the cable, or the facet)."""


@njit(**_JIT)
def _clip(vu, vx, lab, n, a, b, c, label, ou, ox, olab, tol):
    """The polygon (vu, vx, lab)[:n] clipped by a u + b x <= c (a, b normalised), into (ou, ox, olab); its size."""
    m = 0
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        d0 = a * vu[i] + b * vx[i] - c
        d1 = a * vu[j] + b * vx[j] - c
        if d0 <= tol:
            ou[m], ox[m], olab[m] = vu[i], vx[i], lab[i]
            m += 1
            if d1 > tol:
                w = d0 / (d0 - d1)
                ou[m], ox[m], olab[m] = vu[i] + w * (vu[j] - vu[i]), vx[i] + w * (vx[j] - vx[i]), label
                m += 1
        elif d1 <= tol:
            w = d0 / (d0 - d1)
            ou[m], ox[m], olab[m] = vu[i] + w * (vu[j] - vu[i]), vx[i] + w * (vx[j] - vx[i]), lab[i]
            m += 1
    return m


@njit(**_JIT)
def _add(vu, vx, lab, n, a, b, c, label, tu, tx, tlab, tol):
    """Clips the polygon in place (through the scratch arrays t*) by a u + b x <= c, normalising it first."""
    norm = math.sqrt(a * a + b * b)
    if norm == 0.0:
        return n if c >= -tol else 0
    m = _clip(vu, vx, lab, n, a / norm, b / norm, c / norm, label, tu, tx, tlab, tol)
    # Copy back without vertices that repeat the one before (a clip through a vertex makes one): a
    # zero-length edge has no direction, and a half-plane taken from it would cut at random.
    out = 0
    for i in range(m):
        if out > 0 and abs(tu[i] - vu[out - 1]) <= _SAME and abs(tx[i] - vx[out - 1]) <= _SAME:
            continue
        vu[out], vx[out], lab[out] = tu[i], tx[i], tlab[i]
        out += 1
    while out > 1 and abs(vu[out - 1] - vu[0]) <= _SAME and abs(vx[out - 1] - vx[0]) <= _SAME:
        out -= 1
    return out


@njit(**_JIT)
def build_polygons(
    A, lo, hi, C, Au, Bx, dl, ddl, x_speed, path_x, a_winch, combos, U0, X0, poly_u, poly_x, poly_lab, sizes, margin0
):
    """The admissible polygon of every grid point, in scaled (u / U0, x / X0).

    Args:
        A: (K, 6, n) structure matrices (A f balances -w); lo, hi: (n,) tension limits.
        C, Au, Bx: (K, 6) the wrench w = C + Au u + Bx x the cables must balance.
        dl, ddl: (K, n) dl/ds and d2l/ds2; x_speed: (K,) x limit of the winch speeds, per cable
            folded (inf: none); path_x (K,) the path-speed limit on x (inf: none); a_winch: the winches'
            acceleration limit (inf: none).
        poly_u, poly_x, poly_lab: (K, V) out, V at least the number of constraints + 6 (a convex polygon has
            an edge per constraint at most, and the box's four); sizes (K,) out, 0 where empty.
        margin0: (K,) out, the largest tension margin (N) that holds the platform at rest there.
    """
    K, _, n = A.shape
    V = poly_u.shape[1]
    tu = np.empty(V)
    tx = np.empty(V)
    tlab = np.empty(V, np.int64)
    col = np.empty((6, n))
    c = np.empty(6)
    M = np.empty((5, 5))
    tol = 1e-12
    for k in range(K):
        vu, vx, lab = poly_u[k], poly_x[k], poly_lab[k]
        vu[0], vx[0], lab[0] = -1.0, 0.0, BOX_X * LABEL_BASE
        vu[1], vx[1], lab[1] = 1.0, 0.0, BOX_U * LABEL_BASE
        vu[2], vx[2], lab[2] = 1.0, 1.0, BOX_X * LABEL_BASE
        vu[3], vx[3], lab[3] = -1.0, 1.0, BOX_U * LABEL_BASE
        m = 4
        for r in range(6):
            for j in range(n):
                col[r, j] = A[k, r, j]
        scale = 0.0
        for r in range(6):
            for j in range(n):
                scale = max(scale, abs(col[r, j]))
        rest = math.inf
        for t in range(combos.shape[0]):
            facet_normal(col, combos[t], c, M)
            norm = math.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2 + c[3] ** 2 + c[4] ** 2 + c[5] ** 2)
            if norm < 1e-12 * scale**5:
                continue
            h_plus = 0.0
            h_minus = 0.0
            spread = 0.0
            for j in range(n):
                s = 0.0
                for r in range(6):
                    s += c[r] * col[r, j]
                h_plus += s * (hi[j] if s > 0 else lo[j])
                h_minus -= s * (lo[j] if s > 0 else hi[j])
                spread += abs(s)
            e = 0.0
            g = 0.0
            h = 0.0
            for r in range(6):
                e += c[r] * C[k, r]
                g += c[r] * Au[k, r]
                h += c[r] * Bx[k, r]
            if spread > 0:
                rest = min(rest, (h_plus + e) / spread, (h_minus - e) / spread)
            # c . (A f) = -c . w must lie in [-h_minus, h_plus].
            if m > 0:
                m = _add(vu, vx, lab, m, -g * U0, -h * X0, h_plus + e, TENSION * LABEL_BASE + t, tu, tx, tlab, tol)
            if m > 0:
                m = _add(vu, vx, lab, m, g * U0, h * X0, h_minus - e, TENSION * LABEL_BASE + t, tu, tx, tlab, tol)
        margin0[k] = rest
        for i in range(n):
            if m > 0 and math.isfinite(x_speed[k, i]):
                m = _add(vu, vx, lab, m, 0.0, X0, x_speed[k, i], WINCH_SPEED * LABEL_BASE + i, tu, tx, tlab, tol)
            if m > 0 and math.isfinite(a_winch):
                a, b = dl[k, i] * U0, ddl[k, i] * X0
                m = _add(vu, vx, lab, m, a, b, a_winch, WINCH_ACCELERATION * LABEL_BASE + i, tu, tx, tlab, tol)
                m = _add(vu, vx, lab, m, -a, -b, a_winch, WINCH_ACCELERATION * LABEL_BASE + i, tu, tx, tlab, tol)
        if m > 0 and math.isfinite(path_x[k]):
            m = _add(vu, vx, lab, m, 0.0, X0, path_x[k], PATH_SPEED * LABEL_BASE, tu, tx, tlab, tol)
        sizes[k] = m


@njit(**_JIT)
def hold_to_next(poly_u, poly_x, poly_lab, sizes, ratio):
    """Each P_k clipped by P_{k+1} seen through x_{k+1} = x_k + ratio_k u_k (scaled), in place: u_k, held over
    the interval, must also be admissible where the interval ends (TOPP-RA's interpolation scheme)."""
    K = sizes.shape[0]
    V = poly_u.shape[1]
    tu = np.empty(V)
    tx = np.empty(V)
    tlab = np.empty(V, np.int64)
    for k in range(K - 1):
        n1 = sizes[k + 1]
        if n1 < 3:  # empty or degenerate: the next point's own pass reports it
            continue
        for i in range(n1):
            j = i + 1 if i + 1 < n1 else 0
            du = poly_u[k + 1, j] - poly_u[k + 1, i]
            dx = poly_x[k + 1, j] - poly_x[k + 1, i]
            if abs(du) <= _SAME and abs(dx) <= _SAME:
                continue
            # inside (to the left of the counter-clockwise edge): dx u - du x <= dx u_i - du x_i
            c = dx * poly_u[k + 1, i] - du * poly_x[k + 1, i]
            if sizes[k] > 0:
                sizes[k] = _add(poly_u[k], poly_x[k], poly_lab[k], sizes[k], dx - du * ratio[k], -du, c,
                                poly_lab[k + 1, i], tu, tx, tlab, 1e-13)  # fmt: skip


@njit(**_JIT)
def inside(poly_u, poly_x, sizes, u, x, tol):
    """(K,) whether (u[k], x[k]) (scaled) lies in polygon k, to ``tol``."""
    K = sizes.shape[0]
    out = np.empty(K, np.bool_)
    for k in range(K):
        n = sizes[k]
        ok = n >= 3
        for i in range(n):
            j = i + 1 if i + 1 < n else 0
            du = poly_u[k, j] - poly_u[k, i]
            dx = poly_x[k, j] - poly_x[k, i]
            length = math.sqrt(du * du + dx * dx)
            if length <= _SAME:
                continue
            if du * (x[k] - poly_x[k, i]) - dx * (u[k] - poly_u[k, i]) < -tol * length:
                ok = False
                break
        out[k] = ok
    return out


@njit(**_JIT)
def _with_next(vu, vx, lab, n, ratio, lo, hi, ou, ox, olab, tu, tx, tlab):
    """P_k clipped by lo <= x + ratio u <= hi (scaled), copied into (ou, ox, olab); its size."""
    for i in range(n):
        ou[i], ox[i], olab[i] = vu[i], vx[i], lab[i]
    m = _add(ou, ox, olab, n, ratio, 1.0, hi, REACH * LABEL_BASE, tu, tx, tlab, 1e-13)
    if m > 0:
        m = _add(ou, ox, olab, m, -ratio, -1.0, -lo, REACH * LABEL_BASE, tu, tx, tlab, 1e-13)
    return m


@njit(**_JIT)
def _u_at(vu, vx, lab, n, xk, sign):
    """(sign * u, label) at the polygon's extreme u in the direction ``sign`` on the line x = xk."""
    best, best_label = -math.inf, -1
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        x0, x1 = vx[i], vx[j]
        if x1 != x0 and (x0 - xk) * (x1 - xk) <= 0.0:  # horizontal edges: their ends are on the others
            w = (xk - x0) / (x1 - x0)
            cand = sign * (vu[i] + w * (vu[j] - vu[i]))
            if cand > best:
                best, best_label = cand, lab[i]
    if best_label < 0:  # a degenerate polygon, or rounding put xk a hair outside: the nearest vertex
        near = 0
        for i in range(n):
            if abs(vx[i] - xk) < abs(vx[near] - xk):
                near = i
        best, best_label = sign * vu[near], lab[near]
    return best, best_label


@njit(**_JIT)
def _top_label(vx, lab, n):
    """The label of the constraint that bounds x from above: the polygon's top edge, or the edge leaving
    its top vertex."""
    top = 0
    for i in range(n):
        if vx[i] > vx[top]:
            top = i
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        if vx[i] >= vx[top] * (1 - 1e-12) and vx[j] >= vx[top] * (1 - 1e-12) and i != j:
            return lab[i]
    return lab[top]


@njit(**_JIT)
def reachability(poly_u, poly_x, poly_lab, sizes, ratio, x_end, K_lo, K_hi, x, u, label):
    """TOPP-RA on the polygons: controllable sets (K_lo, K_hi) backward, then the greedy forward pass.

    ratio: (K - 1,) 2 ds_k U0 / X0, the scaled x_{k+1} = x_k + ratio_k u_k. The path starts at rest and
    ends with x <= x_end. Returns the first grid point that cannot be passed (-1: none); fills x (K,),
    u (K - 1,) and label (K - 1,), the constraint that bounds each u.
    """
    K = sizes.shape[0]
    V = poly_u.shape[1]
    ou = np.empty(V)
    ox = np.empty(V)
    olab = np.empty(V, np.int64)
    tu = np.empty(V)
    tx = np.empty(V)
    tlab = np.empty(V, np.int64)
    # the end point: x in [0, x_end] within its polygon
    n = sizes[K - 1]
    if n == 0:
        return K - 1
    lo_x, hi_x = math.inf, -math.inf
    for i in range(n):
        lo_x = min(lo_x, poly_x[K - 1, i])
        hi_x = max(hi_x, poly_x[K - 1, i])
    K_lo[K - 1], K_hi[K - 1] = max(lo_x, 0.0), min(hi_x, x_end)
    if K_lo[K - 1] > K_hi[K - 1]:
        return K - 1
    for k in range(K - 2, -1, -1):
        m = _with_next(poly_u[k], poly_x[k], poly_lab[k], sizes[k], ratio[k], K_lo[k + 1], K_hi[k + 1],
                       ou, ox, olab, tu, tx, tlab)  # fmt: skip
        if m == 0:
            return k
        lo_x, hi_x = math.inf, -math.inf
        for i in range(m):
            lo_x = min(lo_x, ox[i])
            hi_x = max(hi_x, ox[i])
        K_lo[k], K_hi[k] = max(lo_x, 0.0), hi_x
    if K_lo[0] > 1e-12:
        return 0
    x[0] = 0.0
    for k in range(K - 1):
        m = _with_next(poly_u[k], poly_x[k], poly_lab[k], sizes[k], ratio[k], K_lo[k + 1], K_hi[k + 1],
                       ou, ox, olab, tu, tx, tlab)  # fmt: skip
        xk = min(max(x[k], K_lo[k]), K_hi[k])
        best, best_label = _u_at(ou, ox, olab, m, xk, 1.0)
        # Held by the controllable set: braking (u < 0) follows the least u each point allows, so name what
        # bounds that; cruising (u >= 0) at the top of the set, what bounds x there.
        if best_label // LABEL_BASE == REACH:
            if best < 0.0:
                best_label = _u_at(poly_u[k], poly_x[k], poly_lab[k], sizes[k], xk, -1.0)[1]
            else:
                best_label = _top_label(poly_x[k], poly_lab[k], sizes[k])
        u[k], label[k] = best, best_label
        x[k + 1] = min(max(xk + ratio[k] * best, K_lo[k + 1]), K_hi[k + 1])
        x[k] = xk
    return -1
