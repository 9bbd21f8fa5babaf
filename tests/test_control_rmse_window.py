"""Scenario key ``rmse_window`` and the ``rmse_window`` metric (issue 15): obm_plant.scenario, obm_control.metrics."""
import numpy as np
import pytest

from obm_control.metrics import compute_metrics
from obm_control.runner import simulate
from obm_plant.scenario import load_scenario
from obm_plant.params import load_rig_params
from obm_plant.scenario import ScenarioError, load_scenario


def _data(**kw):
    return {"problem": "attitude_global", "duration": 20.0, "oscillation": {"model": "double"}, **kw}


def test_parse_rmse_window_and_errors():
    assert load_scenario(_data()).rmse_window is None
    assert load_scenario(_data(rmse_window=[4, 20])).rmse_window == (4.0, 20.0)
    for bad in ([5.0], [10.0, 5.0], [-1.0, 5.0], "4-20", [True, 5.0], [0.0, float("nan")], [1, 2, 3]):
        with pytest.raises(ScenarioError, match="scenario key 'rmse_window"):
            load_scenario(_data(rmse_window=bad))
    sc = load_scenario(_data(rmse_window=[4, 20]))
    assert sc.to_dict()["rmse_window"] == [4.0, 20.0]
    assert "rmse_window" not in load_scenario(_data()).to_dict()     # absent key stays absent


def test_window_metric_against_a_direct_computation():
    """Attitude-global error over the window computed by hand from a synthetic log."""
    t = np.arange(2001) * 0.01
    rng = np.random.default_rng(0)
    q = rng.normal(0.0, 0.01, (t.size, 2))
    qb = 0.1 * np.sin(t)
    goal = np.zeros((t.size, 2))
    qb_ctrl = qb + 0.02
    log = {"t": t, "q": q, "qb": qb, "goal": goal, "tau": np.zeros((t.size, 2)), "tau_raw": np.zeros((t.size, 2)),
           "qb_ctrl": qb_ctrl}
    params = load_rig_params()
    m0 = compute_metrics("attitude_global", params, log, [1.0, 1.0])
    m = compute_metrics("attitude_global", params, log, [1.0, 1.0], rmse_window=(5.0, 15.0))
    assert "rmse_window" not in m0 and {k: m[k] for k in m0} == m0        # existing keys unchanged
    s = (t >= 5.0 - 1e-9) & (t <= 15.0 + 1e-9)
    e1 = qb[s] + q[s, 0]
    e2 = qb[s] + q[s, 0] + q[s, 1]
    want = np.rad2deg(np.sqrt((np.sum(e1 ** 2) + np.sum(e2 ** 2)) / (2 * s.sum())))
    w = m["rmse_window"]
    assert (w["t0"], w["t1"], w["samples"]) == (5.0, 15.0, 1001)
    assert w["rmse"] == pytest.approx(want, rel=1e-12)
    assert w["base_rmse_deg"] == pytest.approx(np.rad2deg(0.02), rel=1e-12)
    c = compute_metrics("attitude_global", params, log, [1.0, 1.0], rmse_window=(15.0, 160.0))["rmse_window"]
    assert (c["t0"], c["t1"], c["samples"]) == (15.0, 20.0, 501)          # clipped to the run
    e = compute_metrics("attitude_global", params, log, [1.0, 1.0], rmse_window=(30.0, 40.0))["rmse_window"]
    assert e["samples"] == 0 and e["rmse"] is None


def test_ship_scenario_reports_the_window():
    sc = load_scenario("ship_A1_attitude_global", duration=20.0)      # window 40–160 s clipped away
    assert sc.rmse_window == (40.0, 160.0)
    sc = sc.replace(rmse_window=(10.0, 20.0))
    m = simulate(scenario=sc).metrics
    assert m["rmse_window"]["samples"] == 1001
    assert 0.0 < m["rmse_window"]["base_rmse_deg"] < 5.0
