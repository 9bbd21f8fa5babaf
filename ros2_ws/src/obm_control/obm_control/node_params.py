"""The node parameter tables of the rig graph and the check of a parameter file against them."""
from __future__ import annotations

from importlib import import_module
from pathlib import Path

#: node name -> module defining its ``PARAMS`` table
NODE_PARAM_MODULES = {"plant_node": "obm_plant.plant_node", "estimator_node": "obm_estimation.estimator_node",
                      "controller_node": "obm_control.controller_node"}


def node_tables() -> dict:
    """{node_name: Param table} of every rig node."""
    return {name: import_module(mod).PARAMS for name, mod in NODE_PARAM_MODULES.items()}


def check_parameter_file(path: str | Path) -> dict:
    """Validate a node parameter file (``config/nodes/rig.yaml`` layout) against the nodes' tables;
    raises :class:`obm_msgs_py.nodeutil.ParameterFileError` (one line) on any unknown node, key,
    type or range."""
    from obm_msgs_py.nodeutil import validate_parameter_file
    return validate_parameter_file(path, node_tables())
