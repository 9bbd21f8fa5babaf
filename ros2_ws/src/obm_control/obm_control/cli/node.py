"""``obm node list``: the nodes of the running graph (ros2 node list)."""
from __future__ import annotations

from .ros import add_ros_arguments, cli_node, settled


def list_nodes_arguments(parser) -> None:
    parser.add_argument("-a", "--all", action="store_true", help="include hidden nodes (names starting with _)")
    parser.add_argument("-c", "--count-nodes", action="store_true", help="only print the number of nodes")
    parser.add_argument("--spin-time", type=float, default=1.0, metavar="S",
                        help="discovery has settled when the graph has not changed for S s (default 1.0)")
    add_ros_arguments(parser, timeout=3.0)


def discovered_nodes(node, *, include_hidden: bool = False, timeout: float = 3.0, quiet: float = 0.5) -> list[str]:
    """Fully qualified names of the other nodes, once discovery has settled (sorted)."""
    own = node.get_fully_qualified_name()

    def read():
        names = sorted(set(node.get_fully_qualified_node_names()) - {own})
        return [n for n in names if include_hidden or not n.rsplit("/", 1)[-1].startswith("_")]
    return settled(read, timeout, quiet)


def list_nodes(args) -> int:
    with cli_node(args) as (node, _executor):
        names = discovered_nodes(node, include_hidden=args.all, timeout=args.timeout, quiet=args.spin_time)
    if args.count_nodes:
        print(len(names))
    else:
        for n in names:
            print(n)
    return 0


# ---------------------------------------------------------------------------------------------- info
def info_arguments(parser) -> None:
    parser.add_argument("node", help="node name, e.g. controller_node or /plant_node")
    parser.add_argument("--include-hidden", action="store_true",
                        help="also list hidden topics and services (a name part starting with _)")
    parser.add_argument("--spin-time", type=float, default=1.0, metavar="S",
                        help="discovery has settled when the node's endpoints have not changed for S s (default 1.0)")
    add_ros_arguments(parser, timeout=5.0)


SECTIONS = ("Subscribers", "Publishers", "Service Servers", "Service Clients", "Action Servers", "Action Clients")


def _hidden(name: str) -> bool:
    return any(part.startswith("_") for part in name.split("/"))


def node_interfaces(node, fq: str, *, include_hidden: bool = False) -> dict[str, list[tuple[str, str]]]:
    """{section: [(name, type), ...]} of the node ``fq`` as ros2 node info lists them: topics and
    services sorted, action topics and services under the actions only."""
    from rclpy.action import (get_action_client_names_and_types_by_node,
                              get_action_server_names_and_types_by_node)
    ns, _, name = fq.rpartition("/")
    ns = ns or "/"
    raw = {"Subscribers": node.get_subscriber_names_and_types_by_node(name, ns),
           "Publishers": node.get_publisher_names_and_types_by_node(name, ns),
           "Service Servers": node.get_service_names_and_types_by_node(name, ns),
           "Service Clients": node.get_client_names_and_types_by_node(name, ns),
           "Action Servers": get_action_server_names_and_types_by_node(node, name, ns),
           "Action Clients": get_action_client_names_and_types_by_node(node, name, ns)}
    out = {}
    for section in SECTIONS:
        rows = []
        for n, types in raw[section]:
            if "/_action/" in n and not section.startswith("Action"):
                continue                                  # an action's own topics and services
            if _hidden(n) and not include_hidden:
                continue
            rows += [(n, t) for t in types]
        out[section] = sorted(rows)
    return out


def info(args) -> int:
    """ros2 node info's layout: the node's name, then each section indented with 'name: type' rows."""
    from rclpy.node import NodeNameNonExistentError

    from .ros import wait_for_node

    with cli_node(args) as (node, _executor):
        fq = wait_for_node(node, args.node, args.timeout)

        def read():
            try:
                found = node_interfaces(node, fq, include_hidden=args.include_hidden)
            except NodeNameNonExistentError:
                return None
            return found if any(found.values()) else None
        found = settled(read, args.timeout, args.spin_time)
    if found is None:
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"node {fq} left the graph before its endpoints were discovered")
    lines = [fq]
    for section in SECTIONS:
        lines.append(f"  {section}:")
        lines += [f"    {n}: {t}" for n, t in found[section]]
    print("\n".join(lines))
    return 0
