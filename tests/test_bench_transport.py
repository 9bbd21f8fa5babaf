"""obm_control.bench.transport --quick: the keys its docstring promises, and the remote reader got
every message the remote arms published (its stamp tells them from the writers' history; 500 a topic,
fewer than the writers' keep-last depth, so reliable delivery must bring all). No time is asserted:
the figures are the benchmark's."""
import math
import re

from rosdomain import reserve

from obm_control.bench import transport


def test_the_transport_bench_measures_both_arms_and_loses_nothing(monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(reserve("test_bench_transport")))
    res = transport.bench(quick=True)
    promised = set(re.findall(r"^\* ``(\w+)``", transport.__doc__, re.M))
    assert set(res) == promised
    for arm in ("local", "remote"):
        fig = res[f"transport_publish_{arm}_us"]
        assert 0 < fig["min"] <= fig["median"] <= fig["max"] and math.isfinite(fig["max"])
    assert res["transport_remote_over_local"] > 0
    assert res["transport_remote_received"] == {"received": 2 * 500 * transport.N_TOPICS,
                                                "sent": 2 * 500 * transport.N_TOPICS}
