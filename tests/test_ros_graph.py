"""Integration tests of the ROS 2 rig graph (real rclpy + Fast DDS, own Context and domain per test)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from obm_plant.realtime import CpuLatencyRequest
from openfiles import open_count
from rosdomain import destroy_nodes, reserve

ROOT = Path(__file__).resolve().parents[1]
# s: bounds a wait (a lockstep command, a start-up, a handshake) that only a hung machine exceeds;
# never the quantity a test checks
HANG = 30.0


def wait_until(cond, what, timeout=HANG, poll=0.005, progress=None):
    """Poll ``cond`` until true; AssertionError after ``timeout`` s (a hang, not a slow machine).
    With ``progress`` (a callable, e.g. the plant's sample index) the deadline restarts whenever its
    value changes: only ``timeout`` s without any progress fail."""
    deadline = time.monotonic() + timeout
    mark = progress() if progress is not None else None
    while not cond():
        if progress is not None and progress() != mark:
            mark, deadline = progress(), time.monotonic() + timeout
        assert time.monotonic() < deadline, f"no progress for {timeout} s waiting for {what}"
        time.sleep(poll)


@pytest.fixture
def domain_id(monkeypatch):
    did = reserve("test_ros_graph")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return did


def headless(scenario, **kw):
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    return simulate(scenario=load_scenario(scenario, **kw))


def bag_log(path):
    from obm_control.baglog import read_run
    return read_run(path)


def assert_same_log(a: dict, b: dict, tol=1e-9):
    assert len(a["t"]) == len(b["t"])
    for k in a:
        np.testing.assert_allclose(b[k], a[k], rtol=0, atol=tol, err_msg=k)


def payloads(path, skip=("/diagnostics",)):
    from obm_msgs_py.bag import BagReader
    with BagReader(path) as bag:
        out = {}
        for rec in bag.messages(decode=False):
            if rec.topic not in skip:
                out.setdefault(rec.topic, []).append(rec.data)
    return out


def test_lockstep_single_process_equals_headless_and_is_deterministic(tmp_path, domain_id):
    from obm_control.graph import run_graph
    ref = headless(None, duration=12.0)
    # the command timeout only bounds a hang: a slow sample on a loaded machine is never a missed period
    m1 = run_graph(duration=12.0, bag=str(tmp_path / "a.mcap"), domain_id=domain_id, command_timeout=HANG)
    assert_same_log(ref.log, bag_log(tmp_path / "a.mcap")["log"])
    assert m1["rmse"] == pytest.approx(ref.metrics["rmse"], rel=1e-12)
    assert m1["watchdog_trips"] == 0 and m1["missed_periods"] == 0
    assert m1["message_counts"]["/obm/joint_states"] == 1201
    # a second run: byte-identical payloads on every topic but the wall-clock diagnostics
    run_graph(duration=12.0, bag=str(tmp_path / "b.mcap"), domain_id=domain_id, executor="single",
              command_timeout=HANG)
    pa, pb = payloads(tmp_path / "a.mcap"), payloads(tmp_path / "b.mcap")
    assert pa.keys() == pb.keys() and len(pa) >= 7
    cmd = "/obm/joint_command"          # tagged with each run's own key (command_auth): compare the rest
    ca, cb = _commands(tmp_path / "a.mcap"), _commands(tmp_path / "b.mcap")
    assert [c[:2] for c in ca] == [c[:2] for c in cb] and len(ca) == 1201
    assert all(a[2] != b[2] and a[2].startswith("obm-hmac:") for a, b in zip(ca, cb))
    for topic in pa:
        if topic != cmd:
            assert pa[topic] == pb[topic], topic


def _commands(path):
    from obm_msgs_py.bag import BagReader
    with BagReader(path) as bag:
        return [(m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec, list(m.message.effort),
                 m.message.header.frame_id) for m in bag.messages(["/obm/joint_command"])]


def test_lockstep_multi_process_equals_headless(tmp_path, domain_id):
    from obm_control.graph import run_graph
    ref = headless("position_global_double", duration=6.0)
    m = run_graph(scenario="position_global_double", duration=6.0, layout="multi-process",
                  bag=str(tmp_path / "m.mcap"), domain_id=domain_id, command_timeout=HANG)
    assert_same_log(ref.log, bag_log(tmp_path / "m.mcap")["log"])
    assert m["rmse"] == pytest.approx(ref.metrics["rmse"], rel=1e-12)


def _estimator_loop_equals_headless(tmp_path, domain_id, sc):
    """The lockstep graph of ``sc`` (base source estimator) against its headless run: the whole log,
    and the estimates the controller used."""
    import yaml

    from obm_control.graph import run_graph
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    path = tmp_path / "sc.yaml"
    path.write_text(yaml.safe_dump(sc.to_dict()))
    ref = simulate(scenario=load_scenario(str(path)))
    run_graph(scenario=str(path), bag=str(tmp_path / "e.mcap"), domain_id=domain_id, command_timeout=HANG)
    run = bag_log(tmp_path / "e.mcap")
    assert_same_log(ref.log, run["log"])
    np.testing.assert_allclose(run["base_estimate"][:, 0], ref.log["qb_ctrl"], atol=1e-12)


def test_lockstep_with_estimator_and_hinf_equals_headless(tmp_path, domain_id):
    from obm_plant.scenario import load_scenario
    sc = load_scenario(None, controller="K22", duration=8.0).replace(base_source="estimator")
    _estimator_loop_equals_headless(tmp_path, domain_id, sc)


@pytest.mark.parametrize("block", ["defaults", "ship"])
def test_lockstep_with_the_gravity_aided_estimator_equals_headless(tmp_path, domain_id, block):
    """The estimator that also reads the encoders and the commanded torque: in lockstep it waits for the
    command answering t_{k−1} (another path than the plant's samples), so the graph's estimates and
    the whole loop equal the headless run's; also with the ship model (the B2 hull scenario's block:
    the cubic hull, five bands, the sea's σ_f read from the gyro, here from t = 1 s)."""
    from obm_plant.scenario import load_scenario
    est = {"method": "gravity_aided"} if block == "defaults" else \
        {**load_scenario("ship_B2_position_global_hull").estimator, "sigma_f_track_s": 1.0}
    sc = load_scenario(None, controller="PID", duration=4.0).replace(base_source="estimator", estimator=est)
    _estimator_loop_equals_headless(tmp_path, domain_id, sc)


def test_runtime_swap_pid_to_hinf_and_rejections(tmp_path, domain_id):
    from obm_control.graph import run_graph
    from obm_control.apps.controller_set import set_parameters

    results = {}

    def swap(graph):
        ctx = graph.nodes["controller_node"].context
        plant, ctrl = graph.nodes["plant_node"], graph.nodes["controller_node"]
        try:                                               # t = 11 s, after the step at 10 s
            wait_until(lambda: plant.k >= 1100 or plant.done, "sample 1100", progress=lambda: plant.k)
        except AssertionError as exc:
            results["error"] = str(exc)
            return
        results["k_request"] = plant.k
        results["unknown"] = set_parameters({"controller.type": "lqg"}, context=ctx)
        results["missing"] = set_parameters({"controller.type": "hinf", "controller.design": "/no/such.json"},
                                            context=ctx)
        bad = tmp_path / "corrupt.json"
        bad.write_text("{not json")
        results["corrupt"] = set_parameters({"controller.type": "hinf", "controller.design": str(bad)}, context=ctx)
        results["ok"] = set_parameters({"controller.type": "hinf", "controller.design": "K22"}, context=ctx)
        try:
            wait_until(lambda: ctrl.switches >= 1 or plant.done, "the switch", progress=lambda: plant.k)
        except AssertionError as exc:
            results["error"] = str(exc)
        results["k_switched"] = plant.k

    m = run_graph(duration=20.0, bag=str(tmp_path / "s.mcap"), domain_id=domain_id, during_run=swap,
                  node_params={"plant_node": {"command_timeout": HANG}})
    assert "error" not in results, results
    print("swap requested at sample", results["k_request"], "switched by sample", results["k_switched"])
    assert 1100 <= results["k_request"] <= results["k_switched"] < 2000     # during the run, after the step
    assert results["ok"][0][0] is True
    for key in ("unknown", "missing", "corrupt"):
        ok, reason = results[key][0]
        assert ok is False and reason, key
    assert "lqg" in results["unknown"][0][1]
    assert m["controller_switches"] == 1 and m["controller"] == "K22"
    step = [float(x) for x in m["last_switch_torque_step"].strip("[]").split(",")]
    # bumpless: the torque step at the switch is a small fraction of the limits
    assert step[0] < 0.1 * 0.2625 and step[1] < 0.1 * 0.0269
    # tracking like K22 after the switch: within ±30 % of the [min, max] of K22's own ensemble (16 members,
    # 0.091–0.118° today; a headless PID→K22 switch at samples 1100–1150 gives 0.090–0.121°)
    from obm_control.ensemble import EnsembleSpec, run as run_ensemble
    from obm_plant.scenario import load_scenario
    ens = run_ensemble(scenario=load_scenario(None, controller="K22"), spec=EnsembleSpec(n=16))
    assert 0.7 * ens["rmse_min"] < m["rmse"] < 1.3 * ens["rmse_max"]


class _Responder:
    """A stand-in controller: answers the plant with scripted commands (in-process). A sample the
    script does not answer (None) is counted and ``on_decline`` is called: the test's event that the
    sample's command deadline has passed."""

    def __init__(self, ctx, script, on_decline=None):
        import rclpy.node
        from obm_msgs_py import convert, topics
        from obm_msgs_py.qos import publisher_qos, subscription_qos
        self.node = rclpy.node.Node("fake_controller", context=ctx)
        self.convert = convert
        self.script = script
        self.on_decline = on_decline
        self.received, self.sent, self.declined = [], 0, 0
        self.pub = self.node.create_publisher(topics.TOPICS[topics.JOINT_COMMAND].msg_class, topics.JOINT_COMMAND,
                                              publisher_qos(topics.JOINT_COMMAND))
        self.node.create_subscription(topics.TOPICS[topics.JOINT_STATES].msg_class, topics.JOINT_STATES, self.on,
                                      subscription_qos(topics.JOINT_STATES))

    def on(self, msg):
        from sensor_msgs.msg import JointState
        js = self.convert.parse_joint_states(msg)
        k = round(js.t_ns / 1e7)
        self.received.append(k)
        effort = self.script(k)
        if effort is None:                             # stops answering
            self.declined += 1
            if self.on_decline is not None:
                self.on_decline()
            return
        cmd = JointState()
        cmd.header.stamp = msg.header.stamp
        cmd.name = ["q1", "q2"]
        cmd.effort = list(effort)
        self.pub.publish(cmd)
        self.sent += 1


class _TestClock:
    """``time`` for plant_node: its monotonic clock, moved on by the test. The plant measures its
    lockstep command deadline with it, so a sample times out exactly when the test says it has
    (``expire``) and never because the machine was slow (``command_timeout`` is then HANG)."""

    def __init__(self):
        self.offset = 0.0

    def monotonic(self):
        return time.monotonic() + self.offset

    def expire(self, seconds):
        self.offset += seconds


def _spin_plant(ctx, monkeypatch, script, duration=3.0, **params):
    """Run a plant node against a _Responder, every count decided by the test: the plant starts once
    its samples reach the responder and the responder's commands reach the plant (both matched), an
    answered sample never times out (command_timeout HANG), a declined one times out at once (the
    responder expires its deadline on the plant's clock)."""
    import obm_plant.plant_node as plant_node
    from rclpy.parameter import Parameter

    from obm_msgs_py.nodeutil import make_executor, overrides
    clock = _TestClock()
    monkeypatch.setattr(plant_node, "time", clock)
    plant = plant_node.PlantNode(context=ctx, parameter_overrides=overrides(
        {"duration": duration, "autostart": False, "settle_time": 0.0, "command_timeout": HANG,
         "watchdog_periods": 5, **params}))
    fake = _Responder(ctx, script, on_decline=lambda: clock.expire(2 * plant.cfg["command_timeout"]))
    ex = make_executor("events", ctx)
    ex.add_node(plant)
    ex.add_node(fake.node)

    def spin_while(busy, what, progress=lambda: None):
        deadline, mark = time.monotonic() + HANG, progress()
        while busy():
            if progress() != mark:                     # only HANG s without a new sample fail
                mark, deadline = progress(), time.monotonic() + HANG
            assert time.monotonic() < deadline, f"no progress for {HANG} s waiting for {what}"
            ex.spin_once(timeout_sec=0.05)
    spin_while(lambda: plant.pub_joint.get_subscription_count() < 1 or fake.pub.get_subscription_count() < 1,
               "the responder and the plant to match both ways")
    plant.set_parameters([Parameter("start", value=True)])
    spin_while(lambda: not plant.done, "the end of the run", progress=lambda: plant.k)
    return plant, fake


@pytest.fixture
def ctx(domain_id):
    """A context on the test's domain; the nodes made on it destroyed after the test (a plant node left
    to the garbage collector kept its transient-local writers, and the next test's recorder on this
    domain recorded their samples: tests/rosdomain.destroy_nodes)."""
    import rclpy
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=domain_id)
    yield c
    destroy_nodes(c)
    c.try_shutdown()


def test_bad_commands_rejected_or_saturated(ctx, monkeypatch):
    def script(k):
        return {10: [float("nan"), 0.0], 11: [0.0, float("inf")], 12: [0.0], 13: [5.0, -5.0]}.get(k, [0.0, 0.0])
    plant, fake = _spin_plant(ctx, monkeypatch, script, duration=1.0)
    s = plant.status()
    assert plant.done and not plant.error and plant.k == 100
    assert fake.received == list(range(101)) and fake.sent == 101          # each sample answered once
    assert s["commands_rejected_nonfinite"] == 2 and s["commands_rejected_length"] == 1
    assert s["commands_saturated"] == 1 and s["commands_accepted"] == fake.sent - 3
    assert s["missed_periods"] == 3 and s["stale_commands"] == 0            # a rejected command is a miss
    assert s["watchdog_trips"] == 0
    assert np.all(np.isfinite(plant.plant.x))


def test_watchdog_trips_and_run_continues(ctx, monkeypatch):
    plant, fake = _spin_plant(ctx, monkeypatch, lambda k: [0.01, 0.001] if k < 50 else None, duration=1.0)
    s = plant.status()
    assert plant.done and not plant.error and plant.k == 100  # the run went on to the end
    assert fake.received == list(range(101)) and (fake.sent, fake.declined) == (50, 51)
    # one missed period per unanswered sample (k = 50 ... 100), none for an answered one
    assert s["missed_periods"] == fake.declined and s["commands_accepted"] == fake.sent
    assert s["watchdog_trips"] == 1 and s["stale_commands"] == 0
    np.testing.assert_array_equal(plant.tau, [0.0, 0.0])      # safe state


def _run_rig_proc(tmp_path, domain_id, *args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    return subprocess.Popen([sys.executable, str(ROOT / "scripts/run_rig.py"), *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_interrupted_run_leaves_readable_bag(tmp_path, domain_id, sig):
    from obm_msgs_py.bag import flushed_count
    bag = tmp_path / "int.mcap"
    # the run is longer than any wait here: it ends by the signal only
    p = _run_rig_proc(tmp_path, domain_id, "--bag", str(bag), "--mode", "realtime", "--duration", "600")
    try:                                  # interrupt once samples are on disk (start-up is slow under load)
        wait_until(lambda: p.poll() is not None or flushed_count(bag, "/obm/ground_truth") >= 100,
                   "100 samples in the bag", timeout=10 * HANG, poll=0.1)
    except AssertionError:
        p.kill()
        p.communicate()
        raise
    assert p.poll() is None, "run_rig.py ended before the signal: " + p.communicate()[1]
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    if sig != signal.SIGKILL:
        assert p.returncode == 0, err
    a = subprocess.run([sys.executable, str(ROOT / "scripts/analyze_bag.py"), str(bag), "--json"],
                       capture_output=True, text=True)
    assert a.returncode == 0, a.stderr
    import json
    m = json.loads(a.stdout)
    assert m["samples"] > 50 and np.isfinite(m["rmse"])
    assert m["finalized"] is (sig != signal.SIGKILL)


def test_malformed_parameter_file_and_scenario_fail_clearly(tmp_path, domain_id):
    bad = tmp_path / "params.yaml"
    bad.write_text("plant_node: [1, 2\n")
    p = _run_rig_proc(tmp_path, domain_id, "--params", str(bad))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "not valid YAML" in err and "Traceback" not in err
    bad.write_text("controller_node:\n  ros__parameters:\n    controller.type: lqg\n")
    p = _run_rig_proc(tmp_path, domain_id, "--params", str(bad))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "lqg" in err and "Traceback" not in err
    bad.write_text("plant_node:\n  ros__parameters:\n    watchdog_periods: -3\n")
    p = _run_rig_proc(tmp_path, domain_id, "--params", str(bad))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "watchdog_periods" in err and "Traceback" not in err
    sc = tmp_path / "sc.yaml"
    sc.write_text("problem: attitude_global\noscillation: {model: tsunami}\n")
    p = _run_rig_proc(tmp_path, domain_id, str(sc))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "oscillation.model" in err and "Traceback" not in err


def test_analyze_bag_equals_run_and_replay_reruns_estimator(tmp_path, domain_id, ctx):
    import json

    from obm_control.graph import run_graph
    m = run_graph(duration=3.0, bag=str(tmp_path / "r.mcap"), domain_id=domain_id, command_timeout=HANG)
    a = subprocess.run([sys.executable, str(ROOT / "scripts/analyze_bag.py"), str(tmp_path / "r.mcap"), "--json",
                        "--plot", str(tmp_path / "fig")], capture_output=True, text=True, env=dict(os.environ))
    assert a.returncode == 0, a.stderr
    ma = json.loads(a.stdout)
    ref = headless(None, duration=3.0).metrics        # not the same bag again: the headless runner
    for k in ("rmse", "peak_torque", "saturated_fraction"):
        assert ma[k] == pytest.approx(ref[k], rel=1e-12), k
    assert ma["watchdog_trips"] == m["watchdog_trips"] == 0
    for t in ("/obm/joint_states", "/obm/gyro", "/obm/ground_truth", "/obm/joint_command"):
        assert ma["message_counts"][t] == 301, t      # samples k = 0 … 300
    assert (tmp_path / "fig" / "error_psd.png").is_file() and (tmp_path / "fig" / "base.png").is_file()

    # replay the gyro stream into a fresh estimator node and compare its output with the recorded one
    from obm_estimation.estimator_node import EstimatorNode
    from obm_msgs_py import convert, topics
    from obm_msgs_py.nodeutil import make_executor, overrides
    from obm_msgs_py.qos import subscription_qos
    from obm_msgs_py.bag import play
    est = EstimatorNode(context=ctx, parameter_overrides=overrides({}))
    got = []
    # the loop's own queue depth (1000 > 301): the estimator may answer a burst of queued gyro samples
    # before this callback runs (a depth of 100 lost 112 of 301 estimates on a loaded machine)
    est.create_subscription(topics.TOPICS[topics.BASE_ESTIMATE].msg_class, topics.BASE_ESTIMATE,
                            lambda msg: got.append(convert.parse_base_estimate(msg)),
                            subscription_qos(topics.BASE_ESTIMATE))
    ex = make_executor("events", ctx)
    ex.add_node(est)
    import threading
    stop = threading.Event()
    th = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)])
    th.start()
    try:
        counts = play(bag=tmp_path / "r.mcap", rate=20.0, topics=[topics.GYRO], context=ctx)["published"]
        # every gyro sample is acknowledged: wait for its estimate (the deadline only bounds a hang)
        wait_until(lambda: len(got) >= counts[topics.GYRO], "an estimate per replayed gyro sample",
                   poll=0.01, progress=lambda: len(got))
    finally:
        stop.set()
        th.join()
    assert counts[topics.GYRO] == 301
    recorded = bag_log(tmp_path / "r.mcap")["base_estimate"]
    assert len(got) == 301
    np.testing.assert_array_equal([g.qb for g in got], recorded[:, 0])


def _flushed_status(bag, name):
    """Key/values of the last /diagnostics status of node ``name`` in the bag on disk so far ({} if none)."""
    from obm_msgs_py.bag import BagFileError, BagReader
    last = {}
    try:
        with BagReader(bag) as r:
            for m in r.messages("/diagnostics"):
                for st in m.message.status:
                    if st.name == name:
                        last = {kv.key: kv.value for kv in st.values}
    except (BagFileError, OSError):
        pass
    return last


def test_set_controller_cli_against_a_running_rig(tmp_path, domain_id):
    """obm controller set (scripts/set_controller.py) from another process: accepted swap, rejected unknown law."""
    import json

    from obm_msgs_py.bag import flushed_count
    bag = tmp_path / "cli.mcap"
    # longer than any wait here: the run ends by the SIGINT below, after the handshakes
    p = _run_rig_proc(tmp_path, domain_id, "--bag", str(bag), "--mode", "realtime", "--duration", "600", "--json")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    cli = [sys.executable, str(ROOT / "scripts/set_controller.py")]
    ok = bad = None
    try:
        # the rig is running: its samples are in the bag (start-up is slow under load)
        wait_until(lambda: p.poll() is not None or flushed_count(bag, "/obm/ground_truth") > 0,
                   "the rig's first samples in the bag", timeout=10 * HANG, poll=0.1)
        if p.poll() is None:
            ok = subprocess.run(cli + ["K22", "--timeout", str(HANG)], capture_output=True, text=True, env=env)
            bad = subprocess.run(cli + ["hinf", "--design", "/no/such/design.json", "--timeout", str(HANG)],
                                 capture_output=True, text=True, env=env)
        if ok is not None and ok.returncode == 0:   # the law took over: its diagnostics say so, on disk
            wait_until(lambda: p.poll() is not None or _flushed_status(bag, "controller_node").get("switches") == "1",
                       "the controller's diagnostics after the switch", timeout=2 * HANG, poll=0.1)
    finally:
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=4 * HANG)
    assert ok is not None, "run_rig.py ended before the swap: " + err
    assert ok.returncode == 0 and ok.stdout.startswith("accepted"), ok.stdout + ok.stderr
    assert bad.returncode == 1 and "rejected" in bad.stdout and "does not exist" in bad.stdout
    m = json.loads(out)
    assert m["controller"] == "K22" and m["controller_switches"] == 1


def test_rig_profile_flag_writes_the_lab_scenario_the_nodes_load():
    """``obm rig --rig-profile lab``: the scenario file handed to the nodes (which the test below runs
    in a graph) is the lab rig with every effect of config/rigs/lab.yaml, as the headless override."""
    from obm_control.apps.rig import scenario_with_overrides
    from obm_plant.scenario import load_scenario
    path, tmp = scenario_with_overrides(None, rig_profile="lab")
    try:
        sent = load_scenario(path)
    finally:
        tmp.unlink()
    want = load_scenario(None, rig_profile="lab")
    assert sent.rig_profile == "lab" and sent.to_dict()["rig"] == want.to_dict()["rig"]
    assert load_scenario(None).rig_profile == "ideal"


def test_lockstep_lab_profile_equals_headless(tmp_path, domain_id):
    """The lab rig (issue 20) in the graph: a scenario file with ``rig: {profile: lab}`` runs the lab
    plant in the plant node (build_rig), and lockstep equals the headless lab run."""
    from obm_control.graph import run_graph
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    import yaml
    sc = load_scenario(None, controller="PID", duration=6.0, rig_profile="lab")
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(sc.to_dict()))
    ref = simulate(scenario=load_scenario(str(path)))
    assert ref.metrics["rmse"] != simulate(scenario=load_scenario(None, controller="PID", duration=6.0)).metrics["rmse"]
    m = run_graph(scenario=str(path), bag=str(tmp_path / "lab.mcap"), domain_id=domain_id, command_timeout=HANG)
    assert_same_log(ref.log, bag_log(tmp_path / "lab.mcap")["log"])
    assert m["rmse"] == pytest.approx(ref.metrics["rmse"], rel=1e-12)


def test_lockstep_with_a_base_encoder_of_its_own_equals_headless(tmp_path, domain_id):
    """``sensors.base_encoder_resolution_deg`` reaches the plant node (build_rig) as it reaches headless."""
    from obm_control.apps.rig import scenario_with_overrides
    from obm_control.graph import run_graph
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    spec, tmp = scenario_with_overrides(None, base_resolution_deg=0.05)
    try:
        sc = load_scenario(spec).replace(duration=6.0)
        assert sc.base_encoder_resolution_deg == 0.05
        path = tmp_path / "base.yaml"
        path.write_text(__import__("yaml").safe_dump(sc.to_dict()))
    finally:
        tmp.unlink()
    ref = simulate(scenario=load_scenario(str(path)))
    enc_b = ref.log["enc"][:, 0] / np.radians(0.05)
    assert np.allclose(enc_b, np.round(enc_b), rtol=0, atol=1e-6)
    m = run_graph(scenario=str(path), bag=str(tmp_path / "base.mcap"), domain_id=domain_id, command_timeout=HANG)
    assert_same_log(ref.log, bag_log(tmp_path / "base.mcap")["log"])
    assert m["rmse"] == pytest.approx(ref.metrics["rmse"], rel=1e-12)


def test_lockstep_with_the_base_filter_equals_headless(tmp_path, domain_id):
    """``base_filter: {model: resonator}`` runs in the controller node's ControllerStep as headless (the
    per-sample engine) runs it: the same torques sample for sample, and not those of the raw reading."""
    from obm_control.graph import run_graph
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    sc = load_scenario("attitude_global_single", controller="SMC-RSSI-implicit", torque_limit_scale=5.0)
    sc = sc.replace(duration=6.0, base_filter={"model": "resonator"})
    path = tmp_path / "filtered.yaml"
    path.write_text(__import__("yaml").safe_dump(sc.to_dict()))
    ref = simulate(scenario=load_scenario(str(path)))
    raw = simulate(scenario=sc.replace(base_filter={}))
    assert np.max(np.abs(ref.log["tau"] - raw.log["tau"])) > 1e-3     # the filter is on in the reference
    m = run_graph(scenario=str(path), bag=str(tmp_path / "filtered.mcap"), domain_id=domain_id, command_timeout=HANG)
    assert_same_log(ref.log, bag_log(tmp_path / "filtered.mcap")["log"])
    assert m["rmse"] == pytest.approx(ref.metrics["rmse"], rel=1e-12)


def _dds_participants() -> int:
    """This process's Fast DDS participants, after a collection: its ``dds.ev.<n>`` threads, one per
    participant (beside dds.udp, dds.shm and dds.asyn ones; dds.shm.wdog is one per process)."""
    import gc
    import os
    gc.collect()
    n = 0
    for t in os.listdir("/proc/self/task"):
        try:
            n += open(f"/proc/self/task/{t}/comm").read().startswith("dds.ev.")
        except OSError:                          # a thread that ended while listed
            pass
    return n


def test_realtime_runs_in_process_leave_no_participant_behind(tmp_path, domain_id):
    """The realtime plant's process-wide settings (gc.freeze, the switch interval) are undone when it is
    destroyed. Before, an in-process realtime run's frozen objects included its rclpy context, so its DDS
    participant (8 threads and its discovery traffic) outlived the run, one more per run: a live bench of
    30 runs in one process saw the command latency p99 climb from 0.9 to 7.8 ms over the runs."""
    import gc
    import sys

    from obm_control.graph import run_graph
    switch, frozen, before = sys.getswitchinterval(), gc.get_freeze_count(), _dds_participants()
    requests, held = open_count(CpuLatencyRequest.PATH), []    # the CPU latency request: held while the run lasts
    for i in range(2):
        m = run_graph(mode="realtime", duration=0.5, bag=str(tmp_path / f"r{i}.mcap"), domain_id=domain_id,
                      during_run=lambda graph: held.append(open_count(CpuLatencyRequest.PATH)))
        assert m["message_counts"]["/obm/joint_states"] > 0
        wait_until(lambda: _dds_participants() == before, f"the run's DDS participant to go (run {i}, {before} before)",
                   timeout=30)
        assert open_count(CpuLatencyRequest.PATH) == requests
        if os.access(CpuLatencyRequest.PATH, os.W_OK):
            assert m["cpu_latency"] == "0 us" and held[-1] == requests + 1
        else:
            assert m["cpu_latency"].startswith("refused: ") and held[-1] == requests
    assert sys.getswitchinterval() == switch and gc.get_freeze_count() == frozen
    m = run_graph(mode="realtime", duration=0.3, bag=str(tmp_path / "off.mcap"), domain_id=domain_id,
                  cpu_latency_us=None, during_run=lambda graph: held.append(open_count(CpuLatencyRequest.PATH)))
    assert m["cpu_latency"] == "off" and held[-1] == requests


def test_a_refused_cpu_latency_request_warns_in_realtime_and_the_run_goes_on(tmp_path, domain_id, monkeypatch,
                                                                               capfd):
    """Where /dev/cpu_dma_latency cannot be opened (not root; here a path that does not exist), a
    realtime run says so on stderr, records why and runs; a lockstep run only records it."""
    from obm_control.graph import run_graph
    monkeypatch.setattr(CpuLatencyRequest, "PATH", str(tmp_path / "no-cpu-dma-latency"))
    m = run_graph(mode="realtime", duration=0.3, bag=str(tmp_path / "rt.mcap"), domain_id=domain_id)
    assert m["cpu_latency"].startswith("refused: ") and "no-cpu-dma-latency" in m["cpu_latency"]
    assert m["message_counts"]["/obm/joint_states"] > 0
    assert "CPU latency request of 0 µs refused" in capfd.readouterr().err
    m = run_graph(duration=0.3, bag=str(tmp_path / "lock.mcap"), domain_id=domain_id, command_timeout=HANG)
    assert m["cpu_latency"].startswith("refused: ") and m["message_counts"]["/obm/joint_states"] == 31
    assert "CPU latency request" not in capfd.readouterr().err


def test_the_cpu_latency_flag_takes_microseconds_or_off():
    from obm_control.apps.rig import parser
    assert parser().parse_args([]).cpu_latency == 0
    assert parser().parse_args(["--cpu-latency", "off"]).cpu_latency is None
    assert parser().parse_args(["--cpu-latency", "20"]).cpu_latency == 20
    for bad in ("-1", "fast"):
        with pytest.raises(SystemExit):
            parser().parse_args(["--cpu-latency", bad])


@pytest.mark.parametrize("layout", ["single-process", "multi-process"])
def test_latency_breakdown_adds_up_to_the_plants_measured_latency(tmp_path, domain_id, monkeypatch, layout):
    """The plant's and the controller's per-stage stamps (OBM_STAGE_TRACE), joined by sample index, cut
    the command latency into stages that follow each other (none negative) and whose sum is the
    latency the plant measures itself (another clock read, reported on /diagnostics) within 10 %:
    no stage missing, none attributed to another sample, one clock across the processes."""
    from obm_control.graph import run_graph
    from obm_control.graph.latency import LATENCY_STAGES, load, stage_durations
    monkeypatch.setenv("OBM_STAGE_TRACE", str(tmp_path / "trace"))
    m = run_graph(duration=2.0, bag=str(tmp_path / "b.mcap"), domain_id=domain_id, layout=layout,
                  command_timeout=HANG)
    assert m["missed_periods"] == 0
    d = stage_durations(*load(tmp_path / "trace"))
    assert d["end_to_end"].size == 200          # every sample but the last (no next sample to end its cycle)
    for name, _, _ in LATENCY_STAGES:
        assert np.all(d[name] >= 0), name
    total = sum(d[name] for name, _, _ in LATENCY_STAGES)
    assert np.median(total) == pytest.approx(m["latency_us"]["p50"], rel=0.1)
    assert np.max(total) <= m["latency_us"]["max"] * 1.1
    assert np.all(d["cycle"] >= d["end_to_end"])


def test_realtime_outputs_follow_the_plants_receipt_of_the_command(tmp_path, domain_id, monkeypatch):
    """In realtime the controller publishes a sample's reference and controller state in a task the
    executor runs after the events it already holds, so in one process they come after the plant has
    the command, not between the command and the plant (ControllerNode._publish_outputs); each of
    them still reaches the bag, one per command. Published in the callback, as before, every one of
    them precedes the plant's receipt."""
    from obm_control.graph import run_graph
    from obm_control.graph.latency import load
    from obm_plant.stage_trace import CONTROLLER_STAGES, PLANT_STAGES
    monkeypatch.setenv("OBM_STAGE_TRACE", str(tmp_path / "trace"))
    m = run_graph(mode="realtime", duration=2.0, bag=str(tmp_path / "o.mcap"), domain_id=domain_id)
    counts = m["message_counts"]
    assert counts["/obm/joint_command"] >= 150          # a busy host may skip a few of the 201 samples
    assert counts["/obm/reference"] == counts["/obm/controller_state"] == counts["/obm/joint_command"]
    p, c = load(tmp_path / "trace")
    n = min(len(p), len(c))
    received = p[:n, PLANT_STAGES.index("command_received")]
    outputs = c[:n, CONTROLLER_STAGES.index("outputs_published")]
    command = c[:n, CONTROLLER_STAGES.index("command_published")]
    ok = (received > 0) & (outputs > 0)
    assert ok.sum() >= 150
    assert np.all(outputs[ok] > command[ok])
    assert np.mean(outputs[ok] > received[ok]) >= 0.9


def test_realtime_writing_falls_just_after_each_sample(tmp_path, domain_id):
    """In realtime the graph's writing (the recorder's takes and writes, the live relay, the bag's chunk
    flush) runs when a sample's controller_state arrives, so it follows the plant's receipt of the
    command closely. On the free-running 5 ms watch timer it fell at a phase fixed per run, twice per
    10 ms period: its lag after the last command was spread over the period (median ~Ts/2; the
    earlier form of this check, writes in the first half of the sample period, failed at 0.499 there,
    and gave 0.68 with the change under two busy loops and two other test workers, where the commands
    themselves come later in the period). The lag after the command does not move with the load."""
    from obm_control.graph import run_graph
    seen: list[float] = []
    arrivals: list[float] = []
    grid: dict = {}

    def watch_writes(graph):
        plant = graph.nodes["plant_node"]
        grid.update(t0=plant._t0_wall, Ts=plant.Ts)
        drain, dispatch = graph.recorder.drain, plant._dispatch

        def timed_drain():
            seen.append(time.monotonic())
            return drain()

        def timed_dispatch(now, stamp, effort):
            arrivals.append(time.monotonic())          # the plant's receipt of a command
            return dispatch(now, stamp, effort)
        graph.recorder.drain = timed_drain
        plant._dispatch = timed_dispatch

    m = run_graph(mode="realtime", duration=3.0, bag=str(tmp_path / "w.mcap"), domain_id=domain_id,
                  during_run=watch_writes)
    assert m["message_counts"]["/obm/joint_states"] >= 250     # a busy host may skip a few samples
    t, a = np.array(seen), np.array(arrivals)
    # while the samples run (after the last one the timer writes, at its own phase: not checked)
    t = t[(t > grid["t0"] + 0.5) & (t < grid["t0"] + 3.0)]
    assert t.size >= 200 and a.size >= 250      # about one per sample (250 in these 2.5 s)
    lag = (t - a[np.searchsorted(a, t) - 1]) / grid["Ts"]     # after the last command received, in periods
    phase = np.mod(t - grid["t0"], grid["Ts"]) / grid["Ts"]
    # median lag: 0.005 idle, 0.004-0.006 beside two busy loops; the timer (the subscription removed): 0.39
    assert np.median(lag) < 0.2, (np.percentile(lag, [10, 50, 90]), np.histogram(phase, bins=10, range=(0, 1))[0])


def _thread_policies(pid="self") -> dict[int, tuple[int, int]]:
    """{thread id: (scheduling policy, real-time priority)} of a process's threads (/proc stat fields 41, 40)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:                          # a thread that ended meanwhile
            continue
        out[int(task.name)] = (int(fields[38]), int(fields[37]))
    return out


def _fifo_allowed() -> bool:
    old = (os.sched_getscheduler(0), os.sched_getparam(0))
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        return False
    os.sched_setscheduler(0, *old)
    return True


@pytest.mark.parametrize("layout", ["single-process", "multi-process"])
def test_realtime_priority_goes_to_the_loops_threads(tmp_path, domain_id, layout):
    """``realtime_priority`` 10: in one process every thread the run starts runs SCHED_FIFO 10 (the plant's
    sampling thread 11); with one process per node the node processes' threads do, and the threads the
    run starts in the graph's own process (the recorder's, off the loop's path) keep the default policy:
    at the loop's priority its DDS threads took a CPU from the loop's. The caller's policy is restored."""
    if not _fifo_allowed():
        pytest.skip("SCHED_FIFO needs CAP_SYS_NICE")
    from obm_control.graph import run_graph
    seen = {}

    def look(graph):
        for name, p in graph.procs.items():
            seen[name] = set(_thread_policies(p.pid).values())
        seen["graph"] = _thread_policies()
    before = _thread_policies()
    m = run_graph(mode="realtime", duration=1.0, layout=layout, realtime_priority=10,
                  bag=str(tmp_path / "r.mcap"), domain_id=domain_id, during_run=look)
    assert m["message_counts"]["/obm/joint_states"] > 0
    wait_until(lambda: "graph" in seen, "the during-run check", timeout=30)
    fifo = os.SCHED_FIFO
    started = {pol for tid, pol in seen["graph"].items() if tid not in before}    # the run's threads here
    assert len(started) >= 1
    if layout == "single-process":
        assert started == {(fifo, 10), (fifo, 11)}, started
    else:
        assert started == {(os.SCHED_OTHER, 0)}, started
        assert seen["plant_node"] == {(fifo, 10), (fifo, 11)}, seen["plant_node"]
        for name in ("controller_node", "estimator_node"):
            assert seen[name] == {(fifo, 10)}, (name, seen[name])
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
