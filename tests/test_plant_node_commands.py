"""The plant node's command handling: the window between 'start' and its first sample, the last sample's late
answer, and the realtime gyro's wait for the command."""
from __future__ import annotations


def test_a_command_before_the_first_sample_is_stale_not_a_crash(node_ctx, monkeypatch):
    """A realtime plant that has started but not yet published sample 0 counts an arriving command
    (another graph's, or a late one) as stale; before, the callback raised AttributeError."""
    monkeypatch.delenv("OBM_COMMAND_KEY", raising=False)
    from obm_msgs_py import convert
    from obm_msgs_py.nodeutil import overrides
    from obm_plant.plant_node import PlantNode
    plant = PlantNode(context=node_ctx, parameter_overrides=overrides({"mode": "realtime", "autostart": False}))
    try:
        plant.started = True                    # the window: started, sample 0 not yet published
        plant._on_command(convert.make_command(0, [0.01, 0.0]))
        plant._on_command(convert.make_command(10_000_000, [0.01, 0.0]))
        assert plant.stale_commands == 2
        assert plant.tau.tolist() == [0.0, 0.0]
    finally:
        plant.started = False
        plant.destroy_node()


def test_the_last_samples_late_answer_is_counted_before_the_run_ends(node_ctx, monkeypatch):
    """Realtime: the answer to the last sample that comes after the next tick is waited for (up to
    command_timeout) and counted as stale before the final status, as the recorder records it; before,
    the plant finished at the tick and dropped it uncounted (a busy host: bag one command ahead)."""
    import threading
    import time
    monkeypatch.delenv("OBM_COMMAND_KEY", raising=False)
    from obm_msgs_py import wire
    from obm_msgs_py.nodeutil import overrides
    from obm_plant.plant_node import PlantNode
    plant = PlantNode(context=node_ctx, parameter_overrides=overrides(
        {"mode": "realtime", "autostart": False, "duration": 0.05, "command_timeout": 30.0}))
    try:
        plant.started = True
        plant._t0_wall = time.monotonic()       # what _start_realtime sets
        n = plant.n
        plant._publish_sample(n)                # the last sample, not answered by its next tick
        plant.k = n
        def answer_late():                       # once the tick has begun (it marks the sample answered)
            deadline = time.monotonic() + 60.0
            while not plant._answered and time.monotonic() < deadline:
                time.sleep(0.001)
            plant._on_command(wire.command_bytes(n * plant.Ts_ns, [0.01, 0.0]))
        late = threading.Thread(target=answer_late)
        late.start()
        plant._realtime_tick(n, time.monotonic())
        late.join()
        assert plant.done
        assert plant.stale_commands == 1
    finally:
        plant.started = False
        plant.destroy_node()


class _Stamps:
    """A publisher stand-in that keeps each publish's time.monotonic()."""

    def __init__(self):
        self.times = []

    def publish(self, _msg):
        import time
        self.times.append(time.monotonic())


def _realtime_plant(node_ctx, monkeypatch):
    monkeypatch.delenv("OBM_COMMAND_KEY", raising=False)
    from obm_msgs_py.nodeutil import overrides
    from obm_plant.plant_node import PlantNode
    plant = PlantNode(context=node_ctx, parameter_overrides=overrides({"mode": "realtime", "autostart": False}))
    plant.pub_gyro = _Stamps()
    return plant


def test_the_gyro_waits_for_the_command_from_the_samples_publish(node_ctx, monkeypatch):
    """Realtime, no command yet: the sample's gyro goes out 1 ms after the sample's publish, not 1 ms
    after the sample instant, which the integration before the publish has eaten into (here 0.9 ms
    of it: the old deadline was 0.1 ms after the publish)."""
    import time
    plant = _realtime_plant(node_ctx, monkeypatch)
    try:
        assert plant.Ts == 0.01 and plant._gyro_wait == 0.001
        plant._answer_event.clear()
        plant._pending_gyro = b"gyro"
        now = time.monotonic()
        plant._t_pub_wall = now
        plant._publish_gyro_after_answer(now - 0.0009)
        assert len(plant.pub_gyro.times) == 1 and plant._pending_gyro is None
        assert plant.pub_gyro.times[0] - now >= 0.001 - 1e-6     # a wait never ends early
    finally:
        plant.destroy_node()


def test_the_gyros_wait_ends_half_a_period_after_the_instant(node_ctx, monkeypatch):
    """However long the wait after the publish, the sampling thread is free for the next sample:
    the gyro goes out at the latest Ts/2 after the sample instant (here, with a 2 s period, 1 ms after
    the publish, against 0.5 s with a 3/4 Ts bound and 5 s with none); a command already in ends the
    wait at once."""
    import time
    plant = _realtime_plant(node_ctx, monkeypatch)
    try:
        plant._gyro_wait = 5.0
        plant.Ts = 2.0                          # the bound is half of it
        plant._answer_event.clear()
        plant._pending_gyro = b"gyro"
        now = time.monotonic()
        plant._t_pub_wall = now
        plant._publish_gyro_after_answer(now - 0.5 * plant.Ts + 0.001)
        assert 0.001 - 1e-6 <= plant.pub_gyro.times[0] - now < 0.25
        plant._answer_event.set()               # the command is in
        plant._pending_gyro = b"gyro"
        now = time.monotonic()
        plant._t_pub_wall = now
        plant._publish_gyro_after_answer(now)
        assert plant.pub_gyro.times[1] - now < 0.25
    finally:
        plant.destroy_node()
