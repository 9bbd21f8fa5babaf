"""Command arbitration (issue 14): an intruder in the rig's domain answers every sample first.

The intruder (obm intruder) runs as its own process in the test's ROS domain; it copies each
sample's stamp, so only the plant's binding to its controller (obm_msgs_py.command_auth) keeps its
commands out. Without the binding the same attack takes the rig over (the test can fail).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def domain_id(monkeypatch):
    did = reserve("test_rig_intruder")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return did


class Intruder:
    def __init__(self, domain_id: int, mode: str = "answer", subscribers: int = 2):
        self.p = subprocess.Popen([sys.executable, str(ROOT / "scripts/intruder.py"), "--mode", mode,
                                   "--domain-id", str(domain_id), "--subscribers", str(subscribers)],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
        assert self.p.stdout.readline().strip() == "ready"      # its node exists before the graph starts

    def stop(self) -> dict:
        self.p.send_signal(signal.SIGTERM)
        out, err = self.p.communicate(timeout=20)
        assert self.p.returncode == 0, err
        return json.loads(out.strip().splitlines()[-1])


def _run(tmp_path, name, domain_id, intruder=True, **kw):
    """A 6 s run (past the onset: the arm moves); with ``intruder`` the plant starts only once the
    intruder is matched both ways."""
    from obm_control.graph import run_graph
    if intruder:
        kw.update(require_subscribers={"/obm/joint_states": 3}, require_publishers={"/obm/joint_command": 2})
    return run_graph(duration=6.0, bag=str(tmp_path / f"{name}.mcap"), domain_id=domain_id, command_timeout=5.0, **kw)


def test_lockstep_intruder_is_rejected_and_changes_nothing(tmp_path, domain_id):
    clean = _run(tmp_path, "clean", domain_id, intruder=False)
    intruder = Intruder(domain_id)
    try:
        m = _run(tmp_path, "attacked", domain_id)
    finally:
        sent = intruder.stop()
    # it took part: the intruder answers each sample it has taken when the run ends and it is stopped, and
    # a fast lockstep graph outruns it (seen: 321 of 601 on an idle fresh clone); the rejection of every
    # one it sent is what the lines below assert exactly
    assert sent["sent"] > 150
    assert m["rmse"] == clean["rmse"]                       # exactly: not one foreign torque was applied
    assert m["peak_torque"] == clean["peak_torque"]
    assert m["commands_foreign_recorded"] == sent["sent"]   # the bag shows every intruder message as foreign
    # the plant counted them up to its final report; answers to the last samples can still be in flight
    # then, as many as the load delays (seen: 598 and 586 of 601 on loaded machines), so no lower bound
    # but that it counted them at all; the bag above holds every one
    assert 0 < m["commands_foreign"] <= sent["sent"]
    assert m["message_counts"]["/obm/joint_command"] == 601 + sent["sent"]
    assert m["missed_periods"] == 0 and m["unparsed_messages"] == {}


def test_without_binding_the_same_attack_takes_the_rig_over(tmp_path, domain_id):
    """Without the binding the plant applies the first command with the sample's stamp, from anyone.
    Which of two comes first is a race. With the controller in the plant's process and the intruder in
    its own, a fast graph can win it on nearly every sample (seen once: the controller first on 487 of
    500 samples, the arm untouched). So the attacked run puts every node in its own process
    (lockstep: the same samples as one process), and the intruder, which only copies a stamp, races a
    controller that also computes a law across the same kind of hop. The test above rejects the same
    commands whatever their order (the tag is checked before the stamp)."""
    clean = _run(tmp_path, "clean", domain_id, intruder=False)
    intruder = Intruder(domain_id)
    try:
        m = _run(tmp_path, "open", domain_id, command_binding=False, layout="multi-process")
    finally:
        sent = intruder.stop()
    # it took part: in the multi-process lockstep race the graph can outrun it by some samples (seen:
    # 486 of 601 answered on an idle fresh clone); the take-over itself is what the next two lines assert
    assert sent["sent"] > 300
    assert m["rmse"] > 50 * clean["rmse"]                  # the arm follows the intruder's torques
    assert m["commands_foreign"] == 0                       # and nothing noticed


@pytest.mark.parametrize("mode", ["names", "length", "nan", "huge", "wrong-type"])
def test_malformed_intruder_run_finishes_and_bag_stays_analysable(tmp_path, domain_id, mode):
    bag = tmp_path / f"{mode}.mcap"
    intruder = Intruder(domain_id, mode, subscribers=0 if mode == "wrong-type" else 2)
    from obm_control.graph import run_graph
    from obm_control.apps.rig import format_summary
    # the plant starts once the intruder is matched both ways (a message of another type never matches)
    need = {} if mode == "wrong-type" else dict(require_subscribers={"/obm/joint_states": 3},
                                                 require_publishers={"/obm/joint_command": 2})
    try:
        m = run_graph(duration=2.0, bag=str(bag), mode="realtime", domain_id=domain_id, **need)
    finally:
        sent = intruder.stop()
    print(format_summary(m))                                     # the run's summary survives the foreign messages
    assert sent["sent"] > 100 or mode == "wrong-type", sent
    assert m["samples"] + m["overruns"] == 201 and m["rmse"] < 1.0
    assert m["peak_torque"][0] < 0.2                    # the intruder's limits (0.2625 N m) never applied
    if mode == "wrong-type":                                # another type never matches: nothing arrives
        assert m["commands_foreign"] == 0 and m["message_counts"]["/obm/joint_command"] == m["samples"]
    else:
        assert m["commands_foreign_recorded"] == sent["sent"]
    a = subprocess.run([sys.executable, str(ROOT / "scripts/analyze_bag.py"), str(bag), "--json"],
                       capture_output=True, text=True, env=dict(os.environ), timeout=120)
    assert a.returncode == 0, a.stderr
    assert json.loads(a.stdout)["rmse"] == m["rmse"]


def test_unbound_reader_skips_and_counts_malformed_commands(tmp_path, domain_id):
    """Without the key in the bag (binding off), malformed commands are skipped and counted."""
    intruder = Intruder(domain_id, "names")
    try:
        m = _run(tmp_path, "names", domain_id, command_binding=False)
    finally:
        sent = intruder.stop()
    assert m["unparsed_messages"] == {"/obm/joint_command": sent["sent"]} and sent["sent"] > 500
    # unbound: a malformed answer that comes before the controller's costs its period (rejected, and that
    # sample's period missed); how many come first is a race between two processes, not asserted
    assert m["commands_rejected"] == m["missed_periods"] and m["commands_rejected"] <= sent["sent"]


def test_realtime_intruder_is_rejected(tmp_path, domain_id):
    intruder = Intruder(domain_id)
    try:
        m = _run(tmp_path, "rt", domain_id, mode="realtime")
    finally:
        sent = intruder.stop()
    assert sent["sent"] > 200
    assert m["commands_foreign_recorded"] == sent["sent"]
    # the plant rejected what it received of them as foreign (none applied: commands are bound); the
    # torques or the RMSE of a realtime run cannot show it on a loaded host, where the PID loop itself
    # can saturate both joints after stalls
    assert 0 < m["commands_foreign"] <= sent["sent"]
