"""The `obm` graph and bag verbs against running graphs (real rclpy + Fast DDS, own domain per graph),
and the nodes' logging and clean stop when run by hand as separate processes."""
from __future__ import annotations

import csv
import dataclasses
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]
NODES = ("plant_node", "controller_node", "estimator_node")
STARTUP = 120.0        # s: node start-up (imports, compiled kernels) on a loaded 2-core machine


def new_domain() -> int:
    return reserve("test_cli_graph")


class Proc:
    """A child process whose stdout/stderr lines are collected by threads (no pipe can fill up)."""

    def __init__(self, args, domain, **kw):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self.p = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
        self.out: list[str] = []
        self.err: list[str] = []
        self.cond = threading.Condition()
        self.threads = [threading.Thread(target=self._read, args=(s, d), daemon=True)
                        for s, d in ((self.p.stdout, self.out), (self.p.stderr, self.err))]
        for t in self.threads:
            t.start()

    def _read(self, stream, dest):
        for line in stream:
            with self.cond:
                dest.append(line)
                self.cond.notify_all()

    def wait_line(self, pattern: str, timeout: float, stream: str = "err") -> str:
        """The first line matching ``pattern`` (regex); fails the test after ``timeout``."""
        dest = self.err if stream == "err" else self.out
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                for line in dest:
                    if rx.search(line):
                        return line
                left = deadline - time.monotonic()
                if left <= 0 or (self.p.poll() is not None and not any(t.is_alive() for t in self.threads)):
                    pytest.fail(f"no line matching {pattern!r}; stderr:\n{''.join(self.err)[-3000:]}")
                self.cond.wait(min(left, 0.5))

    def stop(self, sig=signal.SIGINT, timeout: float = 60.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            code = self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            code = self.p.wait()
        for t in self.threads:
            t.join(timeout=10)
        return code

    @property
    def stderr(self) -> str:
        return "".join(self.err)

    @property
    def stdout(self) -> str:
        return "".join(self.out)


def obm(domain, *args, timeout=120.0):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", "obm_control.cli", *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def start_nodes_by_hand(domain, duration=600.0) -> dict[str, Proc]:
    """The three nodes as separate processes, realtime, as a user starts them in three terminals."""
    py = [sys.executable, "-m"]
    procs = {
        "controller_node": Proc(py + ["obm_control.controller_node", "--ros-args", "-p", "lockstep:=false"], domain),
        "estimator_node": Proc(py + ["obm_estimation.estimator_node"], domain),
        "plant_node": Proc(py + ["obm_plant.plant_node", "--ros-args", "-p", "mode:=realtime",
                                 "-p", f"duration:={duration}", "-p", "start_timeout:=600.0"], domain),
    }
    try:
        procs["plant_node"].wait_line(r"\[plant_node\]: started \(realtime\)", STARTUP)
        procs["estimator_node"].wait_line(r"\[estimator_node\]: gyro at", STARTUP)
    except BaseException:
        for p in procs.values():
            p.stop(signal.SIGKILL)
        raise
    return procs


@pytest.fixture(scope="module")
def hand_graph():
    domain = new_domain()
    procs = start_nodes_by_hand(domain)
    yield domain, procs
    for p in procs.values():
        p.stop(signal.SIGKILL)


# ---------------------------------------------------------------------------------------------- looking
def test_node_list_names_the_three_nodes(hand_graph):
    domain, _ = hand_graph
    p = obm(domain, "node", "list", "--timeout", "30", "--spin-time", "4")
    assert p.returncode == 0, p.stderr
    assert set(p.stdout.split()) == {"/" + n for n in NODES}      # and not the CLI's own hidden node


def test_topic_list_shows_the_graph_topics_with_types(hand_graph):
    from obm_msgs_py import topics
    domain, _ = hand_graph
    p = obm(domain, "topic", "list", "-t", "--timeout", "30", "--spin-time", "4")
    assert p.returncode == 0, p.stderr
    listed = dict(re.match(r"(\S+) \[(.+)\]$", line).groups() for line in p.stdout.splitlines())
    for name, spec in topics.TOPICS.items():
        if name != topics.CLOCK:                                # realtime: no /clock
            assert listed.get(name) == spec.type, name


def test_topic_echo_once_prints_a_joint_state_as_yaml(hand_graph):
    domain, _ = hand_graph
    p = obm(domain, "topic", "echo", "/obm/joint_states", "--once", "--timeout", "30")
    assert p.returncode == 0, p.stderr
    docs = [d for d in yaml.safe_load_all(p.stdout) if d is not None]
    assert len(docs) == 1
    msg = docs[0]
    assert list(msg) == ["header", "name", "position", "velocity", "effort"]
    assert msg["name"] == ["qb", "q1", "q2"] and len(msg["position"]) == 3
    assert all(isinstance(x, float) for x in msg["position"])
    assert msg["header"]["stamp"]["sec"] >= 0 and 0 <= msg["header"]["stamp"]["nanosec"] < 10**9
    f = obm(domain, "topic", "echo", "/obm/joint_states", "--once", "--field", "name", "--timeout", "30")
    assert f.returncode == 0 and yaml.safe_load(f.stdout.split("---")[0]) == ["qb", "q1", "q2"], f.stderr


def test_topic_hz_of_joint_states_is_100_hz_in_realtime(hand_graph):
    """100 ± 2 Hz while the plant keeps its 100 Hz; the plant's own stamps are the reference, so a
    plant starved by a loaded machine (ticks late, fewer samples) is not blamed on the tool."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from obm_msgs_py.qos import subscription_qos
    domain, _ = hand_graph
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    stamps = []
    try:
        node = rclpy.create_node("_hz_reference", context=ctx)
        node.create_subscription(JointState, "/obm/joint_states",
                                 lambda m: stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec),
                                 subscription_qos("/obm/joint_states"))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        stop = threading.Event()
        th = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)])
        th.start()
        try:
            # handshake: the reference hears the plant before the tool starts (else it misses the
            # first of the samples the tool counts: 578 of 798 in a fresh-clone CI run)
            deadline = time.monotonic() + STARTUP
            while len(stamps) < 10 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert len(stamps) >= 10, "the reference subscription never received /obm/joint_states"
            p = obm(domain, "topic", "hz", "/obm/joint_states", "--duration", "8", "--timeout", "30")
        finally:
            stop.set()
            th.join()
            ex.shutdown()
    finally:
        ctx.try_shutdown()
    assert p.returncode == 0, p.stderr
    reports = re.findall(r"average rate: ([\d.]+)\n\tmin: ([\d.]+)s max: ([\d.]+)s std dev: ([\d.]+)s window: (\d+)",
                         p.stdout)
    assert reports, p.stdout
    rate, lo, hi, std, window = map(float, reports[-1])
    assert lo <= 1.0 / rate <= hi and window > 400
    # the plant's rate over the same stretch of samples (the last `window` of those both saw)
    st = np.array(stamps)
    assert len(st) >= window
    ref = (window - 1) / (st[-1] - st[-int(window)]) if st[-1] > st[-int(window)] else 0.0
    # the two windows end at slightly different samples; where the plant's rate drifts (a loaded host
    # skips sample instants) that shifts the figures by a few per cent
    tol = {"abs": 2.0} if abs(ref - 100.0) < 0.5 else {"rel": 0.08}
    assert rate == pytest.approx(ref, **tol)
    if abs(ref - 100.0) < 0.5:                     # the plant kept time: the ros2-style figure is 100 Hz
        assert rate == pytest.approx(100.0, abs=2.0)


def test_param_list_and_get(hand_graph):
    domain, _ = hand_graph
    p = obm(domain, "param", "list", "controller_node", "--param-type", "--timeout", "30")
    assert p.returncode == 0, p.stderr
    assert "  controller.type (type: string)" in p.stdout and "  diagnostics_period (type: double)" in p.stdout
    g = obm(domain, "param", "get", "plant_node", "mode", "--timeout", "30")
    assert g.returncode == 0 and g.stdout.strip() == "String value is: realtime", g.stderr
    g = obm(domain, "param", "get", "plant_node", "watchdog_periods", "--timeout", "30")
    assert g.returncode == 0 and g.stdout.strip() == "Integer value is: 5", g.stderr
    bad = obm(domain, "param", "get", "no_such_node", "x", "--timeout", "2")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "no_such_node" in bad.stderr


def test_param_get_shows_the_running_law_before_any_swap(hand_graph):
    """The hand-started controller runs the default scenario's PID; its swap parameters say so from
    the start, before any `param set`."""
    domain, _ = hand_graph
    for name, value in (("controller.type", "String value is: pid"), ("controller.design", "String value is: "),
                        ("controller.boundary_layer", "Double value is: 0.0"),
                        ("base_source", "String value is: encoder")):
        g = obm(domain, "param", "get", "controller_node", name, "--timeout", "30")
        assert g.returncode == 0 and g.stdout == value + "\n", (name, g.stdout, g.stderr)


# ---------------------------------------------------------------------------------------------- stopping
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_nodes_stop_cleanly_on_signal_with_final_log_and_diagnostics(sig):
    domain = new_domain()
    procs = start_nodes_by_hand(domain)
    echo = None
    try:
        # the plant's final diagnostics: listen on /diagnostics before stopping it
        echo = Proc([sys.executable, "-m", "obm_control.cli", "topic", "echo", "/diagnostics", "--timeout", "60"],
                    domain)
        echo.wait_line(r"^  name: plant_node$", 60, stream="out")         # matched with the plant
        codes = {name: procs[name].stop(sig) for name in NODES}
        echo.wait_line(r"^  message: finished$", 30, stream="out")      # the plant's last status
    finally:
        for p in procs.values():
            p.stop(signal.SIGKILL)
        if echo is not None:
            echo.stop(signal.SIGINT)
    for name in NODES:
        err = procs[name].stderr
        assert codes[name] == 0, (name, err)
        assert "Traceback" not in err and "Exception" not in err, (name, err)
        last = err.strip().splitlines()[-1]
        assert f"[{name}]: stopped by {sig.name}: " in last and " samples" in last, (name, last)
        assert re.search(rf"\[INFO\] \[[\d.]+\] \[{name}\]: ", err.splitlines()[0]), err   # start-up line
    statuses = [s for d in yaml.safe_load_all(echo.stdout) if d for s in d["status"]]
    plant = [{v["key"]: v["value"] for v in s["values"]} for s in statuses if s["name"] == "plant_node"]
    assert plant and plant[-1]["finished"] == "true" and plant[-1]["error"] == "", plant[-1:]
    assert echo.p.returncode == 0 and "Traceback" not in echo.stderr


def test_log_level_is_honoured():
    domain = new_domain()
    p = Proc([sys.executable, "-m", "obm_estimation.estimator_node", "--ros-args", "-r", "__node:=est_warn",
              "--log-level", "warn"], domain)
    try:
        # handshake: the node is up (its parameter service answers); it has logged nothing at INFO
        g = obm(domain, "param", "get", "est_warn", "diagnostics_period", "--timeout", str(STARTUP))
        assert g.returncode == 0 and g.stdout.strip() == "Double value is: 1.0", g.stderr
    finally:
        code = p.stop(signal.SIGTERM)
    assert code == 0 and p.stderr == "", p.stderr


# ---------------------------------------------------------------------------------------------- rig + bags
def rosbags_read(path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        msgs: dict[str, list] = {}
        for conn, t, raw in r.messages():
            msgs.setdefault(conn.topic, []).append((t, r.deserialize(raw, conn.msgtype)))
        return r.message_count, counts, msgs


def leaves(msg, prefix=""):
    """Leaf paths of a rosbags message (written independently of obm's flattener)."""
    if dataclasses.is_dataclass(msg):
        out = {}
        # ROS field names are lower case; rosbags also lists __msgtype__ and the CONSTANTS as fields
        for f in (f for f in dataclasses.fields(msg) if not f.name.startswith("__") and not f.name.isupper()):
            out.update(leaves(getattr(msg, f.name), f"{prefix}.{f.name}" if prefix else f.name))
        return out
    if isinstance(msg, (list, tuple, np.ndarray)):
        out = {}
        for i, v in enumerate(msg):
            out.update(leaves(v, f"{prefix}[{i}]"))
        return out
    return {prefix: msg.item() if isinstance(msg, np.generic) else msg}


def same(cell, value) -> bool:
    if isinstance(value, float):
        x = float(cell)
        return (math.isnan(x) and math.isnan(value)) or x == value
    if isinstance(value, bool):
        return cell in (value, "true" if value else "false")
    if isinstance(value, int):
        return int(cell) == value
    return cell == value


def test_param_set_switches_the_law_and_bag_verbs_agree_with_rosbags(tmp_path):
    domain = new_domain()
    bag = tmp_path / "rig.mcap"
    rig = Proc([sys.executable, "-m", "obm_control.cli", "rig", "--mode", "realtime", "--duration", "60",
                "--controller", "K11", "--bag", str(bag)], domain)
    try:
        rig.wait_line(r"\[plant_node\]: started", STARTUP)
        s = obm(domain, "param", "set", "controller_node", "controller.design", "K22", "--timeout", "30")
        assert s.returncode == 0 and s.stdout.strip() == "Set parameter successful", s.stdout + s.stderr
        rig.wait_line(r"\[controller_node\]: switched to K22", 60)
        r = obm(domain, "param", "set", "controller_node", "controller.type", "lqg", "--timeout", "30")
        assert r.returncode == 1 and "lqg" in r.stderr and len(r.stderr.strip().splitlines()) == 1
        # handshake: the controller's diagnostics (which the bag records) report the switch
        d = obm(domain, "topic", "echo", "/diagnostics", "--once", "--timeout", "30", "--field", "status.0",
                "--filter", "m.status[0].name == 'controller_node' and "
                            "{v.key: v.value for v in m.status[0].values}['switches'] == '1'")
        assert d.returncode == 0, d.stderr
        assert {v["key"]: v["value"] for v in yaml.safe_load(d.stdout.split("---")[0])["values"]}["controller"] == "K22"
    finally:
        code = rig.stop(signal.SIGINT)
    assert code == 0 and "Traceback" not in rig.stderr, rig.stderr
    a = obm(domain, "bag", "analyze", str(bag), "--json")
    assert a.returncode == 0, a.stderr
    m = yaml.safe_load(a.stdout)
    assert m["controller"] == "K22" and m["controller_switches"] == 1 and m["finalized"] is True

    # bag info: counts equal the project's reader and rosbags
    from obm_msgs_py.bag import BagReader
    info = obm(domain, "bag", "info", str(bag))
    assert info.returncode == 0, info.stderr
    shown = {t: int(c) for t, c in re.findall(r"Topic: (\S+) \| Type: \S+ \| Count: (\d+) \| Serialization Format: cdr",
                                              info.stdout)}
    total = int(re.search(r"^Messages:\s+(\d+)$", info.stdout, re.M).group(1))
    with BagReader(bag) as reader:
        ours = reader.message_counts
    n_rb, rb_counts, rb_msgs = rosbags_read(bag)
    assert shown == ours == rb_counts and total == n_rb == sum(ours.values())
    assert re.search(r"^Storage id:\s+mcap$", info.stdout, re.M)
    assert re.search(r"^Scenario:\s+attitude_global_double \(.*controller K11", info.stdout, re.M)
    assert re.search(r"^Designs:\s+.*K22\.json", info.stdout, re.M)
    t0, t1 = min(t for v in rb_msgs.values() for t, _ in v), max(t for v in rb_msgs.values() for t, _ in v)
    dur = re.search(r"^Duration:\s+(\d+)\.(\d{9})s$", info.stdout, re.M)
    assert int(dur.group(1)) * 10**9 + int(dur.group(2)) == t1 - t0

    # bag export: every topic's values round-trip (checked against rosbags' decoding)
    import pyarrow.parquet as pq
    for fmt in ("csv", "parquet"):
        out = tmp_path / fmt
        c = obm(domain, "bag", "export", str(bag), "--to", fmt, str(out))
        assert c.returncode == 0, c.stderr
        for topic, recs in rb_msgs.items():
            path = out / f"{topic.strip('/').replace('/', '_')}.{fmt}"
            if fmt == "csv":
                with open(path, newline="") as fh:
                    rows = list(csv.DictReader(fh))
            else:
                rows = pq.read_table(path).to_pylist()
            assert len(rows) == len(recs), topic
            for row, (t, msg) in zip(rows, recs):
                assert same(row["log_time_ns"], t)
                expect = leaves(msg)
                assert set(expect) <= set(row), (topic, set(expect) - set(row))
                for k, v in expect.items():
                    assert same(row[k], v), (topic, k, row[k], v)
                for k in set(row) - set(expect) - {"log_time_ns"}:
                    assert row[k] in ("", None), (topic, k)       # a column of other messages only


def test_multi_process_rig_stops_cleanly_on_sigterm(tmp_path):
    domain = new_domain()
    bag = tmp_path / "mp.mcap"
    rig = Proc([sys.executable, "-m", "obm_control.cli", "rig", "--layout", "multi-process", "--mode", "realtime",
                "--duration", "60", "--bag", str(bag)], domain)
    try:
        rig.wait_line(r"\[plant_node\]: started", STARTUP)
        n = obm(domain, "node", "list", "--timeout", "30", "--spin-time", "4")
        assert n.returncode == 0 and set(n.stdout.split()) >= {"/" + x for x in NODES}, n.stdout + n.stderr
    finally:
        code = rig.stop(signal.SIGTERM)
    assert code == 0 and "Traceback" not in rig.stderr, rig.stderr
    for name in NODES:
        assert re.search(rf"\[{name}\]: (stopped by SIGINT|finished): \d+ samples", rig.stderr), (name, rig.stderr)
    info = obm(domain, "bag", "info", str(bag))
    assert info.returncode == 0 and re.search(r"^Finalized:\s+yes$", info.stdout, re.M), info.stdout + info.stderr
