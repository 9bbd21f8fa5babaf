"""``obm live BAG``: a recorded run played back on the live channels (the same raw and derived
channels as the live node, :mod:`.feed`), with play, pause, seek (scrub) and rate from the dashboard
(the ``/obm/live/playback`` service) or from Foxglove's own playback controls (PlaybackControl)."""
from __future__ import annotations

import bisect
import threading
import time

from obm_msgs_py.bag import BagReader

from . import channels as ch
from . import services
from .server import LiveOptions, LiveView

RATES = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0)


class Replay:
    """Messages of a bag in log-time order, published from a player thread at ``rate`` x recorded time."""

    def __init__(self, bag, opts: LiveOptions, *, rate: float = 1.0, start_paused: bool = False) -> None:
        from ..baglog import read_run
        run = read_run(bag)
        self.bag = str(bag)
        self.scenario = run["scenario"]
        with BagReader(bag) as reader:
            self.messages = [(m.log_time_ns, m.topic, m.data) for m in reader.messages(list(
                t for t in ch.RAW_TOPICS if t in reader.topics), decode=False)]
        if not self.messages:
            from obm_msgs_py.errors import UserError
            raise UserError(f"{bag}: none of the rig's topics is in the bag")
        self.times = [m[0] for m in self.messages]
        self.start_ns, self.end_ns = self.times[0], self.times[-1]
        self._cond = threading.Condition()
        self.index = 0
        self.playing = not start_paused
        self.rate = float(rate)
        self.position_ns = self.start_ns
        self._stop = False
        self._did_seek = False
        svc = [services.json_service(services.PLAYBACK, self.command,
                                     {"command": {"type": "string"}, "value": {"type": "number"}},
                                     {"playing": {"type": "boolean"}, "rate": {"type": "number"},
                                      "time": {"type": "number"}})]
        self.view = LiveView(LiveOptions(host=opts.host, port=opts.port, http_port=opts.http_port, mode="replay"),
                             self.scenario, services_list=svc, nominal=run["nominal"],
                             playback_time_range=(self.start_ns, self.end_ns), listener=_Listener(self))
        self.thread = threading.Thread(target=self._play, name="replay", daemon=True)

    # ---- control ----------------------------------------------------------------------------
    def state(self) -> dict:
        return {"mode": "replay", "bag": self.bag, "playing": self.playing, "rate": self.rate,
                "time": self.position_ns * 1e-9, "start": self.start_ns * 1e-9, "end": self.end_ns * 1e-9,
                "index": self.index, "count": len(self.messages)}

    def command(self, body: dict) -> dict:
        """play | pause | seek (value: s from the start of the bag) | rate (value: factor > 0)."""
        cmd, value = body.get("command"), body.get("value")
        with self._cond:
            if cmd == "play":
                self.playing = True
                if self.index >= len(self.messages):
                    self._seek(self.start_ns)
            elif cmd == "pause":
                self.playing = False
            elif cmd == "seek":
                self._seek(self.start_ns + int(float(value) * 1e9))
            elif cmd == "rate":
                if not float(value) > 0:
                    return {**self.state(), "error": f"rate {value}: must be > 0"}
                self.rate = float(value)
            else:
                return {**self.state(), "error": f"command {cmd!r} is unknown; allowed: play, pause, seek, rate"}
            self._cond.notify_all()
            # the answer to a seek says so: the page clears its plots on it, not only on the next
            # broadcast status (which can come after the answer, and new samples after that)
            return {**self.state(), **({"did_seek": True} if cmd == "seek" else {})}

    def _seek(self, t_ns: int) -> None:
        t_ns = min(max(int(t_ns), self.start_ns), self.end_ns)
        self.index = bisect.bisect_left(self.times, t_ns)
        self.position_ns = t_ns
        self._did_seek = True
        self.view.feed.reset()

    def playback_request(self, request):
        """Foxglove's own playback controls (PlaybackControl capability): play/pause, speed, seek."""
        from foxglove.websocket import PlaybackCommand, PlaybackState, PlaybackStatus
        with self._cond:
            if request.seek_time is not None:
                self._seek(request.seek_time)
            if request.playback_speed and request.playback_speed > 0:
                self.rate = float(request.playback_speed)
            self.playing = request.playback_command == PlaybackCommand.Play
            self._cond.notify_all()
            status = PlaybackStatus.Playing if self.playing else PlaybackStatus.Paused
            return PlaybackState(status=status, current_time=self.position_ns, playback_speed=self.rate,
                                 did_seek=request.seek_time is not None, request_id=request.request_id)

    # ---- player -----------------------------------------------------------------------------
    def _play(self) -> None:
        last_status = 0.0
        wall = time.monotonic()
        while True:
            with self._cond:
                if self._stop:
                    return
                now = time.monotonic()
                if self.playing:
                    self.position_ns = min(self.end_ns, self.position_ns + int((now - wall) * self.rate * 1e9))
                wall = now
                batch = []
                while self.playing and self.index < len(self.messages) and self.times[self.index] <= self.position_ns:
                    batch.append(self.messages[self.index])
                    self.index += 1
                if self.playing and self.index >= len(self.messages):
                    self.playing = False                 # the end: paused there
                state, seek = self.state(), self._did_seek
                self._did_seek = False
            for t_ns, topic, data in batch:
                self.view.feed(topic, data, t_ns)
            if batch or seek or now - last_status > 0.25:
                self.view.status(**state, did_seek=seek)
                self.view.server.broadcast_time(self.position_ns)
                last_status = now
            with self._cond:
                if not self._stop:
                    self._cond.wait(timeout=0.02 if self.playing else 0.25)

    def start(self) -> None:
        self.thread.start()

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self.thread.join(timeout=5)
        self.view.close()


def _listener_base():
    from foxglove.websocket import ServerListener
    return ServerListener


class _Listener(_listener_base()):
    """The server listener: every callback of ``foxglove.websocket.ServerListener`` (its defaults),
    playback requests to the :class:`Replay`."""

    def __init__(self, replay: Replay) -> None:
        self.replay = replay

    def on_playback_control_request(self, playback_control_request):
        return self.replay.playback_request(playback_control_request)
