"""runner.simulate's engines: the compiled engine (obm_control.fast) against the per-sample loop, bit for bit
on this machine, for every law family, every SMC variant and every base source; dispatch and fallback."""
import numpy as np
import pytest

from obm_control.laws import make_law
from obm_control.laws.pid import PID
from obm_control.runner import ENGINES, EngineError, SimulationError, simulate
from obm_plant.scenario import load_scenario

TIMING = ("wall_time_s", "real_time_factor")


def assert_same_run(ref, res):
    assert ref.engine == "python" and res.engine == "compiled"
    assert ref.log.keys() == res.log.keys()
    for k in ref.log:
        a, b = ref.log[k], res.log[k]
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), k
    ma = {k: v for k, v in ref.metrics.items() if k not in TIMING}
    mb = {k: v for k, v in res.metrics.items() if k not in TIMING}
    assert ma == mb


def both(sc, **kw):
    return simulate(scenario=sc, engine="python", **kw), simulate(scenario=sc, engine="compiled", **kw)


SMC = dict(Ts=0.001, duration=4.0)
LAWS = [  # (scenario, overrides): every law family and SMC variant, the three problems
    ("attitude_global_double", dict(controller="PID")),
    ("position_global_single", dict(controller="PID", payload_width_mm=9.0)),
    ("attitude_local_double", dict(controller="K12")),
    ("position_global_double", dict(controller="K22")),
    ("attitude_global_bretschneider", dict(controller="K23", resolution_deg=0.0)),
    ("attitude_global_double", dict(controller="K2b2")),
    ("position_global_single", dict(controller="K1b1red")),
    ("attitude_global_double", dict(controller="SMC-RSSI", **SMC)),
    ("attitude_local_single", dict(controller="SMC-RSSI", resolution_deg=0.0018, **SMC)),
    ("position_global_double", dict(controller="SMC-RSSI", **SMC)),
    ("attitude_global_single", dict(controller="SMC-RSSI-robust", torque_limit_scale=5.0, **SMC)),
    ("attitude_global_double", dict(controller="SMC-RSSI-example", **SMC)),
    ("attitude_local_double", dict(controller="SMC-I", **SMC)),
    ("position_global_bretschneider", dict(controller="SMC-I", **SMC)),
    ("attitude_global_double", dict(controller="SMC-RSSI-implicit")),                       # 10 ms, 0.18°
    ("attitude_local_single", dict(controller="SMC-RSSI-implicit", resolution_deg=0.0018, duration=12.0)),
    ("position_global_bretschneider", dict(controller="SMC-RSSI-implicit-robust")),         # a reference jump, 1×
    ("attitude_global_single", dict(controller="SMC-RSSI-implicit-example", **SMC)),
]


@pytest.mark.parametrize("name,kw", LAWS, ids=[f"{n}-{kw['controller']}" for n, kw in LAWS])
def test_compiled_engine_equals_the_per_sample_loop(name, kw):
    assert_same_run(*both(load_scenario(name, **kw)))


def test_smc_boundary_layer_and_custom_parameter_file(tmp_path):
    """φ > 0 (sat(s/φ)) and a parameter set from a file, through the controller block."""
    sc = load_scenario("attitude_global_double", **SMC)
    sc = sc.replace(controller={"name": "SMC-RSSI", "boundary_layer": 0.05, "parameters": "robust"})
    ref, res = both(sc)
    assert ref.metrics["controller"] == "SMC-RSSI"
    assert_same_run(ref, res)


BASES = [  # (scenario, overrides, estimator block): the base from an estimator, both methods
    ("attitude_global_double", dict(controller="K22", duration=26.0), {"method": "proposed", "comp_fade_s": 3.0}),
    ("position_global_double", dict(controller="PID", duration=26.0), {"method": "proposed"}),
    ("attitude_global_double", dict(controller="SMC-RSSI", Ts=0.001, duration=12.0), {"method": "proposed"}),
    ("attitude_local_single", dict(controller="K12", duration=12.0), {"method": "resonant"}),
    ("ship_B2_attitude_global", dict(controller="PID", duration=30.0), {"method": "resonant"}),
]


@pytest.mark.parametrize("name,kw,est", BASES, ids=[f"{n}-{e['method']}" for n, _, e in BASES])
def test_compiled_engine_with_the_base_estimator(name, kw, est):
    sc = load_scenario(name, base_source="estimator", **kw).replace(estimator=est)
    ref, res = both(sc)
    assert not np.array_equal(ref.log["qb_ctrl"], ref.log["enc"][:, 0])      # the estimate, not the encoder
    assert_same_run(ref, res)


def test_gyro_bias_and_drift_offsets_initial_state_and_rmse_window():
    sc = load_scenario("attitude_global_double", controller="K21", base_source="estimator", duration=14.0)
    sc = sc.replace(gyro={"sigma_deg_s": 4.0, "bias_deg_s": 0.5, "drift_deg_s_sqrt_s": 0.2, "seed": 7},
                    perturbation={"encoder_offset_rad": [1e-4, -2e-4], "base_encoder_offset_rad": 5e-5,
                                  "q0_rad": [1e-3, -1e-3]},
                    rmse_window=[2.0, 9.0])
    ref, res = both(sc)
    assert "rmse_window" in ref.metrics and ref.log["q"][0, 0] == 1e-3
    assert_same_run(ref, res)
    enc = load_scenario("attitude_global_double", controller="PID", duration=6.0)
    assert_same_run(*both(enc.replace(gyro={**enc.gyro, "bias_deg_s": 1.0, "seed": 3})))   # gyro column only


def test_auto_takes_the_compiled_engine_and_falls_back_for_other_laws():
    sc = load_scenario("attitude_local_double", duration=2.0)
    assert simulate(scenario=sc).engine == "compiled"
    assert ENGINES == ("auto", "compiled", "python")

    class Other(PID):            # a subclass may change step(): not compiled
        name = "other"
    res = simulate(scenario=sc, law=Other())
    assert res.engine == "python" and res.metrics["controller"] == "other"
    with pytest.raises(EngineError, match="does not cover the law 'other'"):
        simulate(scenario=sc, law=Other(), engine="compiled")
    with pytest.raises(EngineError, match="allowed: auto, compiled, python"):
        simulate(scenario=sc, engine="numba")


def test_a_run_the_kernel_stops_gets_the_per_sample_error():
    """An overflowing PID gain on an initial error: the torque becomes non-finite once the arm moves;
    every engine reports the per-sample loop's message."""
    sc = load_scenario("attitude_global_double", duration=2.0)
    sc = sc.replace(controller={"name": "PID", "gains": {"FP": [1e308, 1e308], "FD": [1e308, 1e308]}},
                    perturbation={"q0_rad": [0.05, 0.05]})
    msgs = []
    for engine in ENGINES:
        with pytest.raises(SimulationError) as exc:
            simulate(scenario=sc, engine=engine)
        msgs.append(str(exc.value))
    assert len(set(msgs)) == 1 and "non-finite" in msgs[0]


def test_law_instance_is_shared_across_runs(nominal):
    """One law object for several runs (campaigns cache them): each run resets it at its first sample."""
    sc = load_scenario("attitude_global_double", controller="SMC-RSSI", Ts=0.001, duration=2.0)
    sc = sc.replace(perturbation={"q0_rad": [0.02, -0.01]})
    law = make_law("SMC-RSSI", sc, nominal)
    a = simulate(scenario=sc, law=law)
    b = simulate(scenario=sc.replace(perturbation={"q0_rad": [-0.02, 0.01]}), law=law)
    c = simulate(scenario=sc, law=law)
    assert a.engine == b.engine == c.engine == "compiled"
    assert np.array_equal(a.log["tau"], c.log["tau"]) and not np.array_equal(a.log["tau"], b.log["tau"])
    assert_same_run(simulate(scenario=sc, law=law, engine="python"), c)
