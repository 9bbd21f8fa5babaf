"""SDC analysis (obm_control.design.sdc) against the rig's own dynamics."""
import control
import numpy as np
import pytest

from obm_control.design import sdc
from obm_control.design.designfile import load_design
from obm_control.laws.hinf import design_path
from obm_plant.params import load_rig_params, with_payload


@pytest.fixture(scope="module")
def setup():
    d = load_design(design_path("K22"))
    K = control.ss(d.Ac, d.Bc, d.Cc, d.Dc)
    K2 = control.append(K, K)
    nominal = load_rig_params()
    return (K2.A, K2.B, K2.C, K2.D), nominal


@pytest.mark.parametrize("width", [0.0, 10.0])
def test_A0_is_jacobian_and_factorisation_exact(setup, width):
    K, nominal = setup
    p = with_payload(nominal, width)
    nx = 4 + K[0].shape[0]
    A0 = sdc.sdc_matrix(K, nominal, p, np.zeros(2), np.zeros(2))
    h = 1e-6
    J = np.column_stack([(sdc.closed_loop_rhs(K, nominal, p, h * e) - sdc.closed_loop_rhs(K, nominal, p, -h * e)) / (2 * h)
                         for e in np.eye(nx)])
    assert np.max(np.abs(A0 - J)) <= 1e-6 * np.max(np.abs(J))
    x = np.random.default_rng(1).uniform(-1, 1, nx) * np.r_[1.5, 1.5, 5, 12, np.ones(nx - 4)]
    Ax = sdc.sdc_matrix(K, nominal, p, x[:2], x[2:4]) @ x
    assert np.allclose(Ax, sdc.closed_loop_rhs(K, nominal, p, x), rtol=1e-9, atol=1e-9)


def test_lyapunov_region(setup):
    K, nominal = setup
    nominal_case = sdc.lyapunov_q2_bar(K, nominal, with_payload(nominal, 5.0))
    assert nominal_case == pytest.approx(np.pi / 2)          # A(x) = A(0) at the nominal payload
    far = sdc.lyapunov_q2_bar(K, nominal, with_payload(nominal, 10.0))
    assert far is not None and 0.0 < far < nominal_case      # non-empty, smaller away from nominal
    assert all(sdc.max_re_lambda(K, nominal, with_payload(nominal, w)) < 0 for w in (0.0, 5.0, 10.0))
