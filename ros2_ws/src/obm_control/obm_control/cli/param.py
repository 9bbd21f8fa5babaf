"""``obm param list | get | set``: a node's parameters through the standard parameter services,
printed as ``ros2 param`` prints them."""
from __future__ import annotations

import sys

import yaml

from obm_msgs_py.errors import UsageError
from .ros import add_ros_arguments, call, cli_node, wait_for_node

# ParameterType value -> (ros2 param get label, attribute of ParameterValue)
_TYPES = {1: ("Boolean value is:", "bool_value", "bool"), 2: ("Integer value is:", "integer_value", "integer"),
          3: ("Double value is:", "double_value", "double"), 4: ("String value is:", "string_value", "string"),
          5: ("Byte values are:", "byte_array_value", "byte array"),
          6: ("Boolean values are:", "bool_array_value", "boolean array"),
          7: ("Integer values are:", "integer_array_value", "integer array"),
          8: ("Double values are:", "double_array_value", "double array"),
          9: ("String values are:", "string_array_value", "string array")}


def _node_args(parser, *, name: bool = True) -> None:
    parser.add_argument("node", help="node name, e.g. controller_node")
    if name:
        parser.add_argument("name", help="parameter name, e.g. controller.type")
    add_ros_arguments(parser)


def python_value(pv):
    """ParameterValue -> Python value (None when not set)."""
    if pv.type not in _TYPES:
        return None
    value = getattr(pv, _TYPES[pv.type][1])
    return list(value) if pv.type >= 5 else value


def _get(node, executor, fq: str, names: list[str], timeout: float):
    from rcl_interfaces.srv import GetParameters
    req = GetParameters.Request(names=names)
    return call(node, executor, GetParameters, f"{fq}/get_parameters", req, timeout).values


# ---------------------------------------------------------------------------------------------- list
def list_params_arguments(parser) -> None:
    parser.add_argument("--param-type", action="store_true", help="also print each parameter's type")
    _node_args(parser, name=False)


def list_params(args) -> int:
    from rcl_interfaces.srv import DescribeParameters, ListParameters
    with cli_node(args) as (node, executor):
        fq = wait_for_node(node, args.node, args.timeout)
        names = sorted(call(node, executor, ListParameters, f"{fq}/list_parameters",
                            ListParameters.Request(depth=0), args.timeout).result.names)
        types = {}
        if args.param_type:
            desc = call(node, executor, DescribeParameters, f"{fq}/describe_parameters",
                        DescribeParameters.Request(names=names), args.timeout).descriptors
            types = {d.name: _TYPES.get(d.type, ("", "", "not set"))[2] for d in desc}
    for n in names:
        print(f"  {n}" + (f" (type: {types.get(n, 'not set')})" if args.param_type else ""))
    return 0


# ---------------------------------------------------------------------------------------------- get
def get_param_arguments(parser) -> None:
    parser.add_argument("--hide-type", action="store_true", help="print only the value")
    _node_args(parser)


def get_param(args) -> int:
    with cli_node(args) as (node, executor):
        fq = wait_for_node(node, args.node, args.timeout)
        values = _get(node, executor, fq, [args.name], args.timeout)
    if not values or values[0].type not in _TYPES:
        raise UsageError(f"parameter {args.name!r} is not set on {fq} (obm param list {args.node})")
    label = _TYPES[values[0].type][0]
    value = python_value(values[0])
    print(value if args.hide_type else f"{label} {value}")
    return 0


# ---------------------------------------------------------------------------------------------- set
def set_param_arguments(parser) -> None:
    _node_args(parser)
    parser.add_argument("value", help="new value, YAML syntax as ros2 param set (K22, 0.5, true, [a, b])")


def parse_value(text: str, current_type: int | None):
    """The request value: ``text`` read as YAML (as ros2 param set), converted to the parameter's
    current type where that is lossless (5 -> 5.0 for a double, any text for a string)."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    if current_type == 4:                            # string parameter: take the text as given
        return text
    if current_type == 3 and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if current_type == 8 and isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
        return [float(v) for v in value]
    if value is None:
        raise UsageError(f"value {text!r} is empty")
    return value


def set_param(args) -> int:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    with cli_node(args) as (node, executor):
        fq = wait_for_node(node, args.node, args.timeout)
        current = _get(node, executor, fq, [args.name], args.timeout)
        value = parse_value(args.value, current[0].type if current else None)
        try:
            msg = Parameter(args.name, value=value).to_parameter_msg()
        except TypeError as exc:
            raise UsageError(f"value {args.value!r}: {exc}") from None
        res = call(node, executor, SetParameters, f"{fq}/set_parameters",
                   SetParameters.Request(parameters=[msg]), args.timeout).results[0]
    if not res.successful:
        print("obm param set: error: setting parameter failed" + (f": {res.reason}" if res.reason else ""),
              file=sys.stderr)
        return 1
    print("Set parameter successful" + (f": {res.reason}" if res.reason else ""))
    return 0


# ---------------------------------------------------------------------------------------------- dump
def dump_arguments(parser) -> None:
    parser.add_argument("nodes", nargs="+", metavar="node",
                        help="node name(s), e.g. controller_node; several nodes make one file with a block each")
    parser.add_argument("-o", "--output", metavar="FILE", help="write the YAML to FILE (default: standard output)")
    add_ros_arguments(parser)


def _nest(params: dict) -> dict:
    """Dotted parameter names as nested mappings (``controller.type`` -> ``controller: {type: }``),
    as ros2 param dump writes them."""
    out: dict = {}
    for name in sorted(params):
        branch = out
        *parents, leaf = name.split(".")
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = params[name]
    return out


def node_parameters(node, executor, fq: str, timeout: float) -> dict:
    """{name: value} of every set parameter of the node ``fq`` (parameter services)."""
    from rcl_interfaces.srv import ListParameters
    names = sorted(call(node, executor, ListParameters, f"{fq}/list_parameters",
                        ListParameters.Request(depth=0), timeout).result.names)
    values = _get(node, executor, fq, names, timeout) if names else []
    out = {}
    for n, v in zip(names, values):
        if v.type in _TYPES:
            value = python_value(v)
            out[n] = [b[0] if isinstance(b, bytes) else int(b) for b in value] if v.type == 5 else value
    return out


def dump_yaml(blocks: dict) -> str:
    """``<node>: ros__parameters: {...}`` YAML of {fully qualified node name: {name: value}}."""
    doc = {fq: {"ros__parameters": _nest(params)} for fq, params in blocks.items()}
    return yaml.safe_dump(doc, default_flow_style=False, sort_keys=False, allow_unicode=True)


def dump(args) -> int:
    """Every parameter of the nodes in the standard parameter-file layout (as ros2 param dump)."""
    blocks = {}
    with cli_node(args) as (node, executor):
        for name in args.nodes:
            fq = wait_for_node(node, name, args.timeout)
            blocks[fq] = node_parameters(node, executor, fq, args.timeout)
    text = dump_yaml(blocks)
    if args.output:
        from pathlib import Path
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0
