"""The elastic catenary against the straight cable, a lumped-mass chain, Irvine's small-sag results and
direct integration of its own differential equations."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.optimize import minimize

from cdpr_drake.cables.catenary import catenary_for_tension, catenary_solve
from cdpr_drake.cables.winch_law import elastic_catenary
from cdpr_drake.common.errors import CableModelError

A = np.zeros(3)


def straight(p_WB, L0, EA):
    c = np.linalg.norm(p_WB)
    return EA * max(c - L0, 0.0) / L0 * (-np.asarray(p_WB) / c)


@pytest.mark.parametrize("w", [0.0, 1e-12])
def test_zero_weight_is_the_straight_elastic_cable_to_1e_9(w):
    rng = np.random.default_rng(1)
    for _ in range(300):
        B = rng.uniform(-20, 20, 3)
        c = np.linalg.norm(B)
        L0 = c * rng.uniform(0.98, 0.99999)
        EA = 10 ** rng.uniform(4, 8)
        r = elastic_catenary(A, B, L0, EA, w)
        f = straight(B, L0, EA)
        assert r.converged
        assert_allclose(r.f_B_W, f, rtol=0, atol=1e-9 * np.linalg.norm(f))
        assert_allclose(r.f_A_W, -f, rtol=0, atol=1e-9 * np.linalg.norm(f))


def test_zero_weight_slack_cable_pulls_nothing():
    r = elastic_catenary(A, [3.0, 1.0, 2.0], 5.0, 1e6, 0.0)
    assert r.converged and r.tension_B == 0.0 and r.tension_A == 0.0


def _span_by_quadrature(H, V, L0, EA, w):
    """(h, v) integrating the catenary's tangent along the unstretched cable (Irvine eqs. 2.25-2.26)."""

    def T(s):
        return np.hypot(H, V - w * (L0 - s))

    h = quad(lambda s: H / EA + H / T(s), 0, L0, epsabs=1e-12, epsrel=1e-12, limit=200)[0]
    v = quad(lambda s: (V - w * (L0 - s)) * (1 / EA + 1 / T(s)), 0, L0, epsabs=1e-12, epsrel=1e-12, limit=200)[0]
    return h, v


def test_random_cables_converge_balance_and_match_their_integrated_shape():
    """Chords 0.5-20 m in every direction, from taut to strongly sagging, light to heavy cables."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(400):
        u = rng.normal(size=3)
        B = u / np.linalg.norm(u) * rng.uniform(0.5, 20)
        c = np.linalg.norm(B)
        L0 = c * rng.choice([rng.uniform(0.99, 1.0), rng.uniform(1.0, 1.05), rng.uniform(1.05, 2.0)])
        EA, w = 10 ** rng.uniform(4, 8), 10 ** rng.uniform(-3, 2)
        r = elastic_catenary(A, B, L0, EA, w)
        assert r.converged
        assert_allclose(r.f_A_W + r.f_B_W, [0, 0, -w * L0], atol=1e-9 * (r.tension_A + w * L0))
        h, v = _span_by_quadrature(r.horizontal_tension, r.vertical_force_B, L0, EA, w)
        worst = max(worst, abs(h - np.hypot(*B[:2])) / c, abs(v - B[2]) / c)
    assert worst < 1e-8


def test_warm_start_lands_on_the_same_cable_in_fewer_iterations():
    B, EA, w = np.array([12.0, 3.0, 5.0]), 1.5e6, 1.5
    L0 = 1.01 * np.linalg.norm(B)  # sagging: the cold start's straight guess is far off
    cold = elastic_catenary(A, B, L0, EA, w)
    step = [1e-4, 0, 0]  # a simulation step's motion
    warm = elastic_catenary(A, B + step, L0, EA, w, warm_start=(cold.horizontal_tension, cold.vertical_force_B))
    again = elastic_catenary(A, B + step, L0, EA, w)
    assert_allclose(warm.f_B_W, again.f_B_W, rtol=1e-10)
    assert warm.iterations < again.iterations


def test_vertical_chord_is_the_hanging_cable():
    """h = 0: the tension at B is the straight law plus the weight below B's half; the frame carries the rest."""
    L0, EA, w, v = 4.99, 1e6, 1.5, 5.0
    r = elastic_catenary(A, [0, 0, v], L0, EA, w)
    W = w * L0
    V = EA * (v - L0) / L0 + W / 2  # v = L0 (1 + (V - W / 2) / EA)
    assert r.converged and r.horizontal_tension == 0.0
    assert_allclose(r.f_B_W, [0, 0, -V], rtol=1e-12)
    assert_allclose(r.f_A_W, [0, 0, V - W], rtol=1e-12)
    near = elastic_catenary(A, [1e-7, 0, v], L0, EA, w)  # continuous into the inclined solution
    assert near.converged
    assert_allclose(near.f_B_W, r.f_B_W, atol=1e-6 * V)


def test_irvine_small_sag_level_span():
    """Level span l, small sag: d = w l^2 / (8 H) and the cable's extra length 8 d^2 / (3 l) (Irvine, ch. 2)."""
    l, EA, w = 12.0, 1e12, 1.0  # nearly inextensible
    for d_over_l in (1 / 200, 1 / 100, 1 / 50):
        d = d_over_l * l
        L0 = l + 8 * d**2 / (3 * l)
        r = elastic_catenary(A, [l, 0, 0], L0, EA, w)
        d_parabola = w * l**2 / (8 * r.horizontal_tension)
        assert_allclose(r.sag, d, rtol=4 * d_over_l**2 * 10)  # the parabola's error is O((d / l)^2)
        assert_allclose(r.sag, d_parabola, rtol=4 * d_over_l**2 * 10)


def test_irvine_equivalent_modulus_of_an_inclined_cable():
    """Dischinger-Ernst: the chord stiffness of a sagging cable is EA / (1 + (w l_h)^2 EA / (12 T^3)) / c."""
    B, EA, w = np.array([10.0, 0.0, 4.0]), 1.5e6, 1.5
    c = np.linalg.norm(B)
    u = B / c
    for T in (300.0, 1000.0, 3000.0):
        HV = np.zeros(3)  # no warm start
        assert catenary_for_tension(10.0, 4.0, T, EA, w, HV) > 0
        L0 = HV[2]
        dc = 1e-5

        def chord_tension(s, L0=L0, dc=dc):
            return elastic_catenary(A, B * (1 + s * dc / c), L0, EA, w).f_B_W @ -u

        k = (chord_tension(1) - chord_tension(-1)) / (2 * dc)
        T_mean = chord_tension(0)
        k_ernst = EA / (1 + (w * B[0]) ** 2 * EA / (12 * T_mean**3)) / c
        assert_allclose(k, k_ernst, rtol=0.03)


def _chain_end_force(B, L0, EA, w, N):
    """The force on B of N elastic links (unstretched L0 / N each) with each link's weight lumped half at
    either end, solved for static equilibrium by minimising its potential energy (in the cable's plane)."""
    h, v = np.hypot(B[0], B[1]), B[2]
    l0, k, m = L0 / N, EA * N / L0, w * L0 / N  # link length, stiffness, weight per interior node
    s = np.linspace(0, 1, N + 1)[1:-1]
    x0 = np.c_[h * s, v * s - 0.05 * h * np.sin(np.pi * s)].ravel()  # a guess: the chord, sagged a little

    def nodes(x):
        return np.vstack([[0, 0], x.reshape(-1, 2), [h, v]])

    def energy(x):
        p = nodes(x)
        d = np.linalg.norm(np.diff(p, axis=0), axis=1)
        e = 0.5 * k * np.sum((d - l0) ** 2) + m * np.sum(p[1:-1, 1])
        g_nodes = np.zeros_like(p)
        t = (k * (d - l0) / d)[:, None] * np.diff(p, axis=0)  # link tension vectors, node j -> j+1
        g_nodes[:-1] -= t
        g_nodes[1:] += t
        g_nodes[1:-1, 1] += m
        return e, g_nodes[1:-1].ravel()

    res = minimize(energy, x0, jac=True, method="L-BFGS-B", options=dict(maxiter=200000, ftol=1e-16, gtol=1e-9))
    p = nodes(res.x)
    d = p[-2] - p[-1]
    T = k * (np.linalg.norm(d) - l0)
    f2 = T * d / np.linalg.norm(d) - [0, m / 2]
    e_h = B[:2] / h
    return np.r_[f2[0] * e_h, f2[1]]


def test_lumped_mass_chain_converges_to_the_catenary():
    B, L0, EA, w = np.array([8.0, 6.0, 3.0]), 10.8, 2e5, 20.0
    exact = elastic_catenary(A, B, L0, EA, w).f_B_W
    errors = [np.linalg.norm(_chain_end_force(B, L0, EA, w, N) - exact) / np.linalg.norm(exact) for N in (4, 8, 16)]
    assert errors[2] < 2e-3
    assert errors[0] / errors[1] > 3 and errors[1] / errors[2] > 3  # second order in the link length


def test_catenary_for_tension_gives_the_unstretched_length_for_a_platform_tension():
    HV = np.zeros(3)
    for T in (50.0, 500.0, 5000.0):
        assert catenary_for_tension(10.0, -3.0, T, 1.5e6, 1.5, HV) > 0
        assert_allclose(np.hypot(HV[0], HV[1]), T, rtol=1e-10)
        out = np.empty(2)
        assert catenary_solve(10.0, -3.0, HV[2], 1.5e6, 1.5, -1.0, 0.0, out) >= 0
        assert_allclose(out, HV[:2], rtol=1e-8)


def test_bad_arguments_are_refused():
    with pytest.raises(CableModelError, match="unstretched_length"):
        elastic_catenary(A, [1, 0, 0], -1.0, 1e6, 1.0)
