"""[2.1]–[2.6] against an independent Lagrangian derivation from the kinematics of §1 (sympy)."""
import numpy as np
import pytest
import sympy as sp

from obm_plant import dynamics as dyn


@pytest.fixture(scope="module")
def lagrange_terms():
    """Equations of motion from L = T − V with the base angle a prescribed function qb(t)."""
    t = sp.symbols("t")
    J1, J2, m1, m2, a1, a2, l1, l2, Lx, Ly, g = sp.symbols("J1 J2 m1 m2 a1 a2 l1 l2 Lx Ly g", positive=True)
    q1, q2, qb = (sp.Function(n)(t) for n in ("q1", "q2", "qb"))

    def R(th):
        return sp.Matrix([[sp.cos(th), -sp.sin(th)], [sp.sin(th), sp.cos(th)]])

    def u(th):
        return R(th) * sp.Matrix([0, 1])

    p0 = R(qb) * sp.Matrix([Lx, Ly])
    p1 = p0 + a1 * u(qb + q1)
    pe = p0 + l1 * u(qb + q1)
    p2 = pe + a2 * u(qb + q1 + q2)
    v1, v2 = p1.diff(t), p2.diff(t)
    T = (m1 * v1.dot(v1) + m2 * v2.dot(v2) + J1 * (qb + q1).diff(t) ** 2 + J2 * (qb + q1 + q2).diff(t) ** 2) / 2
    V = g * (m1 * p1[1] + m2 * p2[1])
    L = T - V
    eqs = [sp.diff(L.diff(q.diff(t)), t) - L.diff(q) for q in (q1, q2)]
    # replace derivatives by plain symbols
    s = sp.symbols("Q1 Q2 Qb dQ1 dQ2 dQb ddQ1 ddQ2 ddQb")
    subs = {qb.diff(t, 2): s[8], q1.diff(t, 2): s[6], q2.diff(t, 2): s[7],
            qb.diff(t): s[5], q1.diff(t): s[3], q2.diff(t): s[4], qb: s[2], q1: s[0], q2: s[1]}
    eqs = [e.subs(subs) for e in eqs]
    syms = (J1, J2, m1, m2, a1, a2, l1, l2, Lx, Ly, g) + s
    return sp.lambdify(syms, eqs, "numpy")


def test_lagrangian_matches_closed_form(nominal, lagrange_terms):
    rng = np.random.default_rng(3)
    p = nominal
    for _ in range(25):
        q, dq, ddq = rng.uniform(-3, 3, 2), rng.uniform(-6, 6, 2), rng.uniform(-50, 50, 2)
        qb, dqb, ddqb = rng.uniform(-0.5, 0.5), rng.uniform(-2, 2), rng.uniform(-20, 20)
        lag = np.array(lagrange_terms(p.J1, p.J2, p.m1, p.m2, p.a1, p.a2, p.l1, p.l2, p.Lx, p.Ly, p.g,
                                      q[0], q[1], qb, dq[0], dq[1], dqb, ddq[0], ddq[1], ddqb), dtype=float)
        closed = (dyn.mass_matrix(p, q) @ ddq + dyn.coriolis(p, q, dq) + dyn.gravity(p, q, qb)
                  + dyn.base_coupling(p, q, dq, dqb, ddqb))
        np.testing.assert_allclose(closed, lag, rtol=1e-10, atol=1e-12)


def test_forward_dynamics_inverts_equation(nominal):
    rng = np.random.default_rng(4)
    p = nominal
    for _ in range(20):
        q, dq, tau = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2), rng.uniform(-0.2, 0.2, 2)
        qb, dqb, ddqb = rng.uniform(-0.3, 0.3), rng.uniform(-1, 1), rng.uniform(-10, 10)
        ddq = dyn.forward_dynamics(p, q, dq, qb, dqb, ddqb, tau)
        lhs = (dyn.mass_matrix(p, q) @ ddq + dyn.coriolis(p, q, dq) + dyn.damping(p) @ dq
               + dyn.gravity(p, q, qb) + dyn.base_coupling(p, q, dq, dqb, ddqb))
        np.testing.assert_allclose(lhs, tau, atol=1e-12)


def test_rewrite_3_1(nominal):
    """M11 = M1 + 2R cos q2, M12 = M2 + R cos q2, M22 = M2 [3.1]–[3.2]."""
    p = nominal
    for q2 in np.linspace(-3, 3, 7):
        M = dyn.mass_matrix(p, [0.3, q2])
        c = np.cos(q2)
        np.testing.assert_allclose(M, [[p.M1 + 2 * p.R * c, p.M2 + p.R * c], [p.M2 + p.R * c, p.M2]], rtol=1e-12)


def test_gravity_is_gradient_of_potential(nominal):
    p = nominal
    q, qb, h = np.array([0.4, -1.1]), 0.2, 1e-6
    grad = [(dyn.potential_energy(p, q + h * e, qb) - dyn.potential_energy(p, q - h * e, qb)) / (2 * h)
            for e in np.eye(2)]
    np.testing.assert_allclose(dyn.gravity(p, q, qb), grad, rtol=1e-7)
