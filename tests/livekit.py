"""Test helpers for the live view: a plain Foxglove-protocol WebSocket client (``websockets``,
subprotocol ``foxglove.sdk.v1``) on its own thread, and the live server process."""
from __future__ import annotations

import asyncio
import json
import struct
import threading
import time

HANG = 30.0          # s: bounds a wait only a hung machine exceeds; never what a test checks


def wait_until(cond, what, timeout=HANG, poll=0.005):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"no result after {timeout} s waiting for {what() if callable(what) else what}"
        time.sleep(poll)


class FoxgloveClient:
    """Connects, records ``channels`` (advertise) and ``services``; ``subscribe(topics)``; every message
    received per topic in ``messages[topic]`` as (log_time_ns, payload bytes); ``call(service, dict)``."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.channels: dict[int, dict] = {}
        self.services: dict[str, int] = {}
        self.messages: dict[str, list] = {}
        self.subprotocol = None
        self._sub_topic: dict[int, str] = {}
        self._responses: dict[int, asyncio.Future] = {}
        self._call_id = 0
        self._lock = threading.Lock()
        self.loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self.error = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self._ready.wait(HANG), "the WebSocket client did not connect"
        assert self.error is None, self.error

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        self.loop.run_until_complete(self._main())

    async def _main(self) -> None:
        import websockets
        try:
            self.ws = await websockets.connect(self.url, subprotocols=["foxglove.sdk.v1"], max_size=None,
                                                close_timeout=1)
        except Exception as exc:  # noqa: BLE001 - reported by the constructor
            self.error = exc
            self._ready.set()
            return
        self.subprotocol = self.ws.subprotocol
        self._ready.set()
        try:
            async for m in self.ws:
                if isinstance(m, str):
                    self._text(json.loads(m))
                else:
                    self._binary(m)
        except Exception:  # noqa: BLE001 - the connection closed
            pass

    def _text(self, msg: dict) -> None:
        with self._lock:
            if msg["op"] == "advertise":
                for c in msg["channels"]:
                    self.channels[c["id"]] = c
            elif msg["op"] == "advertiseServices":
                for s in msg["services"]:
                    self.services[s["name"]] = s["id"]
            elif msg["op"] == "serviceCallFailure":
                fut = self._responses.pop(msg["callId"], None)
                if fut:
                    fut.set_exception(RuntimeError(msg["message"]))

    def _binary(self, m: bytes) -> None:
        op = m[0]
        if op == 1:
            sub, t = struct.unpack_from("<IQ", m, 1)
            with self._lock:
                self.messages.setdefault(self._sub_topic[sub], []).append((t, bytes(m[13:])))
        elif op == 3:
            _, call_id, n = struct.unpack_from("<III", m, 1)
            fut = self._responses.pop(call_id, None)
            if fut:
                fut.set_result(json.loads(m[13 + n:]))

    def topics(self) -> dict[str, dict]:
        with self._lock:
            return {c["topic"]: c for c in self.channels.values()}

    def count(self, topic: str) -> int:
        with self._lock:
            return len(self.messages.get(topic, ()))

    def subscribe(self, topics) -> None:
        by_topic = self.topics()
        subs = []
        for t in topics:
            cid = by_topic[t]["id"]
            self._sub_topic[cid] = t
            subs.append({"id": cid, "channelId": cid})
        self._send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def _send(self, data) -> None:
        asyncio.run_coroutine_threadsafe(self.ws.send(data), self.loop).result(HANG)

    def call(self, service: str, body: dict, timeout: float = HANG) -> dict:
        """A service call (the server handles a client's messages in order: a call answered means
        every earlier subscribe was handled)."""
        self._call_id += 1
        cid = self._call_id
        fut = self.loop.create_future()

        def register():
            self._responses[cid] = fut
        self.loop.call_soon_threadsafe(register)
        payload = json.dumps(body).encode()
        frame = struct.pack("<BIII", 2, self.services[service], cid, 4) + b"json" + payload
        self._send(frame)

        async def wait():
            return await asyncio.wait_for(fut, timeout)
        return asyncio.run_coroutine_threadsafe(wait(), self.loop).result(timeout + 1)

    def close(self) -> None:
        async def close():
            await self.ws.close()
        if self.error is None:      # the reader task ends with the connection, and the loop with it
            asyncio.run_coroutine_threadsafe(close(), self.loop)
        self.thread.join(HANG)
        assert not self.thread.is_alive(), "the WebSocket client did not close"
        self.loop.close()
