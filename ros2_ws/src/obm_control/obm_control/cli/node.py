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
