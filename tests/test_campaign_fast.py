"""The campaigns' compiled driver (obm_control.fast) against the per-sample runner, bit for bit."""
import numpy as np
import pytest

from obm_control.fast import simulate_fast
from obm_control.runner import simulate_any
from obm_control.laws.pid import PID
from obm_control.runner import simulate
from obm_plant.scenario import load_scenario

TIMING = ("wall_time_s", "real_time_factor")


def assert_same_run(a, b):
    for k in a.log:
        assert a.log[k].dtype == b.log[k].dtype and np.array_equal(a.log[k], b.log[k]), k
    ma = {k: v for k, v in a.metrics.items() if k not in TIMING}
    mb = {k: v for k, v in b.metrics.items() if k not in TIMING}
    assert ma == mb


CASES = [
    ("attitude_local_single", dict(controller="PID", payload_width_mm=0.0)),
    ("attitude_local_bretschneider", dict(controller="K13", payload_width_mm=9.5)),
    ("attitude_global_double", dict(controller="PID", payload_width_mm=10.0, resolution_deg=0.0)),   # ideal encoders
    ("attitude_global_single", dict(controller="K21", payload_width_mm=2.0, resolution_deg=0.36)),
    ("position_global_double", dict(controller="K22", payload_width_mm=5.0)),
    ("position_global_bretschneider", dict(controller="PID", payload_width_mm=7.0, duration=12.0)),
]


@pytest.mark.parametrize("name,kw", CASES)
def test_batch_driver_equals_per_sample_runner(name, kw):
    sc = load_scenario(name, **kw)
    fast = simulate_fast(scenario=sc)
    assert fast is not None
    assert_same_run(simulate(scenario=sc, engine="python"), fast)


def test_batch_driver_with_saturation_and_custom_gains():
    """A tenth of the torque limits (saturation active most of the run) and non-default PID gains."""
    sc = load_scenario("attitude_global_double")
    sc = sc.replace(torque_limit_scale=0.1, controller={"name": "PID", "gains": {"FP": [5.0, 0.7], "FI": [0.0, 0.3]}})
    ref = simulate(scenario=sc, engine="python")
    assert ref.metrics["saturated_fraction_any"] > 0.2
    assert_same_run(ref, simulate_fast(scenario=sc))


def test_unsupported_cases_fall_back_to_the_per_sample_path():
    sc = load_scenario("attitude_global_double", duration=3.0, base_source="estimator")
    res, path = simulate_any(scenario=sc)         # the estimator's base: the compiled driver covers it
    assert path == "batch"
    assert_same_run(simulate(scenario=sc, engine="python"), res)

    class Other(PID):            # any law class other than PID / HinfLaw itself is not compiled
        name = "other"
    sc = load_scenario("attitude_local_double", duration=2.0)
    assert simulate_fast(scenario=sc, law=Other()) is None
    res, path = simulate_any(scenario=sc, law=Other())
    assert path == "per-sample" and res.metrics["controller"] == "other"
    res, path = simulate_any(scenario=sc)
    assert path == "batch"


def _design_names():
    import json
    from obm_control.laws import law_names
    from obm_plant.paths import config_dir
    out = []
    for p in sorted((config_dir() / "controllers").glob("*.json")):
        if p.stem in law_names():
            out.append((p.stem, float(json.loads(p.read_text())["Ts"])))
    return out


@pytest.mark.parametrize("name,Ts", _design_names())
def test_batch_driver_equals_per_sample_for_every_design_present(name, Ts):
    """Every registered design file (per-joint H∞ now; 2×2 μ designs once merged), two problems."""
    for problem, width in (("attitude_local_double", 0.0), ("position_global_single", 8.0)):
        sc = load_scenario(problem, controller=name, payload_width_mm=width, duration=8.0).replace(Ts=Ts)
        fast = simulate_fast(scenario=sc)
        assert fast is not None
        assert_same_run(simulate(scenario=sc, engine="python"), fast)
