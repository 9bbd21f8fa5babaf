"""The runtime H∞ law with a 2×2 (μ-synthesis) design file."""
import copy

import numpy as np
import pytest

from obm_control.design.designfile import DesignFileError, design_from_dict, load_design
from obm_control.laws import Observation, law_parameters
from obm_control.laws.hinf import HinfLaw, design_path
from obm_plant.params import load_rig_params


def _mimo_from_siso(data):
    """diag(K, K) of a SISO design file as a 2×2 design dictionary."""
    out = copy.deepcopy(data)
    out["mimo"] = True
    for blk in ("continuous", "discrete"):
        A, B, C, D = (np.array(data[blk][k]) for k in "ABCD")
        Z = np.zeros_like(A)
        out[blk].update(A=np.block([[A, Z], [Z, A]]).tolist(),
                        B=np.block([[B, 0 * B], [0 * B, B]]).tolist(),
                        C=np.block([[C, 0 * C], [0 * C, C]]).tolist(),
                        D=np.diag([D[0, 0], D[0, 0]]).tolist())
    return out


def _obs(t, rng):
    q = rng.uniform(-1, 1, 2)
    return Observation(t=t, q=q, dq=rng.uniform(-2, 2, 2), qb=0.1, dqb=0.0, r=np.zeros(2), dr=np.zeros(2),
                       ddr=np.zeros(2), e=-q, Ts=0.01, problem="attitude_global")


def test_mimo_law_equals_siso_law_for_block_diagonal_design():
    params = load_rig_params()
    siso = load_design(design_path("K22"))
    mimo = design_from_dict(_mimo_from_siso(siso.data))
    assert mimo.mimo and not siso.mimo
    a, b = HinfLaw(siso, params), HinfLaw(mimo, params)
    rng = np.random.default_rng(0)
    for k in range(50):
        o = _obs(0.01 * k, rng)
        np.testing.assert_allclose(b.step(o), a.step(o), rtol=1e-12, atol=1e-14)
    o = _obs(1.0, rng)
    tau0 = np.array([0.05, -0.01])
    b.reset(o, tau0=tau0)
    a.reset(o, tau0=tau0)
    np.testing.assert_allclose(b.step(o), tau0, rtol=1e-9, atol=1e-12)   # bumpless switch


def test_mimo_shape_checked():
    data = _mimo_from_siso(load_design(design_path("K11")).data)
    data["discrete"]["B"] = [row[:1] for row in data["discrete"]["B"]]
    with pytest.raises(DesignFileError, match="discrete.B"):
        design_from_dict(data)


def test_mu_names_map_to_hinf():
    assert law_parameters("K1b2red") == ("hinf", "K1b2red")
    assert law_parameters("K2b3") == ("hinf", "K2b3")


def test_controller_node_path_loads_mimo_file(tmp_path):
    import json

    from obm_control.laws import law_from_parameters
    from obm_plant.scenario import load_scenario
    path = tmp_path / "K22mimo.json"
    path.write_text(json.dumps(_mimo_from_siso(load_design(design_path("K22")).data)))
    law = law_from_parameters("hinf", str(path), load_scenario(None), load_rig_params())
    assert law.mimo
    assert np.all(np.isfinite(law.step(_obs(0.0, np.random.default_rng(2)))))
