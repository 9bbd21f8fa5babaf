"""``obm faults``: the fault campaign on the running rig graph: inject each fault, check the safe behaviour.

    obm faults [--json] [--plot DIR] [--duration S] [--domain-id N]

Each row runs the default scenario (PID) in lockstep with one fault injected (``fault.*`` plant
parameters, or a node process killed in the multi-process layout) and reports: the fault, the
expected safe behaviour, what was observed, the messages expected vs recorded on the topic the fault
touches, whether the bag is readable, the RMSE after recovery (the scenario's steady-state window,
after the fault) against the clean run's, and whether every check held (``ok``). Exit status 1 if a
row's checks failed.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..cli.args import run_main
from . import flags

PROG = "obm faults"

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
    """One result row. ``bag_readable`` is True here because the metrics were just recomputed from
    the bag (``run_graph`` reads it back); tests/test_fault_study.py opens every row's ``bag`` with
    two readers and judges it again."""
    comp = m.get("completeness", {}).get(topic, {})
    return {"fault": fault, "expected": expected, "observed": observed, "topic": topic,
            "messages_expected": expected_n, "messages_recorded": comp.get("recorded"),
            "bag_readable": True, "rmse_after": m["rmse"], "rmse_clean": clean_rmse, "ok": bool(ok),
            "bag": m["bag"], **extra}


def rows(tmp, domain_id, duration=8.0):
    """Yield one result dict per fault (the clean run first)."""
    n1 = int(round(duration / 0.01)) + 1
    clean = _graph(tmp, "clean", domain_id, duration)
    c = clean["rmse"]
    yield _row("none (clean run)", "complete bag", f"rmse {c:.4f}", clean["missed_periods"] == 0, clean,
               "/obm/ground_truth", n1, c)

    m = _graph(tmp, "drop", domain_id, duration, {"fault.command_drop": 0.1, "fault.seed": 1}, timeout=LOSS_TIMEOUT)
    _, st = _plant_status(m["bag"])
    dropped, stale = int(st["commands_dropped"]), int(st["stale_commands"])
    # every missed period is a dropped command or (a busy host) a command later than the timeout,
    # which the plant then rejects as stale: missed == dropped + stale, whatever the load
    yield _row("commands dropped (10 % random)", "each loss is a missed period (torque held), counted",
               f"dropped {dropped}, missed periods {m['missed_periods']} (late, stale: {stale}), "
               f"watchdog trips {m['watchdog_trips']}",
               # (+1: the last sample's command, if late, arrives after the plant has finished)
               dropped > 0 and dropped + stale <= m["missed_periods"] <= dropped + stale + 1
               and m["rmse"] < 2 * c, m, "/obm/ground_truth",
               n1, c, injected=dropped)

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
    dl, stale, missed = int(st["commands_delayed"]), int(st["stale_commands"]), m["missed_periods"]
    # each delayed command is a missed period and, once released, a stale command; a command late for
    # another reason (a busy host) is both too. So missed - stale = the delayed commands still held
    # when the run ends (never released: each costs a timeout, at most 3 fit in the 0.5 s delay),
    # plus the last sample's command if it is late (it arrives after the plant has finished)
    yield _row("commands delayed past the deadline / out of order (10 %)",
               "missed period, the late command rejected as stale", f"delayed {dl}, missed {missed}, "
               f"stale {stale}", dl > 0 and missed >= dl and 0 <= missed - stale <= 3 + 1 and m["rmse"] < 2 * c,
               m, "/obm/ground_truth", n1, c, injected=dl)

    m = _graph(tmp, "spike", domain_id, duration, {"fault.torque_spike": [1.0, 1.05]})
    _, st = _plant_status(m["bag"])
    from obm_plant.params import load_rig_params
    tau_max = list(load_rig_params().tau_max)
    ok = int(st["torque_spikes"]) == 5 and int(st["commands_saturated"]) >= 5 \
        and all(p <= t + 1e-12 for p, t in zip(m["peak_torque"], tau_max))
    yield _row("torque spike request (100 N m for 50 ms)", "saturated at the limits, counted",
               f"spikes {st['torque_spikes']}, saturated {st['commands_saturated']}, peak {m['peak_torque']}",
               ok, m, "/obm/ground_truth", n1, c, injected=int(st["torque_spikes"]))

    window = 50                         # samples in the 0.5 s fault windows below, [1.0, 1.5) s
    m = _graph(tmp, "gyro-drop", domain_id, duration, {"fault.gyro_dropout": [1.0, 1.5]})
    _, st = _plant_status(m["bag"])
    gyro = m["completeness"]["/obm/gyro"]
    yield _row("gyro dropout (0.5 s)", "no gyro messages; the encoder-based loop is unaffected",
               f"gyro dropped {st['gyro_dropped']}, recorded {gyro['recorded']}, gaps {gyro['gaps']}",
               int(st["gyro_dropped"]) == window and gyro["recorded"] == n1 - window and m["rmse"] == c, m,
               "/obm/gyro", n1 - window, c, injected=int(st["gyro_dropped"]))

    m = _graph(tmp, "gyro-nan", domain_id, duration, {"fault.gyro_nan": [1.0, 1.5]})
    from obm_control.baglog import last_status, read_run
    run = read_run(m["bag"])
    est, st = last_status(run["diagnostics"], "estimator_node"), last_status(run["diagnostics"], "plant_node")
    yield _row("gyro NaN burst (0.5 s)", "the estimator skips non-finite samples, counted",
               f"NaN readings {st['gyro_nan']}, estimator skipped {est.get('skipped_samples')}",
               int(st["gyro_nan"]) == window and int(est.get("skipped_samples", -1)) == window and m["rmse"] == c,
               m, "/obm/gyro", n1, c, injected=int(st["gyro_nan"]))

    m = _graph(tmp, "enc-stuck", domain_id, duration, {"fault.encoder_stuck": [1.0, 1.5]})
    _, st = _plant_status(m["bag"])
    yield _row("encoder stuck (0.5 s)", "the loop acts on a frozen angle; recovers after",
               f"stuck samples {st['encoder_stuck_samples']}, rmse after {m['rmse']:.4f}",
               int(st["encoder_stuck_samples"]) == window and m["rmse"] < 2 * c, m, "/obm/joint_states", n1, c,
               injected=int(st["encoder_stuck_samples"]))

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
            "rmse_after": None, "rmse_clean": c, "ok": bool(ok), "injected": lost, "bag": m["bag"]}


def _wait_commands(graph, n: int, timeout: float = 120.0) -> None:
    """Block until the recorder has seen ``n`` commands (the loop is running), not a fixed sleep."""
    _wait_counts(graph, lambda c: c.get("/obm/joint_command", 0) >= n, timeout)


def _wait_counts(graph, ready, timeout: float = 120.0) -> None:
    """Block until ``ready(recorder counts)`` holds (polled, the recorder's own counts)."""
    deadline = time.monotonic() + timeout
    while not ready(graph.recorder.counts) and time.monotonic() < deadline:
        time.sleep(0.01)


KILL_AT = 420       # commands recorded when the controller is killed: t = 4.2 s, 0.2 s after the base
                    # starts rolling (onset 4 s), so the torque held at the kill is not zero


def kill_sample_indices(tau, answered):
    """(recorded, last, trip, restart) sample indices of a controller kill in a lockstep run, from the
    applied torques ``tau`` and the samples with a recorded command ``answered``: ``recorded`` = the
    last recorded command before the first ``WATCHDOG`` samples without one; ``trip`` = the first
    sample from then on with zero torque (the watchdog); ``last = trip - WATCHDOG``, the last sample
    the plant took a command for: ``recorded`` ± 1, as SIGKILL can land between the dying controller's
    sends to the plant and to the recorder; ``restart`` = the restarted controller's first command
    (``len(tau)`` if none)."""
    have = set(answered)
    recorded = next(k for k in sorted(have) if all(j not in have for j in range(k + 1, k + 1 + WATCHDOG)))
    trip = next((k for k in range(max(recorded - 1, 0), len(tau)) if not any(tau[k])), len(tau))
    restart = min((k for k in have if k > trip), default=len(tau))
    return recorded, trip - WATCHDOG, trip, restart


RECOVERY = 50       # samples after the restart before "after recovery" (the error is back by then)
KILL_RUN_EXTRA = 4.0   # s the controller-kill run goes on past the others: its RMSE after recovery is
                       # over ≥ 4 s, since over ~1 s a quantised loop's RMSE is a draw of ±50 %


def _window_rmse(bag, t0):
    """The scenario's tracking-error RMSE over [t0, end] of a recorded run (None if empty)."""
    from obm_control.baglog import read_run
    from obm_control.metrics import window_metrics
    r = read_run(bag)
    return window_metrics(r["scenario"].problem, r["true_params"], r["log"], (t0, r["scenario"].duration))["rmse"]


def _headless_window_rmse(duration, t0):
    """The same RMSE of the fault-free run of the default scenario, headless (which a lockstep graph
    reproduces exactly), ``duration`` s long."""
    from obm_control.metrics import window_metrics
    from obm_control.runner import simulate
    from obm_plant.build import build_rig
    from obm_plant.scenario import load_scenario
    sc = load_scenario(None, duration=duration)
    res = simulate(scenario=sc)
    return window_metrics(sc.problem, build_rig(sc)[0], res.log, (t0, duration))["rmse"]


def _kill_rows(tmp, domain_id, duration, c, n1):
    import numpy as np

    def kill_and_restart(graph):
        _wait_commands(graph, KILL_AT)
        graph.kill_process("controller_node")
        # restart once the watchdog has tripped: the recorder holds the ground truth of WATCHDOG + 2
        # samples past the last command (a handshake on what the plant published, not a sleep)
        _wait_counts(graph, lambda c: c.get("/obm/ground_truth", 0)
                     >= c.get("/obm/joint_command", 0) + WATCHDOG + 2)
        graph.restart_process("controller_node")

    # command timeout 1 s: the restart costs (restart wall time) / 1 s samples, a few whatever the load
    m = _graph(tmp, "ctrl-kill", domain_id, duration + KILL_RUN_EXTRA, layout="multi-process",
               during_run=kill_and_restart, timeout=TIMEOUT)
    run, st = _plant_status(m["bag"])
    tau = _truth_tau(m["bag"])
    answered = run["sample_index"]["/obm/joint_command"]
    recorded_last, last, trip, restart = kill_sample_indices(tau, answered)
    held = tau[last]
    # torque held through the missed periods before the trip, zero on every sample from the trip to the
    # restart, then the restarted controller's (stale = the held torque still applied at or after the trip)
    held_ok = bool(np.any(held != 0.0)) and all(np.array_equal(tau[k], held) for k in range(last + 1, trip))
    zero = int(np.sum(np.all(tau[trip:restart] == 0.0, axis=1)))
    stale = int(sum(1 for k in range(trip, len(tau)) if np.array_equal(tau[k], held)))
    # every command the plant received is in the bag: recorded (distinct authentic samples) ==
    # accepted + rejected + stale (late), counted by the plant, but for the dying controller's last
    # command (recorded_last - last: +1 if only the recorder got it, -1 if only the plant did); the
    # restarted controller answers only once its writers have paired with the plant's and the
    # recorder's subscriptions (require_matched), and both readers are TRANSIENT_LOCAL: one that pairs
    # after the send still gets the command (obm_msgs_py.qos.command_reader_qos)
    recorded = m["completeness"]["/obm/joint_command"]["recorded"]
    taken = int(st["commands_accepted"]) + int(st["commands_rejected_nonfinite"]) + int(st["commands_rejected_length"])
    received = m["messages_received"].get("/obm/joint_command")
    # RMSE after recovery: from RECOVERY samples after the restart to the end, against the fault-free
    # loop's: the headless run's over the same window, or the study's clean realtime run if that was worse
    # (a loaded host's stalls cost a realtime loop: 1.4x headless under two burners and four other jobs,
    # and the restarted process then also compiles its kernels); a loop the restarted controller did not
    # take over is off by degrees
    t_after = (restart + RECOVERY) * run["scenario"].Ts
    after = _window_rmse(m["bag"], t_after)
    # no window left (the bag holds no command of the restarted controller): the row fails, it does not raise
    headless_after = _headless_window_rmse(duration + KILL_RUN_EXTRA, t_after)
    clean_after = c if headless_after is None else max(headless_after, c)
    ok = m["watchdog_trips"] >= 1 and held_ok and restart < len(tau) and zero == restart - trip and stale == 0 \
        and int(st["commands_foreign"]) == 0 and st.get("finished") == "true" \
        and abs(recorded_last - last) <= 1 \
        and recorded == taken + int(st["stale_commands"]) + recorded_last - last \
        and after is not None and after < 2 * clean_after
    yield _row("controller SIGKILL + restart (rebind by the graph)",
               f"torque held {WATCHDOG - 1} missed periods, then the watchdog: zero torque until the restarted "
               "controller (key handed over again) answers, once its writers have paired with the plant's and the "
               "recorder's subscriptions; every command the plant took is in the bag",
               f"killed after sample {last} (last recorded command {recorded_last}; torque {held.tolist()}), "
               f"watchdog trip at sample {trip}, zero torque on {zero} of the {restart - trip} samples until the "
               f"restart at sample {restart}, stale torque after the trip {stale}, missed {m['missed_periods']}, "
               f"trips {m['watchdog_trips']}, foreign {st['commands_foreign']}; "
               f"commands received by the plant {taken} (+{st['stale_commands']} late), "
               f"by the recorder {received}, in the bag {recorded}; rmse from {t_after:.2f} s {after} (clean "
               f"{clean_after})", ok, m, "/obm/joint_command", taken + int(st["stale_commands"]), clean_after,
               kill=[recorded_last, last, trip, restart], rmse_after=after)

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
    p = subprocess.Popen([sys.executable, "-m", "obm_control.apps.rig", "--mode", "realtime", "--duration", "30",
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
    yield {"fault": "recorder (obm rig) SIGKILL mid-run", "expected": "bag readable up to its last flush "
           "(0.5 s)", "observed": f"{n} complete samples readable, finalized {run.get('finalized')}",
           "topic": "/obm/ground_truth", "messages_expected": None, "messages_recorded": n, "bag_readable": readable,
           "rmse_after": None, "rmse_clean": c, "ok": readable and n > 50, "bag": str(bag)}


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


def run(*, duration: float = 8.0, domain_id: int | None = None, plot=None, on_row=None) -> list[dict]:
    """Every fault row (:func:`rows`) in a temporary directory on ROS domain ``domain_id`` (default:
    ROS_DOMAIN_ID, else 0); ``on_row(row)`` is called as each row completes; ``plot``: one figure
    per row (torque and angles) into that directory."""
    import os
    if domain_id is None:
        domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in rows(tmp, domain_id, duration):
            out.append(r)
            if on_row is not None:
                on_row(r)
        if plot:
            _plots(tmp, plot)
    return out


def format_row(r: dict) -> str:
    return (f"{'ok ' if r['ok'] else 'FAIL'} {r['fault']}: {r['observed']} "
            f"[{r['topic']} {r['messages_recorded']}/{r['messages_expected']}]")


def parser():
    ap = flags.parser_for(PROG, __doc__)
    flags.add_json(ap, "print the rows as one JSON list at the end")
    flags.add_plot(ap, "write one figure per row (torque and angles) to DIR")
    ap.add_argument("--duration", type=float, default=8.0, metavar="S", help="length of each row's run [s] (default 8)")
    flags.add_domain_id(ap)
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    if not args.duration > 0:
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--duration {args.duration:g}: must be > 0 s")
    out = run(duration=args.duration, domain_id=args.domain_id, plot=args.plot,
              on_row=None if args.json else (lambda r: print(format_row(r), flush=True)))
    if args.json:
        print(json.dumps(out))
    return 0 if all(r["ok"] for r in out) else 1


def _plots(tmp, outdir):
    """One figure per bag in ``tmp``: torques and joint angles."""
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


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
