"""The live node: its own rclpy node (and, from ``obm live`` / ``obm rig --live``, its own process)
subscribed to the rig's topics, republishing them on a Foxglove WebSocket server (``foxglove-sdk``)
with their ros2msg schemas, plus the derived channels (:mod:`.feed`), and serving the dashboard.

Never on the plant's per-sample path: it only subscribes (raw CDR, no re-serialisation), and a
lockstep plant waits for it only at start, when the run asks for it (``require_subscribers``,
:func:`start_conditions`). Its readers take the writers' own QoS (:func:`obm_msgs_py.qos.publisher_qos`:
TRANSIENT_LOCAL on the sample topics, like the recorder), so a reader that pairs after the first samples
still gets them from the writer's history: the start conditions count subscribers, and another
subscriber of the same topic (a recording started from the page, the recorder, a second viewer) can
make the count before this node's own reader has paired.
"""
from __future__ import annotations

import collections
import threading
from dataclasses import dataclass, field
from pathlib import Path

from obm_msgs_py import qos, topics

from . import channels as ch
from . import services
from .feed import Feed

NODE_NAME = "live_view"
DEFAULT_PORT = 8765
DEFAULT_HTTP_PORT = 8766
BACKLOG = 65536         # messages queued per client before the oldest is dropped (~6 s of every channel at 1 kHz,
#                         a whole 5 s lockstep burst of ~6,500 messages several times over; ~20 MB for a stalled client)


def start_conditions(n_live: int = 1, mode: str = "lockstep") -> tuple[dict, dict]:
    """(require_subscribers for GraphOptions, node_params) that make a rig wait at start until
    ``n_live`` live nodes' subscriptions are in the graph, and the plant's writers matched with them
    (``require_matched`` through ``require_subscribers``). In lockstep the controller's writers too
    (``controller_node.require_matched``), so that a live node sees every sample from sample 0; in
    realtime the controller must not hold its answers back for a viewer (the plant does not wait), so a
    live node may miss the controller's first answers while its writers pair.

    /diagnostics is a start condition too (2 + ``n_live``: the run's recorder and its health reader,
    and the live nodes), on the plant's writer and, in lockstep, the controller's: its writers stay
    VOLATILE (the ROS convention, so a reader of the topic also matches other packages' diagnostics),
    so a live reader that pairs after the run has begun gets none of the diagnostics published before
    (a busy clone's lockstep run: every sample at the view, no diagnostics; docs/live.md)."""
    subs = {topics.JOINT_STATES: 2 + n_live, topics.GYRO: 2 + n_live, topics.GROUND_TRUTH: 1 + n_live,
            topics.JOINT_COMMAND: 2 + n_live, topics.REFERENCE: 1 + n_live, topics.CONTROLLER_STATE: 1 + n_live,
            topics.DIAGNOSTICS: 2 + n_live}
    if mode != "lockstep":
        return subs, {}
    outputs = [f"{t}:{subs[t]}" for t in (topics.JOINT_COMMAND, topics.REFERENCE, topics.CONTROLLER_STATE,
                                          topics.DIAGNOSTICS)]
    return subs, {"controller_node": {"require_subscribers": outputs, "require_matched": outputs}}


def _parameter(node, context, node_name: str, name: str, timeout: float):
    """The ParameterValue of ``name`` on the running node ``node_name``, or None when its parameter
    service does not answer within ``timeout`` s."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor
    client = node.create_client(GetParameters, f"/{node_name}/get_parameters")
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        future = client.call_async(GetParameters.Request(names=[name]))
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        if not future.done() or future.result() is None or not future.result().values:
            return None
        return future.result().values[0]
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_client(client)


def plant_scenario(node, context, timeout: float = 5.0) -> str | None:
    """The scenario file the running plant_node loaded (its ``scenario`` parameter), or None when no
    plant answers within ``timeout`` s (the rig is not running yet). 5 s: discovering a running
    plant's service can take over 1 s on a loaded machine (the default scenario was taken then)."""
    value = _parameter(node, context, "plant_node", "scenario", timeout)
    value = value.string_value if value is not None else None
    return value if value and Path(value).is_file() else None


def rig_relays(node, context, timeout: float = 5.0) -> bool:
    """True when the running rig's recorder relays to live views (its ``live_relay`` parameter, set by
    ``obm rig --live``: :mod:`obm_control.graph.relay`); False when it does not, or no recorder answers within
    ``timeout`` s (a rig started another way)."""
    from rcl_interfaces.msg import ParameterType

    from ..graph.relay import RECORDER_NODE, RELAY_PARAMETER
    value = _parameter(node, context, RECORDER_NODE, RELAY_PARAMETER, timeout)
    return value is not None and value.type == ParameterType.PARAMETER_INTEGER and value.integer_value > 0


@dataclass
class LiveOptions:
    host: str = "127.0.0.1"
    port: int = DEFAULT_PORT            # WebSocket (0: any free port)
    http_port: int | None = DEFAULT_HTTP_PORT   # dashboard page (None: no page; 0: any free port)
    scenario: object = None             # the run's scenario spec (problem, payload, torque-limit scale);
    #                                     None: the running plant's (else the default), "": the default
    mode: str = "live"
    extra_services: list = field(default_factory=list)
    source: str = "topics"              # "topics": subscribe to the rig's topics; "relay": to the batches of
    #                                     the run's recorder (obm rig --live; obm_control.graph.relay); "auto":
    #                                     the relay if the running rig's recorder offers one (rig_relays)


class LiveView:
    """The Foxglove server, its channels and the dashboard page; ``feed(topic, cdr, t_ns)`` publishes."""

    def __init__(self, opts: LiveOptions, scenario, *, services_list=(), nominal=None,
                 playback_time_range=None, listener=None) -> None:
        import foxglove
        from foxglove.websocket import Capability
        self.fox_context = foxglove.Context()
        self.channels = ch.Channels(self.fox_context)
        self.feed = Feed(self.channels, scenario, nominal)
        self.scenario = scenario
        from obm_msgs_py.errors import RunFailed
        caps = [Capability.Services, Capability.Time]
        try:
            self.server = foxglove.start_server(
                name=f"obm live ({opts.mode})", host=opts.host, port=opts.port, capabilities=caps,
                supported_encodings=["json"], services=list(services_list), context=self.fox_context,
                playback_time_range=playback_time_range, server_listener=listener, message_backlog_size=BACKLOG)
        except (RuntimeError, OSError, ValueError) as exc:
            raise RunFailed(f"cannot listen on {opts.host}:{opts.port} (--host/--port): {exc}") from None
        self.port = self.server.port
        self.page = None
        if opts.http_port is not None:
            from ..laws import law_names
            from .page import DashboardServer
            try:
                self.page = DashboardServer(opts.host, opts.http_port, {
                    "ws_port": self.port, "mode": opts.mode, "scenario": scenario.name, "problem": scenario.problem,
                    "controller": scenario.controller.get("name"), "laws": law_names()})
            except OSError as exc:
                self.server.stop()
                raise RunFailed(f"cannot serve the page on {opts.host}:{opts.http_port} (--http-port): "
                                f"{exc.strerror or exc}") from None
        self.host = opts.host

    @property
    def ws_url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def page_url(self) -> str | None:
        return None if self.page is None else f"http://{self.host}:{self.page.port}/"

    def status(self, **kw) -> None:
        self.channels.derived(ch.STATUS, {"scenario": self.scenario.name, **kw})

    def close(self) -> None:
        if self.page is not None:
            self.page.stop()
        self.server.stop()
        self.channels.close()


STOP_DRAIN_S = 10.0     # at most this long a recording's stop waits for its recorder to catch up with the view
PREROLL_NS = 2 * 10**9  # relay: a recording from the page begins with the last 2 s (log time) the view has had,
#                         so it holds the moment of the click whatever the page lagged behind the view


def _page_recorder():
    """A BagRecorder that keeps the newest /obm/joint_states stamp it wrote (``last_ns``)."""
    from obm_msgs_py.bag import BagRecorder
    from obm_msgs_py.convert import cdr_stamp_ns

    class PageRecorder(BagRecorder):
        last_ns = None

        def _on_message(self, topic, data, info):
            super()._on_message(topic, data, info)
            if topic == topics.JOINT_STATES:
                self.last_ns = max(cdr_stamp_ns(data), self.last_ns or 0)
    return PageRecorder


class _RelayRecording:
    """The page's recording when the view reads the relay: the relayed bytes (the run's own bag's)
    written as they come, so nothing subscribes to the rig's topics for it and it is never behind."""

    def __init__(self, writer) -> None:
        self.writer = writer
        self._counts: dict[str, int] = {}
        for name in topics.RECORDED_TOPICS:
            writer.add_topic(name, topics.TOPICS[name].type)

    def write(self, topic: str, data: bytes, log_ns: int) -> None:
        if self.writer.write(topic, data, log_ns):
            self._counts[topic] = self._counts.get(topic, 0) + 1

    @property
    def counts(self) -> dict[str, int]:
        return dict(self._counts)

    def stop(self) -> None:
        """Nothing to unsubscribe: the batches stop coming here when the recording is dropped."""


def _drain(recorder, target_ns, timeout: float = STOP_DRAIN_S) -> int:
    """Wait until ``recorder`` has written the joint-state sample ``target_ns`` (the newest sample of any
    topic the view has: under load one subscription can lag another in the same process). A recording
    started mid-run first writes the writers' history (up to 1000 samples per topic), so on a loaded
    machine it can run seconds behind the view. Returns how far it is still behind [ns] (0: caught up)
    after at most ``timeout`` s; the executor keeps serving it meanwhile (another thread)."""
    import time
    if target_ns is None:
        return 0
    written = lambda: recorder.last_ns if recorder.last_ns is not None else 0   # noqa: E731
    deadline = time.monotonic() + timeout
    while written() < target_ns and time.monotonic() < deadline:
        time.sleep(0.01)
    return max(0, target_ns - written())


class LiveNode:
    """The rclpy node feeding a :class:`LiveView` from the rig's topics, with the controller-swap and
    recording services. ``spin()`` until ``stop`` is set or the context shuts down."""

    def __init__(self, context, opts: LiveOptions) -> None:
        from rclpy.node import Node

        from obm_plant.scenario import load_scenario
        if opts.source not in ("topics", "relay", "auto"):
            raise ValueError(f"live source {opts.source!r} is unknown; allowed: topics, relay, auto")
        self.context = context
        self.opts = opts
        self.node = Node(NODE_NAME, context=context)
        spec = opts.scenario
        plant_up = None
        if spec is None:                     # not given: the running plant's, else the default
            spec = plant_scenario(self.node, context)
            plant_up = spec is not None
            if spec is None:
                self.node.get_logger().warning("no running plant_node answered within 5 s: derived channels use "
                                               "the default scenario (give --scenario for another)")
        self.scenario = load_scenario(spec or None)
        self.source = opts.source
        if self.source == "auto":            # a rig already found answers at once; none found: ask briefly
            self.source = "relay" if plant_up is not False and \
                rig_relays(self.node, context, timeout=2.0 if plant_up else 5.0) else "topics"
            self.node.get_logger().info(f"reading the rig's {'recorder relay' if self.source == 'relay' else 'topics'}")
        self.recording: dict | None = None
        self.bad_batches = 0                      # relay batches that could not be read
        self.bad_messages = 0                     # relayed messages the view could not read (the rest go on)
        self._lock = threading.Lock()
        self._frames_lock = threading.Lock()       # a batch is fed whole before a recording starts or after
        self._recent: collections.deque = collections.deque()   # relay: the pre-roll of a page recording
        svc = [services.json_service(services.CONTROLLER_SET, self._controller_set,
                                     {"name": {"type": "string"}, "design": {"type": "string"},
                                      "base_source": {"type": "string"}},
                                     {"accepted": {"type": "boolean"}, "message": {"type": "string"}}),
               services.json_service(services.RECORD, self._record,
                                     {"action": {"type": "string"}, "path": {"type": "string"}},
                                     {"recording": {"type": ["string", "null"]}, "message": {"type": "string"}})]
        self.view = LiveView(opts, self.scenario, services_list=svc)
        self.subs = []
        if self.source == "relay":
            from std_msgs.msg import UInt8MultiArray

            from ..graph import relay
            self.subs.append(self.node.create_subscription(UInt8MultiArray, relay.TOPIC, self._on_batch,
                                                           relay.relay_qos(), raw=True))
            return
        for name in ch.RAW_TOPICS:
            spec = topics.TOPICS[name]
            profile = qos.publisher_qos(name)       # the writer's history too (see the module docstring)
            self.subs.append(self.node.create_subscription(
                spec.msg_class, name, self._callback(name), profile, raw=True))

    def _on_batch(self, data: bytes) -> None:
        """A relay batch: every frame to the view (the raw channels it serves, the derived ones), and
        to the page's recording if one runs (the bytes the run's own bag got)."""
        from ..graph import relay
        feed, raw, recent = self.view.feed, ch.RAW_TOPICS, self._recent
        try:
            with self._frames_lock:
                rec = self.recording
                for frame in relay.frames(data):
                    topic, cdr, log_ns = frame
                    if rec is not None:
                        rec["recorder"].write(topic, cdr, log_ns)
                    recent.append(frame)
                    if topic in raw:
                        try:
                            feed(topic, cdr, log_ns)
                        except ValueError as exc:       # one message the derived channels cannot read
                            self.bad_messages += 1
                            if self.bad_messages == 1:
                                self.node.get_logger().warning(f"live relay: a {topic} message not read ({exc})")
                while recent and recent[0][2] < recent[-1][2] - PREROLL_NS:
                    recent.popleft()
        except ValueError as exc:
            self.bad_batches += 1
            if self.bad_batches == 1:
                self.node.get_logger().warning(f"live relay: a batch not read ({exc})")

    def _callback(self, name: str):
        from obm_msgs_py.convert import cdr_stamp_ns, has_leading_stamp
        stamped = has_leading_stamp(topics.TOPICS[name].msg_class)
        feed = self.view.feed

        def on_data(data: bytes) -> None:
            feed(name, data, cdr_stamp_ns(data) if stamped else None)
        return on_data

    # ---- services (called on the SDK's threads) ----------------------------------------------
    def _controller_set(self, body: dict) -> dict:
        with self._lock:                 # one swap at a time, as one CLI call at a time
            return services.controller_set(body, context=self.context)

    def _record(self, body: dict) -> dict:
        action = body.get("action")
        with self._lock:
            if action == "start":
                if self.recording is not None:
                    return {"recording": self.recording["path"], "message": "already recording"}
                from ..graph.recording import open_bag
                from ..graph.options import default_bag_path
                path = Path(body.get("path") or default_bag_path(self.scenario.name, "live"))
                writer = open_bag(path, self.scenario)
                if self.source == "relay":
                    rec = _RelayRecording(writer)
                    with self._frames_lock:            # the pre-roll, then every batch after it
                        for frame in self._recent:
                            rec.write(*frame)
                        self.recording = {"path": str(path), "writer": writer, "recorder": rec}
                else:
                    rec = _page_recorder()(self.node, topics.RECORDED_TOPICS, writer, canonicalize=True)
                    self.recording = {"path": str(path), "writer": writer, "recorder": rec}
                self.view.status(recording=str(path))
                return {"recording": str(path), "message": f"recording {path}"}
            if action == "stop":
                if self.recording is None:
                    return {"recording": None, "message": "not recording"}
                rec = self.recording
                self.recording = None
                behind = 0 if isinstance(rec["recorder"], _RelayRecording) else \
                    _drain(rec["recorder"], max((t for name, t in self.view.feed.last_ns.items()
                                                if name != topics.DIAGNOSTICS), default=None))
                rec["recorder"].stop()
                rec["writer"].close()
                counts = rec["recorder"].counts
                self.view.status(recording=None)
                lag = f"; {behind * 1e-9:.2f} s of samples behind the view at the stop" if behind else ""
                return {"recording": None, "message": f"wrote {rec['path']} ({sum(counts.values())} messages{lag})",
                        "path": rec["path"], "counts": counts}
            path = self.recording and self.recording["path"]
            if action == "status":
                return {"recording": path, "message": f"recording {path}" if path else "not recording"}
            return {"recording": path, "message": f"action {action!r} is unknown; allowed: start, stop, status"}

    def spin(self, stop: threading.Event) -> None:
        """Serve the subscriptions (rclpy's EventsExecutor, the rig's own) until ``stop`` is set."""
        from rclpy.task import Future

        from obm_msgs_py.nodeutil import make_executor
        executor = make_executor("events", self.context)
        executor.add_node(self.node)
        done = Future()
        watcher = threading.Thread(target=lambda: (stop.wait(), done.set_result(True)), daemon=True)
        watcher.start()
        try:
            while self.context.ok() and not done.done():
                executor.spin_until_future_complete(done, timeout_sec=0.2)
        finally:
            stop.set()
            executor.remove_node(self.node)
            executor.shutdown()

    def close(self) -> None:
        if self.recording is not None:
            self._record({"action": "stop"})
        self.view.close()
        self.node.destroy_node()
