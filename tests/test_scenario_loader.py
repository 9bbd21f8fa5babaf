"""The one scenario loader (obm_plant.scenario.load_scenario) and the schema that owns every block:
every block's error names its key path, the schema's law names are the law registry's, its
estimator keys and checks are obm_estimation's, and the ROS nodes load through it."""
from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from obm_plant import schema
from obm_plant.scenario import ScenarioError, controller_options, load_scenario

ROOT = Path(__file__).resolve().parents[1]
BASE = yaml.safe_load((ROOT / "config/scenarios/default.yaml").read_text())


# ------------------------------------------------------------------ every block: key path and allowed values
@pytest.mark.parametrize("change,path", [
    ({"problem": "hover"}, "problem"),
    ({"oscillation": {"model": "single", "onset": "soon"}}, "oscillation.onset"),
    ({"oscillation": {"model": "ship_roll", "grid_dt": 1.0}}, "oscillation.grid_dt"),
    ({"payload_width_mm": -1}, "payload_width_mm"),
    ({"sensors": {"gyro": {"seed": -1}}}, "sensors.gyro.seed"),
    ({"sensors": {"encoder_resolution_deg": 100}}, "sensors.encoder_resolution_deg"),
    ({"Ts": 2.0}, "Ts"),
    ({"integrator": {"substeps": 0}}, "integrator.substeps"),
    ({"perturbation": {"q0_rad": [0.5, 0.0]}}, "perturbation.q0_rad[0]"),
    ({"perturbation": {"base_encoder_offset_rad": 1}}, "perturbation.base_encoder_offset_rad"),
    ({"perturbation": {"drift": 1}}, "perturbation.drift"),
    ({"estimator": {"t_psd": [1, 2, 3, 4, 5], "method": "resonant"}}, "estimator.t_psd"),
    ({"estimator": {"omega_lo": 2.0}}, "estimator.omega_lo"),
    ({"controller": {"name": "PID", "gains": {"FP": [1.0]}}}, "controller.gains.FP"),
    ({"controller": {"name": "PID", "design": "K22.json"}}, "controller.design"),
    ({"controller": {"name": "K22", "design": 22}}, "controller.design"),
    ({"controller": {"name": "SMC-RSSI", "boundary_layer": "wide"}}, "controller.boundary_layer"),
    ({"controller": {"name": "SMC-RSSI", "gains": {}}}, "controller.gains"),
    ({"controller": {"name": "K2"}}, "controller.name"),
    ({"torque_limit_scale": 0}, "torque_limit_scale"),
    ({"rmse_window": [1, 2, 3]}, "rmse_window"),
])
def test_every_block_error_names_its_key_path_and_the_allowed_values(change, path):
    with pytest.raises(ScenarioError) as err:
        load_scenario({**BASE, **change})
    msg = str(err.value)
    assert msg.startswith(f"scenario key '{path}'") and "allowed" in msg and "\n" not in msg, msg


def test_a_file_and_its_mapping_load_alike(tmp_path):
    f = tmp_path / "s.yaml"
    text = yaml.safe_dump({**BASE, "controller": {"name": "SMC-I", "boundary_layer": 0.02}})
    f.write_text(text)
    a, b = load_scenario(f), load_scenario(yaml.safe_load(text), source=text)
    assert a.replace(name="x") == b.replace(name="x") and a.name == "attitude_global_double" and a.source == text
    with pytest.raises(ScenarioError, match="must be a mapping"):
        load_scenario([1, 2])


def test_overrides_are_validated_with_the_file():
    sc = load_scenario(None, controller="SMC-RSSI", Ts=1e-3, duration=2.0, torque_limit_scale=2.0)
    assert (sc.controller, sc.Ts, sc.duration, sc.torque_limit_scale) == ({"name": "SMC-RSSI"}, 1e-3, 2.0, 2.0)
    with pytest.raises(ScenarioError, match=r"^scenario key 'Ts' = 2.0 is not allowed"):
        load_scenario(None, Ts=2.0)
    with pytest.raises(ScenarioError, match=r"^scenario key 'estimator': estimator.t_fft = 11.2 s gives 11 samples"):
        load_scenario({**BASE, "estimator": {"n_modes": 6}}, Ts=1.0, duration=20.0)
    # the same law keeps the file's options, another law replaces the block
    smc = {**BASE, "controller": {"name": "SMC-RSSI", "parameters": "robust"}}
    assert load_scenario(smc, controller="SMC-RSSI").controller == {"name": "SMC-RSSI", "parameters": "robust"}
    assert load_scenario(smc, controller="K22").controller == {"name": "K22"}


def test_controller_options_are_the_law_models():
    assert isinstance(controller_options("K22"), schema.HinfController)
    opts = controller_options({"name": "SMC-I", "boundary_layer": 0.5, "parameters": "example"})
    assert isinstance(opts, schema.SMCController) and (opts.boundary_layer, opts.parameters) == (0.5, "example")
    with pytest.raises(ScenarioError, match=r"^scenario key 'controller.gains' is unknown; allowed: name, design$"):
        controller_options({"name": "K11", "gains": {}})


# ------------------------------------------------------------------ the schema against the packages above it
def test_the_schema_law_names_are_the_law_registry():
    from obm_control.laws import law_names, pid, smc
    assert sorted(schema.LAW_NAMES) == law_names()
    assert len(set(schema.LAW_NAMES)) == len(schema.LAW_NAMES)
    assert set(schema.SMC_NAMES) == set(smc.SMC_NAMES)
    assert set(schema.SMC_PARAMETER_SETS) == {p.stem.removeprefix("SMC-RSSI-")
                                              for p in (ROOT / "config/controllers").glob("SMC-RSSI-*.yaml")}
    assert set(schema.PIDGains.model_fields) == set(pid.DEFAULT_GAINS)


def test_every_law_name_builds_its_law(nominal):
    """Each name the schema accepts is a law the registry builds (H∞ names from their design files)."""
    from obm_control.laws import make_law
    for name in schema.LAW_NAMES:
        Ts = 1e-3 if name in schema.SMC_NAMES else 0.01
        sc = load_scenario(None, controller=name, Ts=Ts)
        assert make_law(name, sc, nominal).name == name


def test_estimator_keys_and_defaults_are_obm_estimation():
    from obm_estimation import METHODS, EstimatorConfig
    from obm_estimation.gravity_aided import GravityAidedConfig
    from obm_estimation.resonant import ResonantConfig
    assert schema.ESTIMATOR_METHODS == METHODS
    block = schema.EstimatorBlock.model_fields
    for method, cls in (("proposed", EstimatorConfig), ("resonant", ResonantConfig),
                        ("gravity_aided", GravityAidedConfig)):
        own = [f for f in fields(cls) if f.name != "method"]
        assert schema.ESTIMATOR_KEYS[method] == tuple(f.name for f in own)
        for f in own:
            default = block[f.name].default
            assert (list(f.default) if isinstance(f.default, tuple) else f.default) == default, f.name


CASES = ([("proposed", Ts, {"t_fft": t_fft, "n_modes": n}) for Ts in (0.001, 0.01, 0.1, 0.5)
          for t_fft in (0.02, 0.05, 0.1, 0.3, 1.0) for n in (1, 5)]
         + [("resonant", Ts, {"omega_lo": lo, "omega_hi": hi, "n_res": 4, "t_psd": 6.4, "t_avg": 1.0})
            for Ts in (0.01, 0.1, 0.5) for lo in (0.5, 2.0, 5.0) for hi in (3.0, 15.0)])


def test_the_estimator_checks_accept_exactly_what_obm_estimation_builds():
    """The schema's cross-checks (window against Ts, resonator band against Ts) decide like the
    estimators' own constructors, on a grid around the limits."""
    from obm_estimation import make_estimator
    verdicts = set()
    for method, Ts, keys in CASES:
        cfg = {"method": method, **keys}
        try:
            make_estimator(cfg, Ts)
            builds = True
        except ValueError:
            builds = False
        try:
            load_scenario({**BASE, "Ts": Ts, "estimator": cfg})
            loads = True
        except ScenarioError as exc:
            loads = False
            assert str(exc).startswith("scenario key 'estimator"), exc
        assert loads == builds, (method, Ts, keys)
        verdicts.add((method, builds))
    assert verdicts == {("proposed", True), ("proposed", False), ("resonant", True), ("resonant", False)}


# ------------------------------------------------------------------ the nodes load through it
def _bad_controller_file(tmp_path):
    f = tmp_path / "bad_controller.yaml"
    f.write_text(yaml.safe_dump({**BASE, "controller": {"name": "K22", "boundary_layer": 0.1}}))
    return f


@pytest.mark.parametrize("node", ["plant", "estimator", "controller"])
def test_a_bad_controller_option_stops_every_node(node_ctx, tmp_path, node):
    """The plant and estimator nodes, which build no law, reject the scenario too."""
    from obm_msgs_py.nodeutil import overrides
    if node == "plant":
        from obm_plant.plant_node import PlantNode as Node
    elif node == "estimator":
        from obm_estimation.estimator_node import EstimatorNode as Node
    else:
        from obm_control.controller_node import ControllerNode as Node
    with pytest.raises(ScenarioError, match=r"^scenario key 'controller.boundary_layer' is unknown; "
                                            r"allowed: name, design$"):
        Node(context=node_ctx, parameter_overrides=overrides({"scenario": str(_bad_controller_file(tmp_path))}))
