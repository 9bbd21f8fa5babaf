"""Run logs and metrics recomputed from an MCAP bag alone (scenario, rig file and designs inside).

The log has the same fields as :func:`obm_control.runner.simulate`'s, one row per sample stamp, so
``compute_metrics`` gives the same figures as the run that wrote the bag.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import yaml

from obm_msgs_py import convert, topics
from obm_msgs_py.bag import BagReader
from obm_msgs_py.command_auth import CommandSigner
from obm_plant.actuators import torque_limits
from obm_plant.params import load_rig_params, with_payload
from obm_plant.scenario import load_scenario

from .metrics import compute_metrics
from .runner import new_log
from obm_msgs_py.errors import UserError

SCENARIO_RECORD = "obm_scenario"     # metadata record: {'yaml': effective scenario, 'source': original text}
RUN_RECORD = "obm_run"               # metadata record: mode, layout, executor, controller, ...
RIG_ATTACHMENT = "config/rig.yaml"


class BagError(UserError, ValueError):
    """A bag that lacks what an analysis needs (the message says what)."""


def scenario_metadata(scenario) -> dict:
    return {"yaml": yaml.safe_dump(scenario.to_dict(), sort_keys=False), "source": scenario.source}


def read_run(path) -> dict:
    """Scenario, nominal/true parameters, log and per-topic diagnostics of a recorded run."""
    with BagReader(path) as bag:
        meta = bag.metadata(SCENARIO_RECORD)
        if meta is None:
            raise BagError(f"{path}: no '{SCENARIO_RECORD}' metadata record (not written by run_rig.py?)")
        try:
            data = yaml.safe_load(meta.get("yaml", ""))
            if not isinstance(data, dict):            # a str would be taken for a scenario file name
                raise ValueError(f"a {type(data).__name__}, not a mapping")
            scenario = load_scenario(data, source=meta.get("source", ""))
        except (yaml.YAMLError, ValueError) as exc:
            raise BagError(f"{path}: the '{SCENARIO_RECORD}' record does not hold a valid scenario "
                           f"({str(exc).splitlines()[0]})") from None
        run = bag.metadata(RUN_RECORD) or {}
        rig = bag.attachment(RIG_ATTACHMENT)
        if rig is not None:
            with tempfile.TemporaryDirectory() as d:
                f = Path(d) / "rig.yaml"
                f.write_bytes(bytes(rig.data))
                nominal = load_rig_params(f)
        else:
            nominal = load_rig_params()
        rows: dict[str, dict[int, object]] = {name: {} for name in (
            topics.GROUND_TRUTH, topics.JOINT_STATES, topics.GYRO, topics.REFERENCE, topics.CONTROLLER_STATE,
            topics.JOINT_COMMAND, topics.BASE_ESTIMATE)}
        parsers = {topics.GROUND_TRUTH: convert.parse_ground_truth, topics.JOINT_STATES: convert.parse_joint_states,
                   topics.GYRO: convert.parse_gyro, topics.REFERENCE: convert.parse_reference,
                   topics.CONTROLLER_STATE: convert.parse_controller_state,
                   topics.JOINT_COMMAND: convert.parse_command, topics.BASE_ESTIMATE: convert.parse_base_estimate}
        diagnostics: dict[str, list] = {}
        counts = bag.message_counts
        unparsed: dict[str, int] = {}        # messages skipped per topic: undecodable or malformed
        signer = CommandSigner(run["command_key"]) if run.get("command_key") else None
        foreign = 0                          # recorded commands without the run's tag (command_auth)
        decode = _Decoder(bag.topics)
        for rec in bag.messages(decode=False):
            if rec.topic not in parsers and rec.topic != topics.DIAGNOSTICS:
                continue
            try:
                msg = decode(rec.topic, rec.data)
                if rec.topic == topics.JOINT_COMMAND and signer is not None and not signer.verify(
                        msg.header.frame_id, convert.stamp_to_ns(msg.header.stamp), msg.effort):
                    foreign += 1
                    continue
                if rec.topic in parsers:
                    parsed = parsers[rec.topic](msg)
                    rows[rec.topic][parsed.t_ns] = parsed
                else:
                    t_ns, statuses = convert.parse_diagnostics(msg)
                    for st in statuses:
                        diagnostics.setdefault(st.name, []).append((t_ns, st))
            except Exception:  # noqa: BLE001 - a foreign or corrupt message is skipped and counted
                unparsed[rec.topic] = unparsed.get(rec.topic, 0) + 1
        finalized = bag.finalized
    stamps = sorted(rows[topics.GROUND_TRUTH])
    # keep the samples for which every signal arrived (a killed run may end mid-sample)
    need = (topics.JOINT_STATES, topics.GYRO, topics.REFERENCE, topics.CONTROLLER_STATE)
    stamps = [s for s in stamps if all(s in rows[n] for n in need)]
    if not stamps:
        raise BagError(f"{path}: no complete samples recorded")
    log = new_log(len(stamps))
    for k, s in enumerate(stamps):
        gt, js, gy = rows[topics.GROUND_TRUTH][s], rows[topics.JOINT_STATES][s], rows[topics.GYRO][s]
        ref, cs = rows[topics.REFERENCE][s], rows[topics.CONTROLLER_STATE][s]
        log["t"][k] = s * 1e-9
        log["q"][k], log["dq"][k] = gt.q, gt.dq
        log["qb"][k], log["dqb"][k], log["ddqb"][k] = gt.qb, gt.dqb, gt.ddqb
        log["enc"][k] = (js.qb, js.q1, js.q2)
        log["gyro"][k] = gy.rate
        log["r"][k] = ref.r
        log["goal"][k] = (ref.goals["g1"], ref.goals["g2"])
        log["qb_ctrl"][k], log["dqb_ctrl"][k] = cs.qb, cs.dqb
        log["tau_raw"][k] = cs.tau_raw
        log["tau"][k] = gt.tau
    if run.get("mode", "lockstep") == "lockstep":
        Ts_ns = convert.s_to_ns(scenario.Ts)
        log["t"] = np.array([round(s / Ts_ns) for s in stamps]) * scenario.Ts   # exact k*Ts as headless
    est = rows[topics.BASE_ESTIMATE]
    base_estimate = np.array([[est[s].qb, est[s].dqb] if s in est else [np.nan, np.nan] for s in stamps])
    Ts_ns = convert.s_to_ns(scenario.Ts)
    sample_index = {name: sorted({round(t / Ts_ns) for t in r}) for name, r in rows.items()}
    return {"sample_index": sample_index, "scenario": scenario, "nominal": nominal, "true_params": with_payload(nominal, scenario.payload_width_mm),
            "log": log, "base_estimate": base_estimate, "diagnostics": diagnostics, "run": run,
            "message_counts": counts, "finalized": finalized, "unparsed": unparsed,
            "commands_foreign_recorded": foreign if signer is not None else None}


def completeness(run: dict) -> dict:
    """Per sample topic: expected and recorded sample counts and the gaps in the sample indices.

    Expected: samples 0..n of the scenario (duration/Ts + 1), on every topic; recorded: distinct
    sample indices (authentic commands only); gaps: ``[first, last]`` missing index ranges. In
    lockstep every topic must be complete; in realtime a topic misses exactly the overruns.
    """
    sc = run["scenario"]
    n = int(round(sc.duration / sc.Ts))
    out = {}
    for name, idx in run.get("sample_index", {}).items():
        if name == topics.BASE_ESTIMATE and not idx:
            continue                                    # no estimator in the graph
        have = [k for k in idx if 0 <= k <= n]
        gaps, prev = [], -1
        for k in have + [n + 1]:
            if k > prev + 1:
                gaps.append([prev + 1, k - 1])
            prev = k
        out[name] = {"expected": n + 1, "recorded": len(have), "gaps": gaps}
    return out


class _Decoder:
    """CDR bytes -> rclpy message per topic type (rclpy.serialization); raises on bad bytes."""

    def __init__(self, info):
        from rclpy.serialization import deserialize_message
        self._deserialize = deserialize_message
        self._types = {name: t.type for name, t in info.items()}
        self._classes: dict = {}

    def __call__(self, topic, data):
        cls = self._classes.get(topic)
        if cls is None:
            cls = self._classes[topic] = topics.message_class(self._types[topic])
        return self._deserialize(bytes(data), cls)


def last_status(diagnostics: dict, name: str) -> dict:
    """Key/values of the last diagnostic status of component ``name`` ({} if none)."""
    entries = diagnostics.get(name) or []
    return entries[-1][1].as_dict if entries else {}


def _num(v):
    if v in (None, "None", ""):
        return None
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if f.is_integer() and "." not in str(v) and "e" not in str(v) else f


def run_metrics(run: dict) -> dict:
    """The metrics ``run_rig.py`` prints, recomputed from :func:`read_run`'s result."""
    sc, log = run["scenario"], run["log"]
    tau_max = torque_limits(run["nominal"], sc.torque_limit_scale)
    m = compute_metrics(sc.problem, run["true_params"], log, tau_max)
    plant = last_status(run["diagnostics"], "plant_node")
    ctrl = last_status(run["diagnostics"], "controller_node")
    sim_time = float(log["t"][-1] - log["t"][0])
    # wall time of the run proper: the plant's, from its first sample to its last (start-up excluded)
    wall = float(plant.get("run_wall_time_s", run["run"].get("wall_time_s", "nan")))
    m.update(
        scenario=sc.name, controller=ctrl.get("controller", sc.controller["name"]), sim_time_s=sim_time,
        samples=len(log["t"]), wall_time_s=wall, real_time_factor=sim_time / wall if wall > 0 else None,
        latency_us={q: _num(plant.get(f"latency_us.{q}")) for q in ("p50", "p99", "max")},
        tick_lateness_us={q: _num(plant.get(f"tick_lateness_us.{q}")) for q in ("p50", "p99", "max")},
        overruns=_num(plant.get("overruns", 0)), late_ticks=_num(plant.get("late_ticks", 0)),
        clock_offset_us=_num(plant.get("clock_offset_us", 0)),
        samples_expected=int(round(sc.duration / sc.Ts)) + 1,
        deadline_misses=_num(plant.get("deadline_misses", 0)), watchdog_trips=_num(plant.get("watchdog_trips", 0)),
        missed_periods=_num(plant.get("missed_periods", 0)),
        commands_rejected=(_num(plant.get("commands_rejected_nonfinite", 0)) or 0)
        + (_num(plant.get("commands_rejected_length", 0)) or 0),
        commands_saturated=_num(plant.get("commands_saturated", 0)),
        controller_switches=_num(ctrl.get("switches", 0)), last_switch_torque_step=ctrl.get("last_switch_torque_step"),
        message_counts=dict(run["message_counts"]), finalized=run["finalized"],
        unparsed_messages=dict(run.get("unparsed", {})), completeness=completeness(run),
        commands_foreign=_num(plant.get("commands_foreign", 0)),
        commands_foreign_recorded=run.get("commands_foreign_recorded"),
        mode=run["run"].get("mode"), layout=run["run"].get("layout"), executor=run["run"].get("executor"))
    return m


def write_headless_bag(path, scenario, log, *, run_record: dict | None = None) -> Path:
    """Write a headless run (:func:`obm_control.runner.simulate`'s ``log``) as a bag that
    :func:`read_run` reads like a recorded graph run: the scenario record, the rig file, and per
    sample /obm/ground_truth, /obm/joint_states (encoders), /obm/gyro, /obm/reference,
    /obm/controller_state and /obm/joint_command (the saturated command), stamped k·Ts.

    For analyses of synthetic data (``obm identify`` on a headless lab run); a graph run's bag
    (``obm rig``) is the real thing.
    """
    from obm_msgs_py.bag import BagWriter
    from obm_plant.paths import config_dir
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Ts_ns = convert.s_to_ns(scenario.Ts)
    used = (topics.GROUND_TRUTH, topics.JOINT_STATES, topics.GYRO, topics.REFERENCE, topics.CONTROLLER_STATE,
            topics.JOINT_COMMAND)
    with BagWriter(path) as w:
        w.add_metadata(SCENARIO_RECORD, scenario_metadata(scenario))
        w.add_metadata(RUN_RECORD, {"mode": "headless", **(run_record or {})})
        w.add_attachment(RIG_ATTACHMENT, (config_dir() / "rig.yaml").read_bytes(), "application/yaml")
        for name in used:
            w.add_topic(name, topics.TOPICS[name].type)
        for k in range(len(log["t"])):
            t = k * Ts_ns
            q, dq, enc, tau = log["q"][k], log["dq"][k], log["enc"][k], log["tau"][k]
            msgs = (
                (topics.GROUND_TRUTH, convert.make_ground_truth(t, q, dq, log["qb"][k], log["dqb"][k], log["ddqb"][k],
                                                                tau)),
                (topics.JOINT_STATES, convert.make_joint_states(t, enc[0], enc[1], enc[2])),
                (topics.GYRO, convert.make_gyro(t, float(log["gyro"][k]))),
                (topics.REFERENCE, convert.make_reference(t, log["r"][k], goals={"g1": float(log["goal"][k][0]),
                                                                                  "g2": float(log["goal"][k][1])})),
                (topics.CONTROLLER_STATE, convert.make_controller_state(t, log["qb_ctrl"][k], log["dqb_ctrl"][k],
                                                                        log["tau_raw"][k])),
                (topics.JOINT_COMMAND, convert.make_command(t, tau)),
            )
            for name, msg in msgs:
                w.write(name, convert.serialize(msg), t)
    return path
