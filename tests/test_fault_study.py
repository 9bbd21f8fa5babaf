"""The fault campaign (obm faults, obm_control.apps.faults) as integration tests: every fault injected into a
running lockstep graph (two in the multi-process layout, one killing the recorder, obm rig, itself), each row
asserting the safe behaviour and the message counts (see the row's ``ok`` conditions).

The judgement does not rest on the script's own claims: every row's bag is read here by the project's
reader (``BagReader``) and by ``rosbags`` (an implementation we did not write; an unfinalised file is
given an empty footer first, as in tests/test_msgs_bag_rosbags.py), which must agree message for
message (``bag_readable``); the injected faults are counted from the recorded data where the data
shows them (gyro gaps and NaN readings, saturated torques) and otherwise from the plant's and the
estimator's counters recorded in the bag; the controller-kill row's torque is checked on every
recorded sample."""
from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]

FAULTS = ("none (clean run)", "commands dropped", "commands duplicated", "commands delayed", "torque spike",
          "gyro dropout", "gyro NaN", "encoder stuck", "controller SIGKILL", "estimator SIGKILL", "recorder",
          "disk full", "host clock jump")
TS_NS = 10_000_000          # the default scenario's sampling period
MAGIC = b"\x89MCAP0\r\n"
DURATION = 6.0          # s, every row's run (the controller-kill row's: KILL_RUN_EXTRA longer)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    from obm_control.apps import faults as fault_study
    did = reserve("test_fault_study")
    os.environ["ROS_DOMAIN_ID"] = str(did)
    return list(fault_study.rows(tmp_path_factory.mktemp("faults"), did, duration=DURATION))


def _recover(src: Path, dst: Path) -> Path:
    """The complete MCAP records of an unfinalised file, closed with an empty footer (readers scan)."""
    data = src.read_bytes()
    pos = 8
    while pos + 9 <= len(data):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
    dst.write_bytes(data[:pos] + struct.pack("<BQQQI", 0x02, 20, 0, 0, 0) + MAGIC)
    return dst


def _read_bag(path: Path, tmp: Path) -> dict:
    """Both readers over one bag: ``readable`` (each opens it and decodes every message, and they
    yield the same (topic, log time, bytes)), the reason if not, and rosbags' decoded messages per
    topic as (sample index, message)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from obm_msgs_py.bag import BagReader
    out = {"readable": False, "reason": None, "topics": {}}
    try:
        with BagReader(path) as r:
            finalized = r.finalized
            ours = sorted((m.topic, m.log_time_ns, bytes(m.data))
                          for m in r.messages(decode=True, log_time_order=False) if m.message is not None)
        store = get_typestore(Stores.ROS2_JAZZY)
        src = path if finalized else _recover(path, tmp / f"{path.stem}.recovered.mcap")
        with Reader(src) as rd:
            raw = list(rd.messages() if finalized else rd.storage.messages_scan(rd.connections))
            theirs = sorted((c.topic, ns, bytes(data)) for c, ns, data in raw)
            for c, ns, data in raw:
                msg = store.deserialize_cdr(data, c.msgtype)
                out["topics"].setdefault(c.topic, []).append((round(ns / TS_NS), msg))
    except Exception as exc:  # noqa: BLE001 - an unreadable bag is the finding, with its reason
        out["reason"] = f"{type(exc).__name__}: {exc}"
        return out
    if not ours or ours != theirs:
        out["reason"] = f"the readers disagree: {len(ours)} messages (BagReader), {len(theirs)} (rosbags)"
        return out
    for msgs in out["topics"].values():
        msgs.sort(key=lambda km: km[0])
    out["readable"] = True
    return out


@pytest.fixture(scope="module")
def bags(study, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("recovered")
    return {r["fault"]: _read_bag(Path(r["bag"]), tmp) for r in study}


def _row(study, fault):
    return next(r for r in study if r["fault"].startswith(fault))


def _last_status(bag, name) -> dict:
    """Key/values of component ``name``'s last status on /diagnostics, as rosbags decodes it."""
    statuses = [s for _, m in bag["topics"].get("/diagnostics", []) for s in m.status if s.name == name]
    return {kv.key: kv.value for kv in statuses[-1].values} if statuses else {}


def _in_window(bag, topic, t0, t1):
    return [(k, m) for k, m in bag["topics"].get(topic, []) if t0 <= k * TS_NS * 1e-9 < t1 - 1e-9]


def _injected(fault, bag) -> int | None:
    """The fault as the bag shows it: from the recorded data where it is visible there, else from
    the counters the faulty node recorded on /diagnostics; None for rows without an injected count."""
    plant = _last_status(bag, "plant_node")
    if fault.startswith("gyro dropout"):      # the samples missing from /obm/gyro
        have = {k for k, _ in bag["topics"]["/obm/gyro"]}
        missing = [k for k in range(int(round(DURATION / 0.01)) + 1) if k not in have]
        assert missing == list(range(100, 150)), missing
        return len(missing)
    if fault.startswith("gyro NaN"):          # the NaN rates recorded, all in the window [1.0, 1.5) s
        nan = [k for k, m in bag["topics"]["/obm/gyro"] if math.isnan(m.angular_velocity.z)]
        assert nan == list(range(100, 150)), nan
        assert int(_last_status(bag, "estimator_node")["skipped_samples"]) == len(nan)
        return len(nan)
    if fault.startswith("torque spike"):      # samples of the spike window [1.0, 1.05) s applied at the limits
        from obm_plant.params import load_rig_params
        tau_max = np.asarray(load_rig_params().tau_max)
        window = _in_window(bag, "/obm/ground_truth", 1.0, 1.05)
        at_limit = [k for k, m in window if np.array_equal(np.asarray(m.effort[:2]), tau_max)]
        assert at_limit == list(range(100, 105)), at_limit
        assert int(plant["torque_spikes"]) == len(at_limit)
        return len(at_limit)
    if fault.startswith("encoder stuck"):     # every reading in the window is the one at its start
        window = _in_window(bag, "/obm/joint_states", 1.0, 1.5)
        assert len(window) == 50 and all(np.array_equal(m.position, window[0][1].position) for _, m in window)
        return int(plant["encoder_stuck_samples"])
    counter = {"commands dropped": "commands_dropped", "commands duplicated": "commands_duplicated",
               "commands delayed": "commands_delayed"}
    for name, key in counter.items():
        if fault.startswith(name):
            return int(plant[key])
    return None


SAMPLE_TOPICS = ("/obm/joint_states", "/obm/gyro", "/obm/ground_truth", "/obm/joint_command", "/obm/reference",
                 "/obm/controller_state", "/obm/base_estimate", "/clock")


def _foreign_traffic(bag, path) -> dict:
    """What another graph on the same ROS domain leaves in a bag: a second message for a sample on a
    sample topic, or commands without the run's tag (obm_msgs_py.command_auth). Empty if none."""
    from obm_control.baglog import read_run
    out = {}
    for topic in SAMPLE_TOPICS:
        ks = [k for k, _ in bag["topics"].get(topic, [])]
        if len(ks) != len(set(ks)):
            out[topic] = f"{len(ks) - len(set(ks))} samples recorded twice"
    foreign = read_run(path)["commands_foreign_recorded"]
    if foreign:
        out["/obm/joint_command"] = f"{foreign} commands without the run's tag"
    return out


@pytest.mark.parametrize("fault", FAULTS)
def test_fault_row(study, bags, fault):
    row = _row(study, fault)
    bag = bags[row["fault"]]
    assert bag["readable"], (row["bag"], bag["reason"])
    assert row["bag_readable"] == bag["readable"]
    assert _foreign_traffic(bag, Path(row["bag"])) == {}, "another graph shared the run's ROS domain"
    assert row["ok"], row["observed"]


def test_every_fault_ran(study, bags):
    assert len(study) == len(FAULTS)
    for row in study:
        counted = _injected(row["fault"], bags[row["fault"]])
        if counted is not None:                # every injected fault is in the bag, and counted
            assert counted > 0 and counted == row["injected"], (row["fault"], counted, row.get("injected"))
    disk = _row(study, "disk full")
    assert disk["injected"] > 0                # received by the recorder but not in the file


def test_controller_kill_zero_torque_from_the_trip_to_the_restart(study, bags):
    """From the bag alone: the torque held at the kill (non-zero: the base is rolling) stays for the
    missed periods before the watchdog, is zero on every sample from the watchdog's trip to the
    restarted controller's first command, and the bag holds every command the plant received but
    perhaps the dying controller's last one (SIGKILL can fall between its sends to the plant and to
    the recorder; then the bag's torques show it applied)."""
    from obm_control.apps.faults import KILL_RUN_EXTRA, WATCHDOG
    n = int(round((DURATION + KILL_RUN_EXTRA) / 0.01)) + 1     # samples of the controller-kill run
    row = _row(study, "controller SIGKILL")
    bag = bags[row["fault"]]
    tau = {k: np.asarray(m.effort[:2]) for k, m in bag["topics"]["/obm/ground_truth"]}
    assert sorted(tau) == list(range(n))
    answered = {k for k, _ in bag["topics"]["/obm/joint_command"]}
    recorded = next(k for k in sorted(answered) if all(j not in answered for j in range(k + 1, k + 1 + WATCHDOG)))
    trip = next(k for k in range(recorded - 1, n) if not np.any(tau[k]))      # the watchdog: zero torque
    last = trip - WATCHDOG              # the plant's last command: recorded ± 1 (SIGKILL between two sends)
    assert abs(recorded - last) <= 1, (recorded, last)
    restart = min(k for k in answered if k > trip)
    assert [recorded, last, trip, restart] == row["kill"]
    held = tau[last]
    assert np.any(held != 0.0), "the torque at the kill is zero: the check below would prove nothing"
    for k in range(last + 1, trip):
        np.testing.assert_array_equal(tau[k], held, err_msg=f"sample {k}: a missed period holds the torque")
    for k in range(trip, restart):
        np.testing.assert_array_equal(tau[k], 0.0, err_msg=f"sample {k}: the watchdog holds zero torque")
    assert restart < n - 1 and any(np.any(tau[k] != 0.0) for k in range(restart, n))
    plant = _last_status(bag, "plant_node")
    assert plant["finished"] == "true" and int(plant["commands_foreign"]) == 0
    taken = sum(int(plant[k]) for k in ("commands_accepted", "commands_rejected_nonfinite",
                                         "commands_rejected_length", "stale_commands"))
    assert len(answered) == taken + recorded - last, (len(answered), recorded, last, plant)
