"""``obm live BAG``: a bag replayed on the live channels from a plain Foxglove-protocol client: every
message once at any rate, pause holds, a seek restarts the stream at the asked time, the derived errors
are the bag's (obm_control.metrics). No ROS graph (the bag is a headless run's)."""
from __future__ import annotations

import json
import threading

import pytest
from livekit import FoxgloveClient, wait_until


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    from obm_control.baglog import write_headless_bag
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    sc = load_scenario("attitude_local_single", duration=2.0)
    return write_headless_bag(tmp_path_factory.mktemp("replay") / "h.mcap", sc, simulate(scenario=sc).log)


def test_replay_sends_the_bag_pauses_and_seeks(bag):
    from obm_control.apps import live
    from obm_control.baglog import read_run
    from obm_control.live import channels
    from obm_control.metrics import tracking_error
    from obm_msgs_py.bag import BagReader

    stop, views = threading.Event(), []
    server = threading.Thread(target=live.run, kwargs=dict(bag=bag, port=0, http_port=None, rate=20.0, paused=True,
                                                           stop=stop, on_ready=views.append), daemon=True)
    server.start()
    wait_until(lambda: views, "the replay server")
    client = FoxgloveClient(views[0].ws_url)
    try:
        with BagReader(bag) as r:
            counts = dict(r.message_counts)
        wait_until(lambda: set(counts) | {channels.ERRORS, channels.STATUS} <= set(client.topics())
                   and "/obm/live/playback" in client.services, "the advertisements")
        client.subscribe(sorted(set(counts) | {channels.ERRORS, channels.STATUS}))
        st = client.call("/obm/live/playback", {"command": "pause"})
        assert (st["playing"], st["index"]) == (False, 0)
        assert client.count("/obm/joint_states") == 0                 # paused: nothing sent
        assert client.call("/obm/live/playback", {"command": "rate", "value": -1})["error"].startswith("rate -1")
        client.call("/obm/live/playback", {"command": "play"})
        wait_until(lambda: client.count("/obm/joint_states") >= counts["/obm/joint_states"], "the whole bag")
        st = client.call("/obm/live/playback", {"command": "pause"})
        assert st["index"] == st["count"] == sum(counts.values())
        assert {t: client.count(t) for t in counts} == counts          # every message once
        run = read_run(bag)
        err = tracking_error(run["scenario"].problem, run["true_params"], run["log"])
        sent = [json.loads(p) for _, p in client.messages[channels.ERRORS]]
        assert [(m["e1"], m["e2"]) for m in sent] == [tuple(e) for e in err]
        # seek to 1.5 s and play: the stream restarts there
        n0 = client.count(channels.ERRORS)
        st = client.call("/obm/live/playback", {"command": "seek", "value": 1.5})
        assert st["time"] == pytest.approx(st["start"] + 1.5)
        client.call("/obm/live/playback", {"command": "play"})
        wait_until(lambda: client.count(channels.ERRORS) >= n0 + 51, "the samples after the seek")
        after = [json.loads(p)["t"] for _, p in client.messages[channels.ERRORS][n0:]]
        assert after[0] == pytest.approx(1.5) and len(after) == 51
    finally:
        client.close()
        stop.set()
        server.join(30)
    assert not server.is_alive()


def test_the_shipped_foxglove_layout_plots_fields_the_server_sends():
    """config/foxglove/obm_live_layout.json: every plotted path names an advertised channel and a
    field of its schema (the derived channels' JSON schemas, the raw topics' message fields)."""
    import re
    from pathlib import Path

    from obm_control.live import channels
    from obm_msgs_py import topics
    doc = json.loads((Path(__file__).resolve().parents[1] / "config/foxglove/obm_live_layout.json").read_text())
    paths = [p["value"] for c in doc["configById"].values() for p in c.get("paths", [])]
    paths += [c["xAxisPath"]["value"] for c in doc["configById"].values() if "xAxisPath" in c]
    paths += [c["topicPath"] for c in doc["configById"].values() if "topicPath" in c]
    assert len(paths) >= 10
    for path in paths:
        topic, _, rest = path.partition(".")
        fields = [f for f in re.sub(r"\[\d+\]", "", rest).split(".") if f]
        if topic in channels.DERIVED:
            node = channels.DERIVED[topic]
            for f in fields:
                node = node["properties"][f]
        else:
            assert topic in channels.RAW_TOPICS, path
            cls = topics.TOPICS[topic].msg_class
            for f in fields:
                assert f in cls.get_fields_and_field_types(), path
    # every panel the mosaic names is configured, and every configured panel is placed
    placed = set(re.findall(r'"([A-Za-z]+![a-z]+)"', json.dumps(doc["layout"])))
    assert placed == set(doc["configById"])


def test_arm_points_are_the_rigs_kinematics(nominal):
    """derived.arm_points (floats, per sample) against obm_plant.kinematics.link_positions (NumPy), and the
    base frame is the global one rotated by −qb about O."""
    import numpy as np

    from obm_control.live.derived import arm_points
    from obm_plant.kinematics import link_positions
    rng = np.random.default_rng(3)
    for q1, q2, qb in rng.uniform(-1.5, 1.5, size=(20, 3)):
        a = arm_points(nominal, [q1, q2], qb)
        p0, _, pe, _, pp = link_positions(nominal, np.array([q1, q2]), qb)
        np.testing.assert_allclose([a["global"]["root"], a["global"]["elbow"], a["global"]["payload"]],
                                   [p0, pe, pp], rtol=0, atol=1e-15)
        c, s = np.cos(-qb), np.sin(-qb)
        for key in ("root", "elbow", "payload"):
            x, y = a["global"][key]
            np.testing.assert_allclose(a["base"][key], [c * x - s * y, s * x + c * y], rtol=0, atol=1e-15)
