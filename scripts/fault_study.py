#!/usr/bin/env python3
"""Fault campaign on the running rig graph (issue 11.3): inject each fault, check the safe behaviour.

    scripts/fault_study.py [--json] [--plot DIR] [--only NAME ...] [--duration S]

Each row runs the default scenario (PID) in lockstep with one fault injected (``fault.*`` plant
parameters, or a node process killed in the multi-process layout) and reports: the fault, the
expected safe behaviour, what was observed, the messages expected vs recorded on the topic the fault
touches, whether the bag is readable, the RMSE after recovery (the scenario's steady-state window,
after the fault) against the clean run's, and whether every check held (``ok``).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 1.0          # lockstep command timeout [s wall]: a missed period costs this long
WATCHDOG = 5
LOSS_TIMEOUT = 0.25     # rows that miss periods on purpose (each costs this long)
KILL_TIMEOUT = 0.05     # rows where the node is gone: every period is missed, keep the run short


def _graph(tmp, name, domain_id, duration, plant=None, timeout=None, **kw):
    from obm_control.graph import run_graph
    params = {"plant_node": {"watchdog_periods": WATCHDOG, **(plant or {})}}
    for node, vals in kw.pop("node_params", {}).items():
        params.setdefault(node, {}).update(vals)
    m = run_graph(duration=duration, bag=str(Path(tmp) / f"{name}.mcap"), domain_id=domain_id,
                  command_timeout=timeout or TIMEOUT, node_params=params, **kw)
    return m


def _plant_status(bag):
    from obm_control.baglog import last_status, read_run
    run = read_run(bag)
    return run, last_status(run["diagnostics"], "plant_node")


def _truth_tau(bag):
    """Torque applied at every recorded sample (ground truth), in sample order: the run log keeps
    only samples the controller answered, the ground truth has them all."""
    import numpy as np

    from obm_msgs_py import convert
    from obm_msgs_py.bag import BagReader
    with BagReader(bag) as b:
        rows = sorted((g.t_ns, tuple(g.tau)) for g in (convert.parse_ground_truth(r.message)
                                                       for r in b.messages(["/obm/ground_truth"])))
    return np.array([r[1] for r in rows])


def _stale_beyond_watchdog(tau, answered) -> int:
    """Samples whose applied torque is non-zero although the last ``WATCHDOG`` or more samples
    were left unanswered (lockstep): must be 0."""
    answered, misses, bad = set(answered), 0, 0
    for k in range(len(tau)):
        misses = 0 if k in answered else misses + 1
        if misses >= WATCHDOG and any(tau[k]):
            bad += 1
    return bad


def _row(fault, expected, observed, ok, m, topic, expected_n, clean_rmse, **extra):
    comp = m.get("completeness", {}).get(topic, {})
    return {"fault": fault, "expected": expected, "observed": observed, "topic": topic,
            "messages_expected": expected_n, "messages_recorded": comp.get("recorded"),
            "bag_readable": True, "rmse_after": m["rmse"], "rmse_clean": clean_rmse, "ok": bool(ok), **extra}


def rows(tmp, domain_id, duration=8.0):
    """Yield one result dict per fault (the clean run first)."""
    n1 = int(round(duration / 0.01)) + 1
    clean = _graph(tmp, "clean", domain_id, duration)
    c = clean["rmse"]
    yield _row("none (clean run)", "complete bag", f"rmse {c:.4f}", clean["missed_periods"] == 0, clean,
               "/obm/ground_truth", n1, c)

    m = _graph(tmp, "drop", domain_id, duration, {"fault.command_drop": 0.1, "fault.seed": 1}, timeout=LOSS_TIMEOUT)
    _, st = _plant_status(m["bag"])
    dropped = int(st["commands_dropped"])
    yield _row("commands dropped (10 % random)", "each loss is a missed period (torque held), counted",
               f"dropped {dropped}, missed periods {m['missed_periods']}, watchdog trips {m['watchdog_trips']}",
               dropped > 0 and dropped <= m["missed_periods"] <= dropped + 2 and m["rmse"] < 2 * c, m, "/obm/ground_truth", n1, c,
               injected=dropped)

    m = _graph(tmp, "dup", domain_id, duration, {"fault.command_duplicate": 0.1, "fault.seed": 2})
    _, st = _plant_status(m["bag"])
    dup = int(st["commands_duplicated"])
    yield _row("commands duplicated (10 %)", "the copy is stale: rejected and counted, run unchanged",
               f"duplicated {dup}, stale {st['stale_commands']}, rmse equal to clean: {m['rmse'] == c}",
               dup > 0 and int(st["stale_commands"]) == dup and m["rmse"] == c, m, "/obm/ground_truth", n1, c,
               injected=dup)

    m = _graph(tmp, "delay", domain_id, duration, {"fault.command_delay": 2 * LOSS_TIMEOUT,
                                                   "fault.command_delay_fraction": 0.1, "fault.seed": 3},
               timeout=LOSS_TIMEOUT)
    _, st = _plant_status(m["bag"])
    dl = int(st["commands_delayed"])
    yield _row("commands delayed past the deadline / out of order (10 %)",
               "missed period, the late command rejected as stale", f"delayed {dl}, missed {m['missed_periods']}, "
               f"stale {st['stale_commands']}", dl > 0 and dl <= m["missed_periods"] <= dl + 2
               # a command still delayed when the run ends is never released: at most 3 (1.5 s of wall)
               and dl - 3 <= int(st["stale_commands"]) <= dl and m["rmse"] < 2 * c, m, "/obm/ground_truth", n1, c,
               injected=dl)

    m = _graph(tmp, "spike", domain_id, duration, {"fault.torque_spike": [1.0, 1.05]})
    _, st = _plant_status(m["bag"])
    from obm_plant.params import load_rig_params
    tau_max = list(load_rig_params().tau_max)
    ok = int(st["torque_spikes"]) == 5 and int(st["commands_saturated"]) >= 5 \
        and all(p <= t + 1e-12 for p, t in zip(m["peak_torque"], tau_max))
    yield _row("torque spike request (100 N m for 50 ms)", "saturated at the limits, counted",
               f"spikes {st['torque_spikes']}, saturated {st['commands_saturated']}, peak {m['peak_torque']}",
               ok, m, "/obm/ground_truth", n1, c, injected=int(st["torque_spikes"]))

    m = _graph(tmp, "gyro-drop", domain_id, duration, {"fault.gyro_dropout": [1.0, 1.5]})
    yield _row("gyro dropout (0.5 s)", "no gyro messages; the encoder-based loop is unaffected",
               f"gyro recorded {m['completeness']['/obm/gyro']['recorded']}, gaps {m['completeness']['/obm/gyro']['gaps']}",
               m["completeness"]["/obm/gyro"]["recorded"] == n1 - 50 and m["rmse"] == c, m, "/obm/gyro", n1 - 50, c,
               injected=50)

    m = _graph(tmp, "gyro-nan", domain_id, duration, {"fault.gyro_nan": [1.0, 1.5]})
    from obm_control.baglog import last_status, read_run
    est = last_status(read_run(m["bag"])["diagnostics"], "estimator_node")
    yield _row("gyro NaN burst (0.5 s)", "the estimator skips non-finite samples, counted",
               f"estimator skipped {est.get('skipped_samples')}", int(est.get("skipped_samples", -1)) == 50
               and m["rmse"] == c, m, "/obm/gyro", n1, c, injected=50)

    m = _graph(tmp, "enc-stuck", domain_id, duration, {"fault.encoder_stuck": [1.0, 1.5]})
    _, st = _plant_status(m["bag"])
    yield _row("encoder stuck (0.5 s)", "the loop acts on a frozen angle; recovers after",
               f"stuck samples {st['encoder_stuck_samples']}, rmse after {m['rmse']:.4f}",
               int(st["encoder_stuck_samples"]) == 50 and m["rmse"] < 2 * c, m, "/obm/joint_states", n1, c,
               injected=50)

    yield from _kill_rows(tmp, domain_id, duration, c, n1)
    yield _disk_full_row(tmp, domain_id, duration, c, n1)
    yield _clock_jump_row(tmp, domain_id, duration, c, n1)


DISK_FREE = 40_000      # bytes left on the bag's disk after the attachments: full a few seconds in


def _disk_full_row(tmp, domain_id, duration, c, n1):
    """The bag's disk fills up mid-run (a write error, ENOSPC, injected by ``bag_free_bytes``) in a
    realtime run (the bag is flushed every 0.5 s of wall time, so the disk fills after a few
    chunks): the rig keeps running to the end, the file holds a readable prefix, the loss is counted."""
    m = _graph(tmp, "disk-full", domain_id, duration, mode="realtime", bag_free_bytes=DISK_FREE)
    topic = "/obm/ground_truth"
    comp = m["completeness"][topic]
    received = m["messages_received"].get(topic, 0)
    lost = m["messages_not_in_bag"].get(topic)
    held = comp["recorded"]
    overruns = int(float(m["plant_status_heard"].get("overruns", 0)))    # the bag lost the final diagnostics
    last = max((g[0] - 1 for g in comp["gaps"] if g[1] == n1 - 1), default=n1 - 1)   # last sample in the bag
    inner = sum(g[1] - g[0] + 1 for g in comp["gaps"] if g[1] < last)               # gaps before it: overruns
    ok = m["bag_write_error"] is not None and "No space left" in m["bag_write_error"] \
        and received >= n1 - overruns and 0 < held < received and lost == received - held \
        and inner <= overruns and not m["interrupted"]
    return {"fault": "disk full (write error, ENOSPC) while recording, realtime",
            "expected": "the rig keeps running to the end; the bag keeps a readable prefix; the loss is counted",
            "observed": f"write error {m['bag_write_error']!r}; the recorder received {received} of {n1} samples "
                        f"({overruns} overruns: the rig ran on), the bag holds {held} (samples up to {last}), "
                        f"{lost} received but not in the bag",
            "topic": topic, "messages_expected": n1, "messages_recorded": held, "bag_readable": True,
            "rmse_after": None, "rmse_clean": c, "ok": bool(ok), "injected": lost}


def _wait_commands(graph, n: int, timeout: float = 120.0) -> None:
    """Block until the recorder has seen ``n`` commands (the loop is running), not a fixed sleep."""
    deadline = time.monotonic() + timeout
    while graph.recorder.counts.get("/obm/joint_command", 0) < n and time.monotonic() < deadline:
        time.sleep(0.01)


def _kill_rows(tmp, domain_id, duration, c, n1):
    import numpy as np

    def kill_and_restart(graph):
        _wait_commands(graph, 100)
        graph.kill_process("controller_node")
        time.sleep(0.5)
        graph.restart_process("controller_node")

    m = _graph(tmp, "ctrl-kill", domain_id, duration, layout="multi-process", during_run=kill_and_restart,
               timeout=KILL_TIMEOUT)
    run, st = _plant_status(m["bag"])
    tau = _truth_tau(m["bag"])
    zero = np.all(tau == 0.0, axis=1)
    # the torque held at the kill: the last command before the first WATCHDOG unanswered samples;
    # "stale" = that exact torque still applied WATCHDOG or more samples later (the recorder may
    # miss the restarted controller's first commands, so the bag's commands cannot mark the end)
    answered = set(run["sample_index"]["/obm/joint_command"])
    last = next(k for k in range(len(tau)) if k in answered and
                all(j not in answered for j in range(k + 1, k + 1 + WATCHDOG)))
    held = tau[last]
    stale = int(sum(1 for k in range(last + WATCHDOG, len(tau)) if any(held) and np.array_equal(tau[k], held)))
    # the restarted controller answers only once the plant and the recorder both hear it
    # (controller_node require_subscribers), so the bag holds every command the plant took
    accepted, recorded = int(st["commands_accepted"]), m["completeness"]["/obm/joint_command"]["recorded"]
    # the zero-torque stretch: the watchdog after WATCHDOG missed periods, until the restarted controller
    ok = m["watchdog_trips"] >= 1 and zero.sum() >= 1 and stale == 0 and int(st["commands_foreign"]) == 0 \
        and m["rmse"] < 2 * c and recorded >= accepted
    yield _row("controller SIGKILL + restart (rebind by the graph)",
               f"watchdog: zero torque after {WATCHDOG} missed periods; the restarted controller (key handed over "
               "again) resumes once the plant and the recorder hear it; every command the plant took is in the bag",
               f"missed {m['missed_periods']}, trips {m['watchdog_trips']}, zero-torque samples "
               f"{int(zero.sum())}, stale torque beyond the watchdog {stale}, foreign {st['commands_foreign']}, commands "
               f"accepted {accepted} recorded {recorded}", ok, m,
               "/obm/ground_truth", n1, c)

    def kill_estimator(graph):
        _wait_commands(graph, 100)
        graph.kill_process("estimator_node")

    m = _graph(tmp, "est-kill", domain_id, duration, layout="multi-process", base_source="estimator",
               during_run=kill_estimator, timeout=KILL_TIMEOUT)
    run, st = _plant_status(m["bag"])
    tau = _truth_tau(m["bag"])
    dead = np.all(tau == 0.0, axis=1)
    answered = run["sample_index"]["/obm/joint_command"]
    last = max(answered)
    stale = _stale_beyond_watchdog(tau, answered)
    ok = m["watchdog_trips"] >= 1 and stale == 0 and bool(np.all(dead[last + WATCHDOG:])) and last < n1 - 1
    yield _row("estimator SIGKILL with base_source estimator",
               "fallback: safe stop (the controller has no base angle and stops answering; the watchdog holds "
               "zero torque to the end)", f"last command at sample {last}, zero torque from sample "
               f"{last + WATCHDOG} to the end, stale torque beyond the watchdog {stale}, missed {m['missed_periods']}, trips {m['watchdog_trips']}", ok, m,
               "/obm/base_estimate", n1, c)

    from obm_msgs_py.bag import flushed_count
    bag = Path(tmp) / "rec-kill.mcap"
    p = subprocess.Popen([sys.executable, str(ROOT / "scripts/run_rig.py"), "--mode", "realtime", "--duration", "30",
                          "--bag", str(bag), "--domain-id", str(domain_id)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120.0              # kill once samples have been flushed to the bag
    while time.monotonic() < deadline and p.poll() is None and flushed_count(bag, "/obm/ground_truth") < 100:
        time.sleep(0.1)
    p.kill()
    p.wait()
    from obm_control.baglog import read_run
    try:
        run = read_run(bag)
        n = len(run["log"]["t"])
        readable = True
    except Exception as exc:  # noqa: BLE001 - reported as a failed row
        n, readable = 0, False
        run = {"finalized": None, "error": str(exc)}
    yield {"fault": "recorder (run_rig.py) SIGKILL mid-run", "expected": "bag readable up to its last flush "
           "(0.5 s)", "observed": f"{n} complete samples readable, finalized {run.get('finalized')}",
           "topic": "/obm/ground_truth", "messages_expected": None, "messages_recorded": n, "bag_readable": readable,
           "rmse_after": None, "rmse_clean": c, "ok": readable and n > 50}


def _clock_jump_row(tmp, domain_id, duration, c, n1):
    """The rig times everything on CLOCK_MONOTONIC: a jump of the system clock (simulated by moving
    time.time() by an hour during the run) changes nothing."""
    real = time.time

    def jump(graph):
        time.time = lambda: real() + 3600.0

    try:
        m = _graph(tmp, "clock-jump", domain_id, duration, during_run=jump)
    finally:
        time.time = real
    return _row("host clock jump (+1 h, system time)", "no effect: monotonic clocks only",
                f"rmse {m['rmse']!r} vs clean {c!r}, missed {m['missed_periods']}", m["rmse"] == c and m["missed_periods"] == 0, m,
                "/obm/ground_truth", n1, c)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--plot", metavar="DIR", help="write one figure per row (torque and error) here")
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    args = ap.parse_args(argv)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in rows(tmp, args.domain_id, args.duration):
            out.append(r)
            if not args.json:
                print(f"{'ok ' if r['ok'] else 'FAIL'} {r['fault']}: {r['observed']} "
                      f"[{r['topic']} {r['messages_recorded']}/{r['messages_expected']}]", flush=True)
        if args.plot:
            _plots(tmp, args.plot)
    if args.json:
        print(json.dumps(out))
    return 0 if all(r["ok"] for r in out) else 1


def _plots(tmp, outdir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from obm_control.baglog import read_run
    Path(outdir).mkdir(parents=True, exist_ok=True)
    for bag in sorted(Path(tmp).glob("*.mcap")):
        try:
            log = read_run(bag)["log"]
        except Exception:  # noqa: BLE001
            continue
        fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
        ax[0].plot(log["t"], log["tau"])
        ax[0].set_ylabel("torque [N m]")
        ax[1].plot(log["t"], np.rad2deg(log["q"]))
        ax[1].set_ylabel("q [deg]")
        ax[1].set_xlabel("t [s]")
        ax[0].set_title(bag.stem)
        fig.savefig(Path(outdir) / f"{bag.stem}.png", dpi=90)
        plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
