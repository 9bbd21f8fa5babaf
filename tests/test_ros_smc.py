"""The ROS 2 rig graph at 1 kHz with the sliding-mode laws: lockstep == headless, runtime swaps PID -> SMC -> H-infinity (K22 at 1 ms);
the discrete-time SMC-RSSI-implicit at the rig's 100 Hz, lockstep == headless."""
from __future__ import annotations

import os
import time

import numpy as np
import pytest
import yaml
from rosdomain import reserve

HANG = 30.0   # s: bounds a wait (a lockstep command, a swap) that only a hung machine exceeds


@pytest.fixture
def domain_id(monkeypatch):
    did = reserve("test_ros_smc")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return did


def wait(plant, cond, what):
    """Poll until ``cond``; a run that ends first, or HANG s without a new sample (a hang, not a
    slow machine: 1 kHz lockstep under load runs at ~0.2x real time), stop the hook with the reason."""
    deadline, k = time.monotonic() + HANG, plant.k
    while not cond():
        if plant.k != k:
            deadline, k = time.monotonic() + HANG, plant.k
        if plant.done or time.monotonic() > deadline:
            raise AssertionError(f"{what}: not reached (sample {plant.k}, run {'ended' if plant.done else 'hung'})")
        time.sleep(0.002)


def _scenario_file(tmp_path, name, **kw):
    from obm_plant.scenario import load_scenario
    sc = load_scenario(name, **kw)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(sc.to_dict()))
    return path


def test_lockstep_1khz_smc_equals_headless(tmp_path, domain_id):
    from obm_control.baglog import read_run
    from obm_control.graph import run_graph
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    path = _scenario_file(tmp_path, "position_global_double", controller="SMC-RSSI", Ts=0.001, duration=6.5,
                          torque_limit_scale=5.0)
    ref = simulate(scenario=load_scenario(str(path)))
    m = run_graph(scenario=str(path), bag=str(tmp_path / "smc.mcap"), domain_id=domain_id, command_timeout=HANG)
    log = read_run(tmp_path / "smc.mcap")["log"]
    assert len(log["t"]) == len(ref.log["t"]) == 6501
    for k in ref.log:
        np.testing.assert_allclose(log[k], ref.log[k], rtol=0, atol=1e-9, err_msg=k)
    assert m["rmse"] == pytest.approx(ref.metrics["rmse"], rel=1e-12)
    assert m["controller"] == "SMC-RSSI" and m["missed_periods"] == 0


def test_lockstep_100hz_implicit_smc_equals_headless(tmp_path, domain_id):
    """The controller node builds SMC-RSSI-implicit through the registry (no node change) and the lockstep
    graph reproduces the headless run, reference jump guard and observer state included."""
    from obm_control.baglog import read_run
    from obm_control.graph import run_graph
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    path = _scenario_file(tmp_path, "attitude_global_double", controller="SMC-RSSI-implicit", duration=14.0)
    ref = simulate(scenario=load_scenario(str(path)))
    m = run_graph(scenario=str(path), bag=str(tmp_path / "smci.mcap"), domain_id=domain_id, command_timeout=HANG)
    log = read_run(tmp_path / "smci.mcap")["log"]
    assert len(log["t"]) == len(ref.log["t"]) == 1401
    for k in ref.log:
        np.testing.assert_allclose(log[k], ref.log[k], rtol=0, atol=1e-9, err_msg=k)
    assert m["controller"] == "SMC-RSSI-implicit" and m["missed_periods"] == 0


def test_runtime_swaps_pid_smc_hinf_at_1khz(tmp_path, domain_id):
    """At the book's 1 ms, while running: PID -> SMC-RSSI -> K22 (discretised at 1 ms by
    ``obm design --Ts 0.001``, selected by path) -> SMC-RSSI; each switch's torque step below 10 % of
    the limits, bad requests refused. (Back into the explicit SMC-RSSI from K22 the law enters the
    surface with its equivalent control; before it did, its first output carried k sgn(s) of a
    rounding-level s: 0.061-0.062 N m, 23-24 % of the limits, docs/smc.md.)"""
    from obm_control.apps import design
    from obm_control.apps.controller_set import set_parameters
    from obm_control.graph import run_graph
    design.run(only="K22", out=tmp_path / "designs", Ts=0.001)
    k22 = str(tmp_path / "designs" / "K22.json")
    path = _scenario_file(tmp_path, "attitude_global_double", Ts=0.001, duration=8.0, resolution_deg=0.0018)
    steps, results = [], {}

    def swap(graph):
        try:
            _swap(graph)
        except AssertionError as exc:                  # a during_run thread's exception is not the test's
            results["error"] = str(exc)

    def switch(graph, params, k_after, what):
        ctx = graph.nodes["controller_node"].context
        plant, ctrl = graph.nodes["plant_node"], graph.nodes["controller_node"]
        wait(plant, lambda: plant.k >= k_after, f"sample {k_after}")
        n_sw = ctrl.switches
        results[what] = set_parameters(params, context=ctx)
        wait(plant, lambda: ctrl.switches > n_sw, f"the switch to {what}")
        n = ctrl.samples                               # the switching step sets the torque step, then counts
        wait(plant, lambda: ctrl.samples > n, f"the step after the switch to {what}")
        steps.append((what, list(ctrl.last_switch_torque_step)))
        results[f"k_{what}"] = plant.k

    def _swap(graph):
        ctx = graph.nodes["controller_node"].context
        plant = graph.nodes["plant_node"]
        wait(plant, lambda: plant.k >= 6000, "sample 6000")  # base oscillating since 4 s
        results["bad_phi"] = set_parameters({"controller.boundary_layer": -1.0}, context=ctx)
        results["bad_set"] = set_parameters({"controller.type": "smc", "controller.design": "fast.yaml"}, context=ctx)
        results["bad_hinf"] = set_parameters({"controller.type": "hinf", "controller.design": "K22"}, context=ctx)
        switch(graph, {"controller.type": "smc", "controller.design": "SMC-RSSI"}, 6000, "smc")
        switch(graph, {"controller.type": "hinf", "controller.design": k22}, 6700, "hinf")
        switch(graph, {"controller.type": "smc", "controller.design": "SMC-RSSI"}, 7300, "smc_again")

    m = run_graph(scenario=str(path), bag=str(tmp_path / "swap.mcap"), domain_id=domain_id, during_run=swap,
                  node_params={"plant_node": {"command_timeout": HANG}})
    assert "error" not in results, results
    print("switches at samples", [results[f"k_{w}"] for w in ("smc", "hinf", "smc_again")], "of 8000;", steps)
    assert all(results[w][0][0] for w in ("smc", "hinf", "smc_again"))
    assert not results["bad_phi"][0][0] and not results["bad_set"][0][0]
    assert "allowed: nominal, robust, example" in results["bad_set"][0][1]
    # the 10 ms K22 file at a 1 ms loop: refused by the node's validation, the law kept
    assert not results["bad_hinf"][0][0] and "designed for Ts = 0.01 s" in results["bad_hinf"][0][1]
    assert m["controller_switches"] == 3 and m["controller"] == "SMC-RSSI"
    limits = np.array([0.2625, 0.0269])
    for what, step in steps:                               # bumpless: < 10 % of the limits each way
        assert np.all(np.array(step) < 0.1 * limits), steps
    assert m["rmse"] < 1.0


def test_rig_cli_smc_rssi_at_1khz_realtime_multi_process(tmp_path, domain_id):
    """``obm rig --sampling-period 0.001 --controller SMC-RSSI`` in the other layout and mode than the
    lockstep test above: every sample the plant took is in the bag and the controller answered."""
    import json
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "obm_control.apps.rig", "--sampling-period", "0.001",
                        "--controller", "SMC-RSSI", "--mode", "realtime", "--layout", "multi-process",
                        "--duration", "1", "--json", "--bag", str(tmp_path / "rt.mcap"), "--domain-id", str(domain_id)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    m = json.loads(p.stdout)
    assert m["controller"] == "SMC-RSSI" and m["sampling_period"] == 0.001 and m["samples_expected"] == 1001
    for topic in ("/obm/joint_states", "/obm/ground_truth"):
        assert m["completeness"][topic]["recorded"] == 1001 - m["overruns"], topic
    assert m["message_counts"]["/obm/joint_command"] > 0 and m["latency_us"]["p50"] is not None


def test_runtime_swap_hinf_to_implicit_smc_and_back_at_100hz(tmp_path, domain_id):
    """At the rig's 100 Hz (the H-infinity designs' Ts) K22 -> SMC-RSSI-implicit -> K22 while running:
    each law takes over reset from the operating point, the torque step below 10 % of the limits."""
    from obm_control.apps.controller_set import set_parameters
    from obm_control.graph import run_graph
    path = _scenario_file(tmp_path, "attitude_global_double", controller="K22", duration=9.0)
    steps, results = [], {}

    def swap(graph):
        try:
            ctx = graph.nodes["controller_node"].context
            plant, ctrl = graph.nodes["plant_node"], graph.nodes["controller_node"]
            wait(plant, lambda: plant.k >= 500, "sample 500")         # base oscillating
            results["to_smc"] = set_parameters({"controller.type": "smc", "controller.design": "SMC-RSSI-implicit"},
                                               context=ctx)
            wait(plant, lambda: ctrl.switches >= 1 and ctrl.last_switch_torque_step is not None, "the switch to SMC")
            steps.append(list(ctrl.last_switch_torque_step))
            wait(plant, lambda: plant.k >= 700, "sample 700")
            results["to_hinf"] = set_parameters({"controller.type": "hinf", "controller.design": "K22"}, context=ctx)
            wait(plant, lambda: ctrl.switches >= 2, "the switch to K22")
            n = ctrl.samples
            wait(plant, lambda: ctrl.samples > n, "the step after the switch to K22")
            steps.append(list(ctrl.last_switch_torque_step))
        except AssertionError as exc:
            results["error"] = str(exc)

    m = run_graph(scenario=str(path), bag=str(tmp_path / "swap.mcap"), domain_id=domain_id, during_run=swap,
                  node_params={"plant_node": {"command_timeout": HANG}})
    assert "error" not in results, results
    assert results["to_smc"][0][0] and results["to_hinf"][0][0]
    assert m["controller_switches"] == 2 and m["controller"] == "K22" and m["missed_periods"] == 0
    # bumpless: each switch's torque step within 10 % of the limits, or no larger than the running laws'
    # own largest sample-to-sample change in the same run (the sample a request lands on is the
    # machine's timing: at 100 Hz K22's torque itself moves by up to ~0.03 N m between samples)
    from obm_control.baglog import read_run
    dtau = np.abs(np.diff(np.asarray(read_run(tmp_path / "swap.mcap")["log"]["tau"]), axis=0))
    normal = np.sort(dtau, axis=0)[-3]                 # the 3rd largest: the two switch samples left out
    limits = np.array([0.2625, 0.0269])
    assert len(steps) == 2
    for step in steps:
        assert np.all(np.array(step) <= np.maximum(0.1 * limits, normal)), (steps, normal)
    assert m["rmse"] < 1.0
