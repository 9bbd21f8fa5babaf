"""The plant node's command callback in the window between 'start' and its first sample."""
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
