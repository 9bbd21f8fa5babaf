"""controller_node in realtime: skipped sample instants are bridged (the commands after a gap equal
those of a run that saw every sample, for readings linear in time), and nothing is published
before the required subscribers are matched. The callbacks are driven directly (thin transport)."""
from __future__ import annotations

import numpy as np


def _enc(t):
    return 0.01 + 0.02 * t, 0.3 - 0.4 * t, -0.2 + 0.25 * t


def _node(node_ctx, subscribers):
    from obm_control.controller_node import ControllerNode
    from obm_msgs_py import wire
    from obm_msgs_py.nodeutil import overrides
    node = ControllerNode(context=node_ctx, parameter_overrides=overrides({"lockstep": False}), command_key="ab" * 32)
    node.count_subscribers = lambda name: subscribers[0]
    taus = {}
    node.pub_cmd.publish = lambda m: taus.__setitem__(round(wire.parse_command(m)[0] / 1e7), wire.parse_command(m)[2])
    return node, taus


def _feed(node, ks, Ts=0.01):
    from obm_msgs_py import convert
    for k in ks:
        node._on_joint(convert.make_joint_states(int(round(k * Ts * 1e9)), *_enc(k * Ts)))


def test_a_gap_is_bridged_and_the_commands_after_it_equal_the_gapless_run(node_ctx):
    full, ref = _node(node_ctx, [3])
    gapped, got = _node(node_ctx, [3])
    try:
        _feed(full, range(80))
        _feed(gapped, [k for k in range(80) if not 40 <= k < 47])
        assert gapped.gap_samples_filled == 7 and gapped.gap_resets == 0 and full.gap_samples_filled == 0
        assert set(got) == set(range(80)) - set(range(40, 47))
        for k in got:
            np.testing.assert_allclose(got[k], ref[k], rtol=1e-9, atol=1e-12)
    finally:
        full.destroy_node()
        gapped.destroy_node()


def test_nothing_is_published_before_the_subscribers_match(node_ctx):
    subscribers = [0]
    node, taus = _node(node_ctx, subscribers)
    try:
        _feed(node, range(10))
        assert taus == {} and node.unmatched_samples == 10
        subscribers[0] = 1                      # the default requirement: the plant on /obm/joint_command
        _feed(node, range(10, 20))
        assert sorted(taus) == list(range(10, 20)) and node.unmatched_samples == 10
    finally:
        node.destroy_node()


def test_lockstep_sample_before_the_pairing_is_answered_once_paired(node_ctx):
    """Lockstep: the plant waits for the command of sample 0, so a sample that arrives before this
    node's writer has paired is kept and answered once paired (not left to the command timeout);
    the command equals a paired node's for the same sample."""
    from obm_control.controller_node import ControllerNode
    from obm_msgs_py import convert, topics, wire
    from obm_msgs_py.nodeutil import overrides
    made = []

    def node(paired):
        n = ControllerNode(context=node_ctx, parameter_overrides=overrides(
            {"lockstep": True, "require_matched": [f"{topics.JOINT_COMMAND}:1"]}), command_key="ab" * 32)
        made.append(n)
        n.count_subscribers = lambda name: 1
        n.pub_cmd.get_subscription_count = lambda: paired[0]
        taus = []
        n.pub_cmd.publish = lambda m: taus.append((wire.parse_command(m)[0] % 10**9, wire.parse_command(m)[2]))
        return n, taus
    try:
        late, got = node([0])
        ref, want = node([1])
        for n in (late, ref):
            n._on_joint(convert.make_joint_states(0, *_enc(0.0)))
        assert got == [] and late.unmatched_samples == 0 and len(want) == 1
        late._answer_deferred()                      # the steady timer's callback, still unpaired
        assert got == []
        late.pub_cmd.get_subscription_count = lambda: 1
        late._answer_deferred()
        assert got == want and late._match_timer.is_canceled()
        late._answer_deferred()                      # nothing deferred any more: nothing published twice
        assert got == want
    finally:
        for n in made:
            n.destroy_node()
