"""controller_node's swap parameters hold the running values from the start (before any swap), and
the law it starts is the scenario's, with the block's options (design file, parameter set)."""
import pytest
import yaml

from obm_control.controller_node import ControllerNode
from obm_msgs_py.nodeutil import overrides
from obm_plant.scenario import load_scenario

SHOWN = ("controller.type", "controller.design", "controller.boundary_layer", "base_source")


def _scenario(tmp_path, **changes):
    data = yaml.safe_load(load_scenario(None).source)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({**data, **changes}))
    return str(f)


def _start(node_ctx, **params):
    node = ControllerNode(context=node_ctx, parameter_overrides=overrides(params))
    shown = {name: node.get_parameter(name).value for name in SHOWN}
    return node, shown


def test_the_scenario_pid_is_shown_from_the_start(node_ctx):
    node, shown = _start(node_ctx)
    try:
        assert shown == {"controller.type": "pid", "controller.design": "", "controller.boundary_layer": 0.0,
                         "base_source": "encoder"}
        assert node.step.law.name == "PID"
    finally:
        node.destroy_node()


def test_an_hinf_scenario_with_its_own_design_file(node_ctx, tmp_path):
    spec = _scenario(tmp_path, controller={"name": "K21", "design": "controllers/K22.json"}, base_source="estimator")
    node, shown = _start(node_ctx, scenario=spec)
    try:
        assert shown == {"controller.type": "hinf", "controller.design": "K21", "controller.boundary_layer": 0.0,
                         "base_source": "estimator"}
        assert node.step.law.design.name == "K22"          # the block's design file runs, as headless
    finally:
        node.destroy_node()


def test_an_smc_scenario_with_its_parameter_set_and_boundary_layer(node_ctx, tmp_path):
    spec = _scenario(tmp_path, Ts=0.001, controller={"name": "SMC-I", "boundary_layer": 0.02, "parameters": "example"})
    node, shown = _start(node_ctx, scenario=spec)
    try:
        assert shown == {"controller.type": "smc", "controller.design": "SMC-I", "controller.boundary_layer": 0.02,
                         "base_source": "encoder"}
        law = node.step.law
        assert (law.name, law.constant, law.phi, law.parameters.set) == ("SMC-I", True, 0.02, "example-constant")
    finally:
        node.destroy_node()


def test_start_parameters_are_shown_and_a_swap_updates_them(node_ctx):
    from rclpy.parameter import Parameter
    node, shown = _start(node_ctx, **{"controller.type": "hinf", "controller.design": "K23",
                                      "base_source": "estimator"})
    try:
        assert shown == {"controller.type": "hinf", "controller.design": "K23", "controller.boundary_layer": 0.0,
                         "base_source": "estimator"}
        assert node.step.law.name == "K23"
        ok = node.set_parameters([Parameter("controller.type", value="pid")])[0]
        assert ok.successful and node.get_parameter("controller.type").value == "pid"
        assert node.pending_law is not None and node.pending_law.name == "PID"
        bad = node.set_parameters_atomically([Parameter("controller.type", value="hinf"),
                                              Parameter("controller.design", value="K99")])
        assert not bad.successful and "K99" in bad.reason
        assert (node.get_parameter("controller.type").value, node.get_parameter("controller.design").value) == \
            ("pid", "K23")
    finally:
        node.destroy_node()


@pytest.mark.parametrize("params,shown_law", [
    ({"controller.type": "pid"}, ("pid", "", "PID")),
    ({"controller.type": "smc", "scenario_Ts": 0.001}, ("smc", "SMC-RSSI", "SMC-RSSI")),
])
def test_another_family_than_the_scenario_shows_its_own_design(node_ctx, tmp_path, params, shown_law):
    """Started with controller.type of another family than the scenario's K22, the design shown is
    that family's, not the scenario's K22."""
    params = dict(params)
    spec = _scenario(tmp_path, controller="K22", Ts=params.pop("scenario_Ts", 0.01))
    node, shown = _start(node_ctx, scenario=spec, **params)
    try:
        assert (shown["controller.type"], shown["controller.design"], node.step.law.name) == shown_law
    finally:
        node.destroy_node()


def test_a_bad_start_parameter_is_refused(node_ctx):
    with pytest.raises(Exception, match="K99"):
        ControllerNode(context=node_ctx, parameter_overrides=overrides({"controller.type": "hinf",
                                                                        "controller.design": "K99"}))
