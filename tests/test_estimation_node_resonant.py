"""estimator_node with method 'resonant' (issue 15): parameter override, output equals the library,
status and identified quantities on /diagnostics. The node's callback is driven directly (no
discovery, no spinning): it is thin transport, so the check is the message content."""
from __future__ import annotations


import numpy as np
import pytest


def test_node_runs_the_resonant_method_and_reports_it(node_ctx):
    from obm_estimation import make_estimator
    from obm_estimation.estimator_node import EstimatorNode
    from obm_estimation.resonant import ResonantEstimator
    from obm_msgs_py import convert, wire
    from obm_msgs_py.nodeutil import overrides

    node = EstimatorNode(context=node_ctx, parameter_overrides=overrides(
        {"scenario": "attitude_global_double", "method": "resonant", "diagnostics_period": 0.5}))
    try:
        assert isinstance(node.estimator, ResonantEstimator)
        est, diags = [], []
        node.pub.publish = lambda m: est.append(wire.parse_base_estimate(m))   # the CDR bytes sent
        node.pub_diag.publish = lambda m: diags.append(convert.parse_diagnostics(m))
        dt = 0.01                                   # the scenario's Ts
        t = np.arange(800) * dt
        y = 0.3 * np.cos(2.5 * t) + np.random.default_rng(0).normal(0.0, 0.05, t.size)
        y[500:520] = np.nan                         # a gap: skipped by the estimator, not by the node
        for k, v in enumerate(y):
            node._on_gyro(convert.make_gyro(int(round(t[k] * 1e9)), v))
        ref = make_estimator({"method": "resonant"}, dt).run(y)
        np.testing.assert_array_equal([e.qb for e in est], ref["qb"])
        _, st = diags[-1]
        vals = dict(st[0].values)
        assert vals["status"] == "ok" and vals["skipped_samples"] == "20" and vals["bad_inputs"] == "0"
        assert float(vals["omega"]) == pytest.approx(2.5, rel=0.1)          # frequency tracker
        assert 0.0 < float(vals["R"]) < 1.0 and float(vals["sigma_qb"]) > 0.0
        gap = [dict(s[0].values)["status"] for _, s in diags[10:11]]      # t = 5.0 s: inside the gap
        assert gap == ["skipped-sample"]
    finally:
        node.destroy_node()
