"""The start handshake: the plant is told to start (its ``start`` parameter) only once the
recorder has matched a publisher on every recorded topic, the plant's parameter service is up and
the extra start conditions (matched subscribers/publishers) hold; the plant itself then waits for
its writers to pair with the subscriptions (``require_matched``) before sample 0."""
from __future__ import annotations

from rcl_interfaces.srv import SetParameters

from obm_msgs_py import topics


class StartHandshake:
    """Start client on the recorder node; ``ready(recorder)`` then ``send()`` once."""

    def __init__(self, node, require_subscribers: dict, require_publishers: dict) -> None:
        self.node = node
        self.client = node.create_client(SetParameters, "/plant_node/set_parameters")
        self.require_subscribers = require_subscribers
        self.require_publishers = require_publishers
        self.future = None

    def ready(self, recorder) -> bool:
        """The recorder has matched a publisher on every topic (3 on /diagnostics) and the plant is up;
        the required publishers are in the graph and, on a recorded topic, paired with the recorder's
        subscription (its reader: a writer the graph shows but the reader has not paired with yet
        loses what it publishes in between)."""
        need = {name: 1 for name in topics.RECORDED_TOPICS}
        need[topics.DIAGNOSTICS] = 3
        counts = recorder.publisher_counts()
        node = self.node
        return (all(counts.get(k, 0) >= v for k, v in need.items()) and self.client.service_is_ready()
                and all(node.count_subscribers(t) >= n for t, n in self.require_subscribers.items())
                and all(node.count_publishers(t) >= n for t, n in self.require_publishers.items())
                and all(counts.get(t, 0) >= n for t, n in self.require_publishers.items() if t in counts))

    def send(self) -> None:
        from rclpy.parameter import Parameter
        req = SetParameters.Request()
        req.parameters = [Parameter("start", value=True).to_parameter_msg()]
        self.future = self.client.call_async(req)
