"""The start handshake: the plant is told to start (its ``start`` parameter) only once the
recorder has matched a publisher on every recorded topic, the plant's parameter service is up,
the loop nodes' readers have paired with their publishers (their ``~/inputs_matched`` services) and
the extra start conditions (matched subscribers/publishers) hold; the plant itself then waits for
its writers to pair with the subscriptions (``require_matched``) before sample 0."""
from __future__ import annotations

import time

from rcl_interfaces.srv import SetParameters

from obm_msgs_py import topics
from obm_msgs_py.nodeutil import INPUTS_MATCHED

LOOP_NODES = ("controller_node", "estimator_node")
INPUTS_WAIT = 15.0      # s: at most this long the start waits for the loop nodes' readers (then a warning)
ASK_AGAIN = 0.05        # s between questions to a node whose readers had not all paired
ANSWER_WAIT = 2.0       # s: a question without an answer by then is asked again


class _InputsMatched:
    """Asks one loop node's ``~/inputs_matched`` until it answers success (then ``ok`` stays True)."""

    def __init__(self, node, name: str) -> None:
        from std_srvs.srv import Trigger
        self.name = name
        self.client = node.create_client(Trigger, f"/{name}/{INPUTS_MATCHED}")
        self.request = Trigger.Request()
        self.future, self.asked, self.ok, self.last = None, 0.0, False, "not asked"

    def poll(self) -> bool:
        now = time.monotonic()
        if self.ok:
            return True
        if self.future is not None and self.future.done():
            result = self.future.result()
            self.future = None
            if result is not None:
                self.ok, self.last = bool(result.success), result.message
                if self.ok:
                    return True
        if self.future is not None and now - self.asked > ANSWER_WAIT:
            self.client.remove_pending_request(self.future)
            self.future = None
        if self.future is None and now - self.asked >= ASK_AGAIN and self.client.service_is_ready():
            self.future, self.asked = self.client.call_async(self.request), now
        return False


class StartHandshake:
    """Start client on the recorder node; ``ready(recorder)`` then ``send()`` once."""

    def __init__(self, node, require_subscribers: dict, require_publishers: dict) -> None:
        self.node = node
        self.client = node.create_client(SetParameters, "/plant_node/set_parameters")
        self.require_subscribers = require_subscribers
        self.require_publishers = require_publishers
        self.inputs = [_InputsMatched(node, name) for name in LOOP_NODES]
        self.future = None
        self._rest_since = None

    def ready(self, recorder) -> bool:
        """The recorder has matched a publisher on every topic (3 on /diagnostics) and the plant is up;
        the required publishers are in the graph and, on a recorded topic, paired with the recorder's
        subscription (its reader: a writer the graph shows but the reader has not paired with yet
        loses what it publishes in between); and the controller's and the estimator's readers have
        paired with their publishers (asked through their ``~/inputs_matched``: the plant's
        ``require_matched`` sees its writers' side only). That last condition waits at most
        :data:`INPUTS_WAIT` s once the rest holds, then the run starts with a warning."""
        need = {name: 1 for name in topics.RECORDED_TOPICS}
        need[topics.DIAGNOSTICS] = 3
        counts = recorder.publisher_counts()
        node = self.node
        rest = (all(counts.get(k, 0) >= v for k, v in need.items()) and self.client.service_is_ready()
                and all(node.count_subscribers(t) >= n for t, n in self.require_subscribers.items())
                and all(node.count_publishers(t) >= n for t, n in self.require_publishers.items())
                and all(counts.get(t, 0) >= n for t, n in self.require_publishers.items() if t in counts))
        inputs = all([q.poll() for q in self.inputs])          # every node asked, in every poll
        if not rest:
            return False
        if inputs:
            return True
        now = time.monotonic()
        self._rest_since = self._rest_since or now
        if now - self._rest_since < INPUTS_WAIT:
            return False
        node.get_logger().warning("starting although not every loop node's readers have paired: " + "; ".join(
            f"{q.name}: {q.last}" for q in self.inputs if not q.ok))
        return True

    def send(self) -> None:
        from rclpy.parameter import Parameter
        req = SetParameters.Request()
        req.parameters = [Parameter("start", value=True).to_parameter_msg()]
        self.future = self.client.call_async(req)
