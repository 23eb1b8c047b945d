"""Irvine's elastic catenary: a heavy, elastic cable hanging between its frame end A and platform end B.

The cable has unstretched length L0 (m), axial stiffness EA (N) and weight w
per unstretched metre (N/m); z is up. It lies in the vertical plane through A
and B; with h >= 0 the horizontal span and v the rise from A to B,

    h = H L0 / EA + (H / w) [asinh(V / H) - asinh((V - W) / H)],
    v = L0 (V - W / 2) / EA + (1 / w) [sqrt(H^2 + V^2) - sqrt(H^2 + (V - W)^2)],

(Irvine, Cable Structures, 1981, eqs. 2.33-2.34, with the Lagrangian
coordinate from A), W = w L0, where (H, V) is the force the platform applies
to the cable at B (H along the horizontal direction from A to B, V up). The
cable then pulls the platform with f_B_W = -(H e_h + V e_z) and the frame with
f_A_W = H e_h + (V - W) e_z. Both equations are evaluated in forms without
cancellation as w -> 0 (they become the straight elastic cable's, exactly at
w = 0), and are solved for (H, V) by a safeguarded Newton method on the
flexibility matrix (symmetric: dh/dV = dv/dH), warm-started when a previous
solution is given. A vertical chord (h = 0) is solved in closed form.

The kernels are compiled (numba); :func:`elastic_catenary` is the Python face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import CableModelError
from cdpr_drake.common.input_checks import MAX_COORDINATE

_JIT = dict(cache=True, nogil=True, error_model="numpy")
MAX_ITERATIONS = 60
VERTICAL_TOL = 1e-13  # a chord whose horizontal span is below this fraction of its length is vertical


@njit(**_JIT)
def _asinhc(x):
    """asinh(x) / x, 1 at 0."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.asinh(x) / x


@njit(**_JIT)
def _dphi(x):
    """d/dx [asinh(x) - x / sqrt(1 + x^2)] = x^2 / (1 + x^2)^(3/2)."""
    q = 1.0 + x * x
    return x * x / (q * math.sqrt(q))


@njit(**_JIT)
def catenary_span(H, V, L0, EA, w, out):
    """The span (h, v) of the cable under the end force (H, V) at B, and its flexibility.

    out (6,): [h, v, dh/dH, dh/dV, dv/dH, dv/dV] (m, m/N). H >= 0.
    """
    W = w * L0
    TB = math.sqrt(H * H + V * V)
    TA = math.sqrt(H * H + (V - W) * (V - W))
    e = L0 / EA
    if W <= 0.0 or H <= 0.0:
        if W <= 0.0:  # the straight elastic cable
            if TB <= 0.0:
                out[0], out[1] = 0.0, 0.0
                out[2], out[3], out[4], out[5] = e, 0.0, 0.0, e
                return
            ux, uz = H / TB, V / TB
            out[0] = H * e + L0 * ux
            out[1] = V * e + L0 * uz
            g = L0 / TB
            out[2] = e + g * (1.0 - ux * ux)
            out[3] = -g * ux * uz
            out[4] = out[3]
            out[5] = e + g * (1.0 - uz * uz)
            return
        # H = 0: a vertical cable; (|V| - |V - W|) / w in closed form
        out[0] = 0.0
        if V >= W:
            out[1] = e * (V - W / 2) + L0
        elif V <= 0.0:
            out[1] = e * (V - W / 2) - L0
        else:
            out[1] = e * (V - W / 2) + (2.0 * V - W) / w
        out[2], out[3], out[4] = e, 0.0, 0.0  # dh/dH is not used: a vertical chord is solved in closed form
        out[5] = e + (0.0 if (V >= W or V <= 0.0) else 2.0 / w)
        return
    a, b = V / H, (V - W) / H
    # h: (H / w) [asinh a - asinh b], without cancellation when a, b have the same sign
    if a * b > 0.0:
        sa, sb = math.sqrt(1.0 + a * a), math.sqrt(1.0 + b * b)
        D = a * sb + b * sa
        X = (W / H) * (a + b) / D
        arc = L0 * (a + b) / D * _asinhc(X)
    else:
        arc = (H / w) * (math.asinh(a) - math.asinh(b))
    out[0] = H * e + arc
    out[1] = e * (V - W / 2) + L0 * (2.0 * V - W) / (TA + TB)
    # the flexibility
    if abs(a - b) < 0.1:
        m = 0.5 * (a + b)
        dphi = (L0 / H) * (_dphi(a) + 4.0 * _dphi(m) + _dphi(b)) / 6.0
    else:
        dphi = (math.asinh(a) - a / math.sqrt(1.0 + a * a) - math.asinh(b) + b / math.sqrt(1.0 + b * b)) / w
    out[2] = e + dphi
    out[3] = L0 * H * (W - 2.0 * V) / (TA * TB * (TA + TB))
    out[4] = out[3]
    if V * (V - W) > 0.0:
        out[5] = e + L0 * H * H * (2.0 * V - W) / (TA * TB * (V * TA + (V - W) * TB))
    else:
        out[5] = e + (V / TB - (V - W) / TA) / w


@njit(**_JIT)
def _vertical(v, L0, EA, w):
    """V of a vertical cable (H = 0) spanning a rise v."""
    W = w * L0
    e = L0 / EA
    V = (v - L0) / e + W / 2  # hanging up from A, taut: V >= W
    if V >= W:
        return V
    V = (v + L0) / e + W / 2  # hanging down from A: V <= 0
    if V <= 0.0:
        return V
    return (v + W / w + e * W / 2) / (2.0 / w + e)  # folded (part of it slack)


@njit(**_JIT)
def catenary_solve(h, v, L0, EA, w, H0, V0, out):
    """Solves the catenary for the end force (H, V) at B; returns the number of iterations (-1: failed).

    Args:
        h, v: the chord's horizontal span (>= 0) and rise from A to B (m).
        L0, EA, w: unstretched length (m), axial stiffness (N), weight per unstretched metre (N/m).
        H0, V0: a warm start (the previous solution); H0 <= 0 asks for a cold start.
        out (2,): [H, V] (N).
    """
    c = math.sqrt(h * h + v * v)
    W = w * L0
    if L0 <= 0.0:
        out[0], out[1] = 0.0, 0.0
        return -1
    if w <= 0.0:  # the straight elastic cable, in closed form
        T = EA * (c - L0) / L0 if c > L0 else 0.0
        out[0], out[1] = (T * h / c, T * v / c) if c > 0.0 else (0.0, 0.0)
        return 0
    if h <= VERTICAL_TOL * max(c, L0):
        out[0], out[1] = 0.0, _vertical(v, L0, EA, w)
        return 0
    if H0 > 0.0:
        H, V = H0, V0
    else:
        T = EA * (c - L0) / L0 if c > L0 else 0.0
        if L0 * L0 > c * c:
            lam = math.sqrt(max(3.0 * ((L0 * L0 - v * v) / (h * h) - 1.0), 1e-4))
        else:
            lam = 0.2
        H = max(T * h / c, w * h / (2.0 * lam), 1e-9 * EA * h / c)
        V = H * v / h + W / 2
    s = np.empty(6)
    catenary_span(H, V, L0, EA, w, s)
    rx, rz = s[0] - h, s[1] - v
    r = math.sqrt(rx * rx + rz * rz)
    scale = c + L0
    for it in range(1, MAX_ITERATIONS + 1):
        det = s[2] * s[5] - s[3] * s[4]
        dH = -(s[5] * rx - s[3] * rz) / det
        dV = -(-s[4] * rx + s[2] * rz) / det
        alpha = 1.0
        for _ in range(40):  # keep H > 0; accept a step that lowers the residual
            Hn = H + alpha * dH
            if Hn <= 0.1 * H:
                Hn = 0.1 * H
            Vn = V + alpha * dV
            catenary_span(Hn, Vn, L0, EA, w, s)
            rxn, rzn = s[0] - h, s[1] - v
            rn = math.sqrt(rxn * rxn + rzn * rzn)
            if rn < r or rn <= 1e-15 * scale:
                break
            alpha *= 0.5
        step = math.sqrt((Hn - H) ** 2 + (Vn - V) ** 2)
        H, V, rx, rz, r = Hn, Vn, rxn, rzn, rn
        if step <= 1e-12 * math.sqrt(H * H + V * V) + 1e-300 or r <= 4e-16 * scale:
            out[0], out[1] = H, V
            return it
    out[0], out[1] = H, V
    return -1 if r > 1e-9 * scale else MAX_ITERATIONS


@njit(**_JIT)
def _for_tension_from(h, v, T_B, EA, w, L0, H0, V0, out):
    """Newton on L0 for :func:`catenary_for_tension` from L0 and the catenary (H0, V0) (H0 <= 0: cold)."""
    HV = np.empty(2)
    HV[0], HV[1] = H0, V0
    s = np.empty(6)
    # The tension resolves to about EA times the round-off of a strain: ask for no more.
    tol = 1e-11 * max(T_B, 1.0) + 1e-13 * EA
    for it in range(1, MAX_ITERATIONS + 1):
        if catenary_solve(h, v, L0, EA, w, HV[0], HV[1], HV) < 0:
            break
        H, V = HV[0], HV[1]
        TB = math.sqrt(H * H + V * V)
        g = TB - T_B
        if abs(g) <= tol:
            out[0], out[1], out[2] = H, V, L0
            return it
        W = w * L0
        TA = math.sqrt(H * H + (V - W) * (V - W))
        k = 1.0 / EA + (1.0 / TA if TA > 0 else 0.0)
        catenary_span(H, V, L0, EA, w, s)
        # d(H, V) = -F^-1 d(h, v)/dL0 dL0 keeps the span
        gx, gz = k * H, k * (V - W)
        det = s[2] * s[5] - s[3] * s[4]
        dH = -(s[5] * gx - s[3] * gz) / det
        dV = -(-s[4] * gx + s[2] * gz) / det
        dT = (H * dH + V * dV) / TB if TB > 0 and H > 0 else -EA / L0
        if dT >= 0.0:
            dT = -EA / L0
        L0 = min(max(L0 - g / dT, 0.5 * L0), 2.0 * L0)
    out[0], out[1], out[2] = HV[0], HV[1], L0
    return -1


@njit(**_JIT)
def catenary_for_tension(h, v, T_B, EA, w, out):
    """The catenary whose platform end carries the tension T_B (N): out (3,) = [H, V, L0].

    ``out`` is also the warm start: with out[2] > 0 and out[0] > 0 on entry (a nearby solution),
    Newton starts from it (and from the straight cable if that fails); otherwise from the straight cable.

    Newton on L0 (the tension at B falls as L0 grows), each step a warm-started
    :func:`catenary_solve`; dT_B/dL0 from the flexibility, since with (H, V)
    held at B a longer cable adds its length at A: d(h, v)/dL0 = (1/EA + 1/T_A) (H, V - W).
    Returns the iterations, -1 if it failed (no catenary of that tension spans the chord: a heavy
    cable hanging below its platform end needs more than its hanging weight).
    """
    if out[2] > 0.0 and out[0] > 0.0:
        it = _for_tension_from(h, v, T_B, EA, w, out[2], out[0], out[1], out)
        if it >= 0:
            return it
    c = math.sqrt(h * h + v * v)
    return _for_tension_from(h, v, T_B, EA, w, c / (1.0 + T_B / EA), -1.0, 0.0, out)


@njit(**_JIT)
def catenary_ends(p_WA, p_WB, H, V, L0, w, f_A_W, f_B_W):
    """The end forces (3,) in W of the catenary (H, V) from A to B: f_A_W on the frame, f_B_W on the platform."""
    dx, dy = p_WB[0] - p_WA[0], p_WB[1] - p_WA[1]
    h = math.sqrt(dx * dx + dy * dy)
    ex, ey = (dx / h, dy / h) if h > 0.0 else (0.0, 0.0)
    W = w * L0
    f_A_W[0], f_A_W[1], f_A_W[2] = H * ex, H * ey, V - W
    f_B_W[0], f_B_W[1], f_B_W[2] = -H * ex, -H * ey, -V


@njit(**_JIT)
def catenary_point(H, V, L0, EA, w, s):
    """(x, z) (m) of the material point s (m of unstretched cable from A) of the catenary (H, V)."""
    out = np.empty(6)
    catenary_span(H, V - w * (L0 - s), s, EA, w, out)
    return out[0], out[1]


@njit(**_JIT)
def catenary_sag(h, v, H, V, L0, EA, w):
    """The sag (m): the largest distance of the cable from its chord, below it (0 if none).

    Measured across the chord, in the cable's plane; on a level span it is
    the classical (vertical) sag, on an inclined one the vertical sag times
    the cosine of the chord's slope.
    """
    if h <= 0.0 or w <= 0.0 or H <= 0.0:
        return 0.0
    # where the tangent is parallel to the chord: (V - w (L0 - s)) / H = v / h
    s = L0 - (V - H * v / h) / w
    s = min(max(s, 0.0), L0)
    x, z = catenary_point(H, V, L0, EA, w, s)
    return max((v * x - h * z) / math.sqrt(h * h + v * v), 0.0)


@dataclass(frozen=True)
class CatenaryResult:
    """An elastic catenary between the frame end A and the platform end B (N, m, in W).

    Attributes:
        f_A_W: (3,) the force the cable exerts on its frame end A.
        f_B_W: (3,) the force the cable exerts on its platform end B.
        horizontal_tension: H, the same all along the cable (N).
        vertical_force_B: V, the upward force the platform applies to the cable at B (N).
        tension_A, tension_B: the tension at each end (N).
        sag: the largest distance of the cable below its chord, across it (m; see :func:`catenary_sag`).
        iterations: Newton iterations (0: closed form).
        converged: the span equations hold to 1e-9 of the cable's size (False whenever a force is not finite).
    """

    f_A_W: np.ndarray
    f_B_W: np.ndarray
    horizontal_tension: float
    vertical_force_B: float
    tension_A: float
    tension_B: float
    sag: float
    iterations: int
    converged: bool


def elastic_catenary(
    p_WA, p_WB, unstretched_length: float, EA: float, weight_per_length: float, warm_start=None
) -> CatenaryResult:
    """Irvine's elastic catenary from the frame end A to the platform end B (see the module docstring).

    Args:
        p_WA, p_WB: (3,) the ends in W (m), z up.
        unstretched_length: L0 (m), > 0.
        EA: axial stiffness (N), > 0.
        weight_per_length: w, weight per unstretched metre (N/m), >= 0 (0: the straight elastic cable).
        warm_start: (H, V) of a nearby solution, or None.
    """
    E = CableModelError
    p_WA = input_checks.array(p_WA, "elastic_catenary: p_WA", E, (3,), -MAX_COORDINATE, MAX_COORDINATE, "m")
    p_WB = input_checks.array(p_WB, "elastic_catenary: p_WB", E, (3,), -MAX_COORDINATE, MAX_COORDINATE, "m")
    L0 = input_checks.number(unstretched_length, "elastic_catenary: unstretched_length", E, 0.0, 1e5, "m", True)
    EA = input_checks.number(EA, "elastic_catenary: EA", E, 0.0, 1e12, "N", lo_open=True)
    w = input_checks.number(weight_per_length, "elastic_catenary: weight_per_length", E, 0.0, 1e4, "N/m")
    if warm_start is not None:
        warm_start = input_checks.array(warm_start, "elastic_catenary: warm_start", E, (2,), -1e12, 1e12, "N")
    d = p_WB - p_WA
    h, v = float(np.hypot(d[0], d[1])), float(d[2])
    HV = np.empty(2)
    H0, V0 = (-1.0, 0.0) if warm_start is None else (float(warm_start[0]), float(warm_start[1]))
    iterations = catenary_solve(h, v, L0, EA, w, H0, V0, HV)
    H, V = float(HV[0]), float(HV[1])
    f_A, f_B = np.empty(3), np.empty(3)
    catenary_ends(p_WA, p_WB, H, V, L0, w, f_A, f_B)
    return CatenaryResult(
        f_A,
        f_B,
        H,
        V,
        float(np.linalg.norm(f_A)),
        float(np.linalg.norm(f_B)),
        float(catenary_sag(h, v, H, V, L0, EA, w)),
        int(max(iterations, 0)),
        bool(iterations >= 0 and np.all(np.isfinite([*f_A, *f_B, H, V, catenary_sag(h, v, H, V, L0, EA, w)]))),
    )


__all__ = [
    "CatenaryResult",
    "catenary_ends",
    "catenary_for_tension",
    "catenary_point",
    "catenary_sag",
    "catenary_solve",
    "catenary_span",
    "elastic_catenary",
]
