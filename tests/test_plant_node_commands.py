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
