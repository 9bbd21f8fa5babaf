"""``obm topic list | echo | hz``: ros2 topic's everyday verbs, same output formats."""
from __future__ import annotations

import collections
import math
import sys
import time

from obm_msgs_py.errors import UsageError
from .fields import select, to_plain, to_yaml
from .ros import add_ros_arguments, cli_node, interrupted, settled, wait_for

HZ_PRINT_PERIOD = 1.0     # s between printed rate reports (ros2 topic hz: 1 s)


# ---------------------------------------------------------------------------------------------- list
def list_topics_arguments(parser) -> None:
    parser.add_argument("-t", "--show-types", action="store_true", help="also print each topic's type")
    parser.add_argument("-c", "--count-topics", action="store_true", help="only print the number of topics")
    parser.add_argument("--spin-time", type=float, default=1.0, metavar="S",
                        help="discovery has settled when the graph has not changed for S s (default 1.0)")
    add_ros_arguments(parser, timeout=3.0)


def list_topics(args) -> int:
    with cli_node(args) as (node, _executor):
        def read():
            return sorted((n, tuple(t)) for n, t in node.get_topic_names_and_types())

        def read_once_others_seen():
            # our own node's /rosout and /parameter_events do not count as having discovered the graph
            others = set(node.get_fully_qualified_node_names()) - {node.get_fully_qualified_name()}
            return read() if others else []
        topics = settled(read_once_others_seen, args.timeout, args.spin_time) or read()
    if args.count_topics:
        print(len(topics))
        return 0
    for name, types in topics:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


# ---------------------------------------------------------------------------------------------- shared
def topic_type(node, topic: str, timeout: float) -> str:
    """The type of ``topic`` once one of its publishers is discovered (UsageError after timeout)."""
    if not topic.startswith("/"):
        topic = "/" + topic

    def found():
        if not node.get_publishers_info_by_topic(topic):
            return None
        return dict(node.get_topic_names_and_types()).get(topic)
    types = wait_for(found, timeout)
    if not types:
        raise UsageError(f"no publisher of {topic} within {timeout:g} s (obm topic list shows the graph's topics)")
    if len(types) > 1:
        raise UsageError(f"{topic} has more than one type: {', '.join(types)}")
    return types[0]


def matching_qos(node, topic: str, depth: int = 10):
    """A subscription QoS compatible with every discovered publisher (ros2cli's choose_qos rule):
    reliable / transient local only if all publishers offer it. OBM's sample topics excepted: their
    writers keep 1000 samples for a late recorder (obm_msgs_py.qos), which echo and hz must not
    replay as if live."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from obm_msgs_py.topics import TOPICS
    infos = node.get_publishers_info_by_topic(topic)
    reliable = bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    history_for_recorders = topic in TOPICS and TOPICS[topic].qos == "sample"
    latched = bool(infos) and not history_for_recorders and all(
        i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _message_class(type_name: str):
    from obm_msgs_py.topics import message_class
    try:
        return message_class(type_name)
    except LookupError as exc:
        raise UsageError(str(exc)) from None


def _topic_arg(parser) -> None:
    parser.add_argument("topic", help="topic name, e.g. /obm/joint_states")


# ---------------------------------------------------------------------------------------------- echo
def echo_arguments(parser) -> None:
    _topic_arg(parser)
    parser.add_argument("--once", action="store_true", help="print the first message and exit")
    parser.add_argument("--field", metavar="PATH",
                        help="print only this field: dotted path, integers index arrays (position.1)")
    parser.add_argument("--filter", metavar="EXPR", dest="filter_expr",
                        help="Python expression of the message m; only messages where it is true are printed, "
                             "e.g. \"m.status[0].name == 'plant_node'\" (as ros2 topic echo --filter)")
    parser.add_argument("--flow-style", action="store_true", help="print each message on one line")
    add_ros_arguments(parser)


def echo(args) -> int:
    topic = args.topic if args.topic.startswith("/") else "/" + args.topic
    with cli_node(args) as (node, executor):
        cls = _message_class(topic_type(node, topic, args.timeout))
        keep = _filter(args.filter_expr)
        queue: collections.deque = collections.deque()
        node.create_subscription(cls, topic, lambda msg: queue.append(msg), matching_qos(node, topic))
        printed = 0
        try:
            deadline = time.monotonic() + args.timeout
            while not interrupted():
                executor.spin_once(timeout_sec=0.05)
                while queue:
                    msg = queue.popleft()
                    if not keep(msg):
                        continue
                    value = select(to_plain(msg), args.field)
                    text = to_yaml(value) if not args.flow_style else _flow(value)
                    sys.stdout.write(text + ("" if text.endswith("\n") else "\n") + "---\n")
                    sys.stdout.flush()
                    printed += 1
                    if args.once:
                        return 0
                if args.once and not printed and time.monotonic() > deadline:
                    raise UsageError(f"no message on {topic} within {args.timeout:g} s")
        except KeyboardInterrupt:
            pass
        return 0


def _filter(expr: str | None):
    """``m -> bool`` from a ``--filter`` expression (an expression that fails is false)."""
    if not expr:
        return lambda m: True
    try:
        code = compile(expr, "--filter", "eval")
    except SyntaxError as exc:
        raise UsageError(f"--filter {expr!r} is not a Python expression: {exc.msg}") from None

    def keep(m) -> bool:
        try:
            return bool(eval(code, {"__builtins__": __builtins__, "math": math}, {"m": m}))  # noqa: S307
        except Exception:                 # noqa: BLE001 - e.g. an index out of range: not this message
            return False
    return keep


def _flow(value) -> str:
    import yaml
    return yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=1 << 30)


# ---------------------------------------------------------------------------------------------- hz
class RateStats:
    """ros2 topic hz's figures over a window of arrival times: average rate = 1 / mean period,
    min / max period, standard deviation of the period (population), window = arrivals held."""

    def __init__(self, window: int):
        self.times: collections.deque = collections.deque(maxlen=max(2, window))
        self.total = 0

    def add(self, t: float) -> None:
        self.times.append(t)
        self.total += 1

    def summary(self) -> dict | None:
        if len(self.times) < 2:
            return None
        t = list(self.times)
        d = [b - a for a, b in zip(t, t[1:])]
        mean = (t[-1] - t[0]) / len(d)
        std = math.sqrt(sum((x - mean) ** 2 for x in d) / len(d))
        return {"rate": 1.0 / mean if mean > 0 else math.inf, "min": min(d), "max": max(d), "std": std,
                "window": len(t)}

    @staticmethod
    def format(s: dict) -> str:
        return (f"average rate: {s['rate']:.3f}\n"
                f"\tmin: {s['min']:.3f}s max: {s['max']:.3f}s std dev: {s['std']:.5f}s window: {s['window']}")


def hz_arguments(parser) -> None:
    _topic_arg(parser)
    parser.add_argument("-w", "--window", type=int, default=10000, metavar="N",
                        help="arrivals the figures are computed over (default 10000, as ros2)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="stop after S s of measurement (default: until Ctrl-C)")
    add_ros_arguments(parser)


def hz(args) -> int:
    """Arrival times are the middleware's receive stamps (``received_timestamp``), so the figures do
    not include this process's executor latency; without them, the steady clock at the callback."""
    topic = args.topic if args.topic.startswith("/") else "/" + args.topic
    if args.window < 2:
        raise UsageError(f"--window {args.window}: need at least 2 arrivals")
    stats = RateStats(args.window)

    def on_message(_data, info):            # two arguments: rclpy passes the message info
        stamp = info.get("received_timestamp") if isinstance(info, dict) else None
        stats.add(stamp * 1e-9 if stamp else time.monotonic())

    with cli_node(args) as (node, executor):
        cls = _message_class(topic_type(node, topic, args.timeout))
        node.create_subscription(cls, topic, on_message, matching_qos(node, topic, depth=100), raw=True)
        start = time.monotonic()
        next_print, printed_total = start + HZ_PRINT_PERIOD, 0
        try:
            while args.duration is None or time.monotonic() - start < args.duration:
                executor.spin_once(timeout_sec=0.02)
                if interrupted():
                    return 0
                if time.monotonic() >= next_print:
                    next_print += HZ_PRINT_PERIOD
                    s = stats.summary()
                    if s is not None and stats.total != printed_total:
                        printed_total = stats.total
                        print(RateStats.format(s), flush=True)
                    elif s is not None:
                        print("no new messages", flush=True)
        except KeyboardInterrupt:
            return 0
    s = stats.summary()
    if s is None:
        raise UsageError(f"fewer than 2 messages on {topic} in {args.duration:g} s")
    if stats.total != printed_total:                  # the figures at the end of --duration
        print(RateStats.format(s), flush=True)
    return 0


# ---------------------------------------------------------------------------------------------- info
def info_arguments(parser) -> None:
    _topic_arg(parser)
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="also list every publisher and subscription: node, endpoint type, type hash, GID, QoS")
    parser.add_argument("--spin-time", type=float, default=1.0, metavar="S",
                        help="discovery has settled when the topic's endpoints have not changed for S s (default 1.0)")
    add_ros_arguments(parser, timeout=3.0)


def _duration(d) -> str:
    """A QoS duration as ros2 topic info -v prints it ('Infinite', or nanoseconds)."""
    ns = getattr(d, "nanoseconds", None)
    # infinite: rmw's int64 maximum, or DDS's {sec 0x7FFFFFFF, nanosec 999999999}
    if ns is None or ns >= 0x7FFFFFFFFFFFFFFF or ns == 0x7FFFFFFF * 10**9 + 999999999:
        return "Infinite"
    return f"{ns} nanoseconds"


def _endpoint_text(info) -> list[str]:
    q = info.qos_profile
    gid = ".".join(f"{b:02x}" for b in info.endpoint_gid)
    thash = str(getattr(info, "topic_type_hash", "") or "")
    return [f"Node name: {info.node_name}", f"Node namespace: {info.node_namespace}",
            f"Topic type: {info.topic_type}", f"Topic type hash: {thash}",
            f"Endpoint type: {info.endpoint_type.name}", f"GID: {gid}", "QoS profile:",
            f"  Reliability: {q.reliability.name}", f"  History (Depth): {q.history.name} ({q.depth})",
            f"  Durability: {q.durability.name}", f"  Lifespan: {_duration(q.lifespan)}",
            f"  Deadline: {_duration(q.deadline)}", f"  Liveliness: {q.liveliness.name}",
            f"  Liveliness lease duration: {_duration(q.liveliness_lease_duration)}", ""]


def topic_endpoints(node, topic: str, timeout: float, quiet: float):
    """(types, publishers, subscriptions) of ``topic`` once discovery has settled (the endpoints
    have not changed for ``quiet`` s); this process's own endpoints are left out. UsageError if
    the topic is not in the graph within ``timeout``."""
    own = (node.get_name(), node.get_namespace())
    latest: dict = {}

    def read():
        types = dict(node.get_topic_names_and_types()).get(topic)
        pubs = [i for i in node.get_publishers_info_by_topic(topic) if (i.node_name, i.node_namespace) != own]
        subs = [i for i in node.get_subscriptions_info_by_topic(topic) if (i.node_name, i.node_namespace) != own]
        if not types or not (pubs or subs):
            return None
        latest.update(types=sorted(types), pubs=pubs, subs=subs)
        return (tuple(sorted(types)), tuple(sorted(bytes(i.endpoint_gid) for i in pubs)),
                tuple(sorted(bytes(i.endpoint_gid) for i in subs)))

    if settled(read, timeout, quiet) is None:
        seen = sorted(n for n, _ in node.get_topic_names_and_types())
        raise UsageError(f"topic {topic} is not in the graph within {timeout:g} s (domain "
                         f"{node.context.get_domain_id()}); topics seen: {', '.join(seen) if seen else 'none'}")
    return latest["types"], latest["pubs"], latest["subs"]


def info(args) -> int:
    """ros2 topic info's lines: Type, Publisher count, Subscription count (-v: every endpoint)."""
    topic = args.topic if args.topic.startswith("/") else "/" + args.topic
    with cli_node(args) as (node, _executor):
        types, pubs, subs = topic_endpoints(node, topic, args.timeout, args.spin_time)
    lines = [f"Type: {', '.join(types)}"]
    if args.verbose:
        lines += ["", f"Publisher count: {len(pubs)}", ""]
        for i in pubs:
            lines += _endpoint_text(i)
        lines += [f"Subscription count: {len(subs)}", ""]
        for i in subs:
            lines += _endpoint_text(i)
    else:
        lines += [f"Publisher count: {len(pubs)}", f"Subscription count: {len(subs)}"]
    print("\n".join(lines).rstrip("\n"))
    return 0
