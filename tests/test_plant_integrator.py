"""Fixed-step RK4: energy conservation, damping decay, convergence order and ZOH torque."""
import numpy as np
import pytest

from obm_plant.dynamics import kinetic_energy, potential_energy
from obm_plant.base_motion import make_base_motion
from obm_plant.plant import NonFiniteStateError, Plant


def run(plant, tau, T, dt=0.01):
    for _ in range(int(round(T / dt))):
        plant.advance(tau, dt)
    return plant


def test_energy_conserved_without_gravity_damping_torque_base(nominal):
    p = nominal.replace(g=0.0, D1=0.0, D2=0.0)
    pl = Plant(p, make_base_motion("none"), substeps=2, dq0=(3.0, -5.0))
    E0 = kinetic_energy(p, pl.q, pl.dq)
    energies = []
    for _ in range(2000):  # 20 s
        pl.advance([0.0, 0.0], 0.01)
        energies.append(kinetic_energy(p, pl.q, pl.dq))
    drift = np.max(np.abs(np.array(energies) - E0)) / E0
    assert drift < 1e-6, drift      # stated tolerance: 1 ppm over 20 s at RK4, h = 5 ms


def test_total_energy_conserved_with_gravity(nominal):
    p = nominal.replace(D1=0.0, D2=0.0)
    pl = Plant(p, make_base_motion("none"), substeps=2, q0=(np.pi - 0.5, -0.3))   # swinging below the root
    E = lambda: kinetic_energy(p, pl.q, pl.dq) + potential_energy(p, pl.q, 0.0)   # noqa: E731
    E0 = E()
    run(pl, [0.0, 0.0], 20.0)
    scale = p.g * (p.m1 * p.a1 + p.m2 * (p.l1 + p.a2))   # potential range ~ J
    assert abs(E() - E0) / scale < 1e-5


def test_energy_decays_with_damping(nominal):
    p = nominal.replace(g=0.0)
    pl = Plant(p, make_base_motion("none"), substeps=2, dq0=(3.0, -5.0))
    E0 = kinetic_energy(p, pl.q, pl.dq)
    prev = E0
    for _ in range(20):
        run(pl, [0.0, 0.0], 1.0)
        E = kinetic_energy(p, pl.q, pl.dq)
        assert E < prev
        prev = E
    assert prev < 0.5 * E0


def test_fourth_order_convergence(nominal):
    """Halving h reduces the error ~16× against a fine reference (base motion and gravity on)."""
    base = make_base_motion("double", onset=0.0)

    def final(nsub):
        pl = Plant(nominal, base, substeps=nsub, q0=(np.pi - 0.2, 0.4))   # swinging below the root
        return run(pl, [0.01, 0.002], 2.0).x

    ref = final(64)
    e1, e2 = np.abs(final(1) - ref).max(), np.abs(final(2) - ref).max()
    assert 10 < e1 / e2 < 22


def test_zoh_torque_matches_constant_input(nominal):
    """Advancing 10 ms with 2 substeps equals advancing two 5 ms intervals with the same torque."""
    base = make_base_motion("single", onset=0.0)
    a = Plant(nominal, base, substeps=2, q0=(0.1, 0.2))
    b = Plant(nominal, base, substeps=1, q0=(0.1, 0.2))
    a.advance([0.05, 0.01], 0.01)
    b.advance([0.05, 0.01], 0.005)
    b.advance([0.05, 0.01], 0.005)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-15)


def test_saturation(nominal):
    pl = Plant(nominal, make_base_motion("none"))
    np.testing.assert_allclose(pl.saturate([1.0, -1.0]), [0.2625, -0.0269])


def test_non_finite_state_stops(nominal):
    pl = Plant(nominal, make_base_motion("none"))
    with pytest.raises(NonFiniteStateError, match="non-finite"):
        pl.advance([np.nan, 0.0], 0.01)
