"""Single-process layout: the three nodes in this process, on the run's executor and Context."""
from __future__ import annotations

from obm_msgs_py.nodeutil import overrides


def start_in_process(ctx, executor, node_params: dict, command_key: str | None) -> dict:
    """Create the estimator, controller and plant nodes and add them to ``executor``; only the
    plant and the controller receive the run's command key. Returns {node_name: node}."""
    from obm_estimation.estimator_node import EstimatorNode
    from obm_plant.plant_node import PlantNode

    from ..controller_node import ControllerNode
    classes = {"estimator_node": EstimatorNode, "controller_node": ControllerNode, "plant_node": PlantNode}
    nodes = {}
    for name, cls in classes.items():
        key = {"command_key": command_key} if name != "estimator_node" else {}
        node = cls(context=ctx, parameter_overrides=overrides(node_params[name]), **key)
        nodes[name] = node
        executor.add_node(node)
    return nodes
