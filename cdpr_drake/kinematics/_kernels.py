"""Compiled inner loops of the kinematics (numba).

Private: the public API is :mod:`cdpr_drake.kinematics.loop_closure`. Everything here works
on plain float64 arrays:

    U (n, 3)  frame anchors U_i in W           S (n, 3)  platform anchors S_i in P
    r (n,)    pulley radii (0: point anchor)   k (n, 3)  unit pulley axes in W
    p (3,)    p_WPo, platform origin in W      R (3, 3)  R_WP

Cable geometry, for each cable i with B_i = p + R S_i (the platform anchor in W):
  * point anchor: l_i = |B_i - U_i|, n_i = (B_i - U_i) / l_i (paper eq. 1);
  * pulley of radius r_i swivelling about k_i through U_i: the cable enters at
    U_i travelling along k_i, wraps the pulley by beta_i and leaves it
    tangentially at T_i; l_i = r_i beta_i + |B_i - T_i| and n_i = (B_i - T_i)/|.|.
n_i points from the frame to the platform (the paper's convention) and is the
gradient of l_i with respect to B_i in both cases.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_JIT = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")

# What check_values finds in an array (0: every value finite and within [lo, hi]).
VALUES_OK = 0
VALUES_NOT_FINITE = 1
VALUES_BELOW = 2
VALUES_ABOVE = 3

# Status codes of fk_solve.
FK_CONVERGED = 0
FK_MAX_ITERATIONS = 1
FK_EMPTY_BOX = 2


@njit(**_JIT)
def rpy_to_R(roll, pitch, yaw, R):
    """R = Rz(yaw) Ry(pitch) Rx(roll) (Drake's RollPitchYaw), written into R (3, 3)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    R[0, 0] = cy * cp
    R[0, 1] = cy * sp * sr - sy * cr
    R[0, 2] = cy * sp * cr + sy * sr
    R[1, 0] = sy * cp
    R[1, 1] = sy * sp * sr + cy * cr
    R[1, 2] = sy * sp * cr - cy * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr


@njit(**_JIT)
def R_to_rpy(R, out):
    """Inverse of rpy_to_R for |pitch| < pi/2; writes [roll, pitch, yaw] into out[3:6]."""
    out[3] = math.atan2(R[2, 1], R[2, 2])
    out[4] = math.atan2(-R[2, 0], math.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2))
    out[5] = math.atan2(R[1, 0], R[0, 0])


@njit(**_JIT)
def cable_geometry(U, S, r, k, p, R, l, n, b):
    """Cable lengths l (n,), unit vectors n (n, 3) and b = R S_i (n, 3) in W."""
    m = U.shape[0]
    for i in range(m):
        b0 = R[0, 0] * S[i, 0] + R[0, 1] * S[i, 1] + R[0, 2] * S[i, 2]
        b1 = R[1, 0] * S[i, 0] + R[1, 1] * S[i, 1] + R[1, 2] * S[i, 2]
        b2 = R[2, 0] * S[i, 0] + R[2, 1] * S[i, 1] + R[2, 2] * S[i, 2]
        b[i, 0], b[i, 1], b[i, 2] = b0, b1, b2
        v0 = p[0] + b0 - U[i, 0]
        v1 = p[1] + b1 - U[i, 1]
        v2 = p[2] + b2 - U[i, 2]
        ri = r[i]
        if ri <= 0.0:
            li = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            l[i] = li
            inv = 1.0 / li if li > 0.0 else 0.0
            n[i, 0], n[i, 1], n[i, 2] = v0 * inv, v1 * inv, v2 * inv
            continue
        # Pulley: coordinates of B in the pulley plane spanned by u (radial) and k.
        k0, k1, k2 = k[i, 0], k[i, 1], k[i, 2]
        vk = v0 * k0 + v1 * k1 + v2 * k2
        w0, w1, w2 = v0 - vk * k0, v1 - vk * k1, v2 - vk * k2
        wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if wn > 1e-15:
            u0, u1, u2 = w0 / wn, w1 / wn, w2 / wn
        else:  # B on the swivel axis: any radial direction will do.
            if abs(k0) < 0.9:
                u0, u1, u2 = 0.0, -k2, k1
            else:
                u0, u1, u2 = -k2, 0.0, k0
            un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            u0, u1, u2 = u0 / un, u1 / un, u2 / un
        bu = wn - ri
        bk = vk
        d = math.sqrt(bu * bu + bk * bk)
        if d <= ri:  # B inside the pulley: no tangent; take the straight segment.
            d = ri * (1.0 + 1e-12)
        lf = math.sqrt(d * d - ri * ri)
        # Tangent point T = C + r (cos(th) u + sin(th) k), th = atan2(bk, bu) + acos(r/d).
        cphi, sphi = bu / d, bk / d
        ca, sa = ri / d, lf / d
        cth = cphi * ca - sphi * sa
        sth = sphi * ca + cphi * sa
        beta = math.pi - math.atan2(sth, cth)
        if beta < 0.0:
            beta += 2.0 * math.pi
        l[i] = ri * beta + lf
        # B - T in the plane, then in W.
        tu = bu - ri * cth
        tk = bk - ri * sth
        inv = 1.0 / lf if lf > 0.0 else 0.0
        n[i, 0] = (tu * u0 + tk * k0) * inv
        n[i, 1] = (tu * u1 + tk * k1) * inv
        n[i, 2] = (tu * u2 + tk * k2) * inv


@njit(**_JIT)
def _ik_one(U, S, r, k, pose, l, n, b, R):
    rpy_to_R(pose[3], pose[4], pose[5], R)
    cable_geometry(U, S, r, k, pose[:3], R, l, n, b)


@njit(**_JIT)
def ik_batch_serial(U, S, r, k, poses, out_l, out_n):
    """Batched IK, one thread: poses (N, 6) -> out_l (N, n), out_n (N, n, 3)."""
    m = U.shape[0]
    b = np.empty((m, 3))
    R = np.empty((3, 3))
    for j in range(poses.shape[0]):
        _ik_one(U, S, r, k, poses[j], out_l[j], out_n[j], b, R)


@njit(parallel=True, **_JIT)
def ik_batch_parallel(U, S, r, k, poses, out_l, out_n):
    """Batched IK over all cores, in chunks: same contract as ik_batch_serial."""
    m = U.shape[0]
    N = poses.shape[0]
    chunk = 4096
    n_chunks = (N + chunk - 1) // chunk
    for c in prange(n_chunks):
        b = np.empty((m, 3))
        R = np.empty((3, 3))
        for j in range(c * chunk, min(N, (c + 1) * chunk)):
            _ik_one(U, S, r, k, poses[j], out_l[j], out_n[j], b, R)


@njit(**_JIT)
def jacobian_from_geometry(n, b, J):
    """J (n, 6) rows [n_i^T, (b_i x n_i)^T] (paper eq. 2), b_i = R S_i."""
    for i in range(n.shape[0]):
        J[i, 0], J[i, 1], J[i, 2] = n[i, 0], n[i, 1], n[i, 2]
        J[i, 3] = b[i, 1] * n[i, 2] - b[i, 2] * n[i, 1]
        J[i, 4] = b[i, 2] * n[i, 0] - b[i, 0] * n[i, 2]
        J[i, 5] = b[i, 0] * n[i, 1] - b[i, 1] * n[i, 0]


@njit(**_JIT)
def _cholesky_solve6(A, g, x):
    """Solves A x = g for symmetric positive definite A (6, 6); False if not SPD."""
    L = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            s = A[i, j]
            for q in range(j):
                s -= L[i, q] * L[j, q]
            if i == j:
                if s <= 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    y = np.empty(6)
    for i in range(6):
        s = g[i]
        for q in range(i):
            s -= L[i, q] * y[q]
        y[i] = s / L[i, i]
    for i in range(5, -1, -1):
        s = y[i]
        for q in range(i + 1, 6):
            s -= L[q, i] * x[q]
        x[i] = s / L[i, i]
    return True


@njit(**_JIT)
def _exp_times(w, R, out):
    """out = exp([w]x) R (Rodrigues)."""
    th = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    E = np.empty((3, 3))
    if th < 1e-12:
        a, c = 1.0, 0.5
    else:
        a, c = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
    x, y, z = w[0], w[1], w[2]
    E[0, 0] = 1.0 - c * (y * y + z * z)
    E[0, 1] = -a * z + c * x * y
    E[0, 2] = a * y + c * x * z
    E[1, 0] = a * z + c * x * y
    E[1, 1] = 1.0 - c * (x * x + z * z)
    E[1, 2] = -a * x + c * y * z
    E[2, 0] = -a * y + c * x * z
    E[2, 1] = a * x + c * y * z
    E[2, 2] = 1.0 - c * (x * x + y * y)
    for i in range(3):
        for j in range(3):
            out[i, j] = E[i, 0] * R[0, j] + E[i, 1] * R[1, j] + E[i, 2] * R[2, j]


@njit(**_JIT)
def _cost(U, S, r, k, lm, p, R, l, n, b):
    cable_geometry(U, S, r, k, p, R, l, n, b)
    c = 0.0
    for i in range(lm.shape[0]):
        e = l[i] - lm[i]
        c += e * e
    return c


@njit(**_JIT)
def pott_box_centre(U, S, lm, out):
    """Centre of Pott's box intersection (see :func:`pott_box`) into out[0:3]; False if it is empty."""
    lo = np.empty(3)
    hi = np.empty(3)
    ok = pott_box(U, S, lm, lo, hi)
    for a in range(3):
        out[a] = 0.5 * (lo[a] + hi[a])
    return ok


@njit(**_JIT)
def fk_solve(U, S, r, k, lm, x0, max_iter, step_tol, out):
    """Levenberg-Marquardt on r_i = l_i(x) - lm_i (paper eq. 3), from pose x0 (6,).

    The update is on the manifold: p <- p + dp, R <- exp([dw]x) R, with the
    analytic Jacobian d r / d[dp; dw] = J (paper eq. 2). Marquardt scaling
    (diag of J^T J) handles the badly scaled rotation of small platforms.
    Writes the pose into out[0:6]; returns (status, iterations, rms residual).
    """
    m = U.shape[0]
    l = np.empty(m)
    nv = np.empty((m, 3))
    b = np.empty((m, 3))
    J = np.empty((m, 6))
    p = x0[:3].copy()
    R = np.empty((3, 3))
    rpy_to_R(x0[3], x0[4], x0[5], R)
    p_t = np.empty(3)
    R_t = np.empty((3, 3))
    H = np.empty((6, 6))
    Hd = np.empty((6, 6))
    g = np.empty(6)
    dx = np.empty(6)
    cost = _cost(U, S, r, k, lm, p, R, l, nv, b)
    lam = -1.0
    nu = 2.0
    status = FK_MAX_ITERATIONS
    it = 0
    resets = 0
    while it < max_iter:
        it += 1
        jacobian_from_geometry(nv, b, J)
        for a in range(6):
            s = 0.0
            for i in range(m):
                s += J[i, a] * (l[i] - lm[i])
            g[a] = -s
            for c in range(a, 6):
                s = 0.0
                for i in range(m):
                    s += J[i, a] * J[i, c]
                H[a, c] = s
                H[c, a] = s
        if lam < 0.0:
            dmax = 0.0
            for a in range(6):
                dmax = max(dmax, H[a, a])
            lam = 1e-6 * dmax
        accepted = False
        while not accepted:
            for a in range(6):
                for c in range(6):
                    Hd[a, c] = H[a, c]
                Hd[a, a] += lam * (H[a, a] + 1e-12)
            if not _cholesky_solve6(Hd, g, dx):
                lam *= nu
                nu *= 2.0
                continue
            for a in range(3):
                p_t[a] = p[a] + dx[a]
            _exp_times(dx[3:], R, R_t)
            cost_t = _cost(U, S, r, k, lm, p_t, R_t, l, nv, b)
            if cost_t <= cost:
                accepted = True
                p[:] = p_t
                R[:, :] = R_t
                cost = cost_t
                lam = max(lam / 3.0, 1e-300)
                nu = 2.0
            else:
                lam *= nu
                nu *= 2.0
                if lam > 1e30:
                    break
        if not accepted:  # no descent possible: at a (least-squares) minimum
            _cost(U, S, r, k, lm, p, R, l, nv, b)
            status = FK_CONVERGED
            break
        step = 0.0
        for a in range(6):
            step += dx[a] * dx[a]
        if cost == 0.0:
            status = FK_CONVERGED
            break
        if math.sqrt(step) < step_tol:
            if lam < 1e-3:
                status = FK_CONVERGED
                break
            # A small step under a large damping is small because of lam, not because x is done:
            # converged only if the (nearly) undamped Gauss-Newton step is small too.
            for a in range(6):
                for c in range(6):
                    Hd[a, c] = H[a, c]
                Hd[a, a] += 1e-12 * (H[a, a] + 1e-12)
            if not _cholesky_solve6(Hd, g, dx):
                status = FK_CONVERGED
                break
            step = 0.0
            for a in range(6):
                step += dx[a] * dx[a]
            if math.sqrt(step) < step_tol or resets == 3:  # (a step rounding cannot verify: done)
                status = FK_CONVERGED
                break
            lam = 1e-6  # far from done: let the next steps be Gauss-Newton's
            resets += 1
    out[0], out[1], out[2] = p[0], p[1], p[2]
    R_to_rpy(R, out)
    return status, it, math.sqrt(cost / m)


# Orientations (roll, pitch, yaw offsets from the first start's, rad) of the
# restarts: each is tried at every start position before the next one.
_START_RPY = np.deg2rad(
    np.array(
        [
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 30.0],
            [0.0, 0.0, -30.0],
            [30.0, 0.0, 0.0],
            [-30.0, 0.0, 0.0],
            [0.0, 30.0, 0.0],
            [0.0, -30.0, 0.0],
            [0.0, 0.0, 90.0],
            [0.0, 0.0, -90.0],
            [0.0, 0.0, 180.0],
        ]
    )
)


@njit(**_JIT)
def pott_box(U, S, lm, lo, hi):
    """The intersection [lo, hi] of the boxes |p - U_i|_inf <= l_i + |S_i| (Pott); False if empty."""
    ok = True
    for a in range(3):
        lo[a], hi[a] = -1e300, 1e300
        for i in range(U.shape[0]):
            rad = lm[i] + math.sqrt(S[i, 0] ** 2 + S[i, 1] ** 2 + S[i, 2] ** 2)
            lo[a] = max(lo[a], U[i, a] - rad)
            hi[a] = min(hi[a], U[i, a] + rad)
        if lo[a] > hi[a]:
            ok = False
    return ok


@njit(**_JIT)
def _start_position(q, upper, lo, hi, z_top, x0):
    """Start position q (0..8) of the global search in Pott's box [lo, hi], written into x0[0:3].

    q = 0 is the centre of the region searched, q = 1..8 the centres of its
    octants. The region is the part of the box below the highest frame anchor
    (z <= z_top), or with ``upper`` the part above it; a box wholly above
    z_top is searched whole.
    """
    zlo, zhi = lo[2], min(hi[2], z_top)
    if upper:
        zlo, zhi = max(lo[2], z_top), hi[2]
    elif zlo > zhi:
        zhi = hi[2]
    if q == 0:
        f0 = f1 = f2 = 0.5
    else:
        q -= 1
        f0 = 0.25 + 0.5 * (q & 1)
        f1 = 0.25 + 0.5 * ((q >> 1) & 1)
        f2 = 0.25 + 0.5 * ((q >> 2) & 1)
    x0[0] = lo[0] + f0 * (hi[0] - lo[0])
    x0[1] = lo[1] + f1 * (hi[1] - lo[1])
    x0[2] = zlo + f2 * (zhi - zlo)


@njit(**_JIT)
def fk_global(U, S, r, k, lm, rpy0, z_top, max_starts, max_iter, step_tol, tol, out):
    """Cold FK, global in practice: Levenberg-Marquardt from up to ``max_starts`` starts in Pott's box.

    Starts are deterministic (:func:`_start_position`): the 9 positions below
    the highest frame anchor (a platform above every anchor cannot be held
    against gravity) with orientation rpy0, then with each offset of
    _START_RPY in turn; then the same above the highest anchor. The search stops at the first pose whose RMS
    residual is <= tol (a pose with these lengths) and otherwise keeps the
    best. Writes the pose into out[0:6]; returns (status, iterations, rms
    residual, starts used); status FK_EMPTY_BOX if no pose can have the lengths.
    """
    lo = np.empty(3)
    hi = np.empty(3)
    x0 = np.empty(6)
    trial = np.empty(6)
    if not pott_box(U, S, lm, lo, hi):
        for a in range(3):
            out[a] = 0.5 * (lo[a] + hi[a])
            out[3 + a] = rpy0[a]
        return FK_EMPTY_BOX, 0, math.nan, 0
    per_region = 9 * _START_RPY.shape[0]
    regions = 2 if hi[2] > z_top and lo[2] < z_top else 1
    best_status, best_res, total = FK_MAX_ITERATIONS, math.inf, 0
    starts = 0
    for s in range(min(max_starts, regions * per_region)):
        _start_position(s % 9, s >= per_region, lo, hi, z_top, x0)
        o = (s % per_region) // 9
        for a in range(3):
            x0[3 + a] = rpy0[a] + _START_RPY[o, a]
        st, it, rr = fk_solve(U, S, r, k, lm, x0, max_iter, step_tol, trial)
        starts += 1
        total += it
        if rr < best_res:
            best_status, best_res = st, rr
            out[:] = trial
        if best_res <= tol:
            break
    return best_status, total, best_res, starts


@njit(**_JIT)
def fk_warm(U, S, r, k, lm, x0, fallback, rpy0, z_top, max_starts, max_iter, step_tol, tol, out):
    """FK warm-started from x0 (6,); with ``fallback`` a solve whose residual is above tol is
    redone by :func:`fk_global` and the better fit kept (a consistent pose before all).

    Same outputs as :func:`fk_global`.
    """
    st, it, rr = fk_solve(U, S, r, k, lm, x0, max_iter, step_tol, out)
    ns = 1
    if fallback and not rr <= tol:
        trial = np.empty(6)
        st2, it2, rr2, ns2 = fk_global(U, S, r, k, lm, rpy0, z_top, max_starts, max_iter, step_tol, tol, trial)
        it += it2
        ns += ns2
        if st2 != FK_EMPTY_BOX and (rr2 <= tol or rr2 < rr):
            st, rr = st2, rr2
            out[:] = trial
    return st, it, rr, ns


@njit(**_JIT)
def fk_batch(
    U,
    S,
    r,
    k,
    lms,
    x0s,
    cold,
    track,
    fallback,
    rpy0,
    z_top,
    max_starts,
    max_iter,
    step_tol,
    tol,
    out,
    status,
    iters,
    res,
    starts,
):
    """FK over rows of lms (N, n); per row: status, iterations, rms residual, starts.

    cold: the global search (:func:`fk_global`) from Pott's box; otherwise
    :func:`fk_warm` from x0s[j]; track: row j > 0 warm-starts from row j - 1's solution.
    """
    for j in range(lms.shape[0]):
        if cold and not (track and j > 0):
            st, it, rr, ns = fk_global(U, S, r, k, lms[j], rpy0, z_top, max_starts, max_iter, step_tol, tol, out[j])
        else:
            x0 = out[j - 1].copy() if (track and j > 0) else x0s[j]
            st, it, rr, ns = fk_warm(
                U, S, r, k, lms[j], x0, fallback, rpy0, z_top, max_starts, max_iter, step_tol, tol, out[j]
            )
        status[j], iters[j], res[j], starts[j] = st, it, rr, ns


@njit(parallel=True, **_JIT)
def fk_batch_parallel(U, S, r, k, lms, x0s, cold, fallback, rpy0, z_top, max_starts, max_iter, step_tol, tol,
                      out, status, iters, res, starts):  # fmt: skip
    """:func:`fk_batch` without tracking, its rows on every core (each row's solve is independent)."""
    for j in prange(lms.shape[0]):
        if cold:
            st, it, rr, ns = fk_global(U, S, r, k, lms[j], rpy0, z_top, max_starts, max_iter, step_tol, tol, out[j])
        else:
            st, it, rr, ns = fk_warm(
                U, S, r, k, lms[j], x0s[j], fallback, rpy0, z_top, max_starts, max_iter, step_tol, tol, out[j]
            )
        status[j], iters[j], res[j], starts[j] = st, it, rr, ns


@njit(**_JIT)
def jacobian_batch(U, S, r, k, poses, out_J):
    """J (N, n, 6) at poses (N, 6) (paper eq. 2)."""
    m = U.shape[0]
    l = np.empty(m)
    nv = np.empty((m, 3))
    b = np.empty((m, 3))
    R = np.empty((3, 3))
    for j in range(poses.shape[0]):
        _ik_one(U, S, r, k, poses[j], l, nv, b, R)
        jacobian_from_geometry(nv, b, out_J[j])


@njit(**_JIT)
def rotation_batch(rpy, out_R):
    """R_WP (N, 3, 3) for roll-pitch-yaw rows (N, 3)."""
    for j in range(rpy.shape[0]):
        rpy_to_R(rpy[j, 0], rpy[j, 1], rpy[j, 2], out_R[j])


@njit(**_JIT)
def ik_with_rates(U, S, r, k, pose, pose_dot, l, l_dot):
    """l (n,) and l_dot (n,) at pose (6,) moving with pose_dot = [p_dot; rpy_dot] (6,).

    The angular velocity in W is w = E(rpy) rpy_dot for R = Rz Ry Rx, and
    l_dot_i = n_i . (v + w x R S_i) (paper eq. 2).
    """
    m = U.shape[0]
    R = np.empty((3, 3))
    nv = np.empty((m, 3))
    b = np.empty((m, 3))
    rpy_to_R(pose[3], pose[4], pose[5], R)
    cable_geometry(U, S, r, k, pose[:3], R, l, nv, b)
    cp, sp = math.cos(pose[4]), math.sin(pose[4])
    cy, sy = math.cos(pose[5]), math.sin(pose[5])
    rd, pd, yd = pose_dot[3], pose_dot[4], pose_dot[5]
    w0 = cy * cp * rd - sy * pd
    w1 = sy * cp * rd + cy * pd
    w2 = -sp * rd + yd
    for i in range(m):
        vb0 = pose_dot[0] + w1 * b[i, 2] - w2 * b[i, 1]
        vb1 = pose_dot[1] + w2 * b[i, 0] - w0 * b[i, 2]
        vb2 = pose_dot[2] + w0 * b[i, 1] - w1 * b[i, 0]
        l_dot[i] = nv[i, 0] * vb0 + nv[i, 1] * vb1 + nv[i, 2] * vb2


@njit(**_JIT)
def check_values(values, lo, hi):
    """One pass over ``values`` (1-D): :data:`VALUES_OK`, or the first fault met (not finite, below lo, above hi)."""
    for i in range(values.shape[0]):
        v = values[i]
        if not math.isfinite(v):
            return VALUES_NOT_FINITE
        if v < lo:
            return VALUES_BELOW
        if v > hi:
            return VALUES_ABOVE
    return VALUES_OK


@njit(**_JIT)
def fk_one(
    U, S, r, k, lm, x0, warm, fallback, rpy0, z_top, max_starts, max_iter, step_tol, tol, max_length, pose_limit, out
):
    """One FK solve with its inputs checked in the same call (the single-call path of the Python API).

    Returns (check, status, iterations, residual, starts): ``check`` is
    :func:`check_values` of lm against [0, max_length], then (warm) of x0
    against [-pose_limit, pose_limit], plus 10 for a fault in x0; nothing is
    solved unless it is VALUES_OK. Then :func:`fk_warm` from x0 when ``warm``,
    else :func:`fk_global`.
    """
    check = check_values(lm, 0.0, max_length)
    if check == VALUES_OK and warm:
        guess = check_values(x0, -pose_limit, pose_limit)
        check = VALUES_OK if guess == VALUES_OK else 10 + guess
    if check != VALUES_OK:
        return check, FK_EMPTY_BOX, 0, np.inf, 0
    if warm:
        st, it, rr, ns = fk_warm(U, S, r, k, lm, x0, fallback, rpy0, z_top, max_starts, max_iter, step_tol, tol, out)
    else:
        st, it, rr, ns = fk_global(U, S, r, k, lm, rpy0, z_top, max_starts, max_iter, step_tol, tol, out)
    return VALUES_OK, st, it, rr, ns
