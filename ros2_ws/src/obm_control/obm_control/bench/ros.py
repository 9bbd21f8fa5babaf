"""ROS graph benchmarks (merged into ``obm bench``, section 'ros'): lockstep real-time factors per
executor and layout, and a 60 s real-time run (overruns, split into the host's and the rig's by the
bare-loop probe of ``obm rt attribution``, command latency, tick lateness, samples, RMSE over lockstep).

    obm bench ros [--realtime-duration S] [--quick] [--json]

Each figure comes from a fresh ``obm rig --json`` process, as a user runs it (inside one
long-lived benchmark process earlier runs' threads and DDS participants slow later ones down), on
the domain ``ROS_DOMAIN_ID`` (else 90 + pid % 10) with LOCALHOST discovery; default scenario, PID.
``bench(realtime_s=60.0, quick=False) -> dict``; quick: 1 s lockstep runs (the events one 5 s),
5 s realtime runs whose own RMSE is the realtime RMSE. Every key is null where rclpy is missing.

Lockstep real-time factors (simulated / wall time of the run proper):

* ``ros_lockstep_single_process_events_rtf``: one process, the events executor (the default), 20 s;
* ``ros_lockstep_single_process_single_rtf``: one process, SingleThreadedExecutor;
* ``ros_lockstep_single_process_multi_rtf``: one process, MultiThreadedExecutor (2 s: ~100× slower);
* ``ros_lockstep_single_process_rtf``: the same as the events one (the default configuration);
* ``ros_lockstep_multi_process_rtf``: one process per node;
* ``ros_lockstep_rtf``: the default configuration (one process, events executor) at the default
  scenario's 100 Hz (the events run above);
* ``ros_cpu_latency_us``: the CPU wake-up latency target the runs held [µs] (``obm rig --cpu-latency``,
  default 0: idle CPUs poll); null where the request was refused (it needs root), with the reason;
* ``ros_lockstep_1khz_rtf``: the same at Ts = 1 ms (``--sampling-period 0.001``, 10 s, PID); null in
  quick mode (a run of its own);
* ``ros_latency_breakdown_us``: where a sample's time goes (``obm_control.graph.latency``, the
  plant's and the controller's per-stage stamps, ``OBM_STAGE_TRACE``): dict per run
  (``lockstep_single_process``: the events run; ``realtime_single_process``: the recorded realtime
  run; ``realtime_multi_process``: the SCHED_FIFO multi-process one) of dicts per stage
  (the stages ``to_controller``, ``controller_parse``, ``law``, ``reply_build``, ``to_plant`` summing
  to ``end_to_end``; the publish calls inside them ``plant_publish``, ``reply_publish``; lockstep also
  ``plant_check``, ``plant_advance``, ``plant_next_sample``, ``cycle``) of {p50, p99, mean} [µs], and
  ``samples``.

Realtime, ``--mode realtime`` beside the host probe (``rt_attribution.one_run``), one process,
default scheduling; the ``ros_realtime_fifo_mp_*`` keys are the same figures for one process per
node with ``--realtime-priority 10`` (SCHED_FIFO; silently the default policy without CAP_SYS_NICE):

* ``ros_realtime_duration_s``: the recorded run's duration [s] (``--realtime-duration``; quick: 5);
* ``ros_realtime_overruns``: sample instants the plant skipped (woke a period or more late);
* ``ros_realtime_overruns_host``: those while the bare-loop probe was stalled too (the host's);
* ``ros_realtime_overruns_rig``: the rest (the rig's own);
* ``ros_realtime_host_probe_stalls``: the probes' own stalls (a period or more late; one probe per CPU,
  summed);
* ``ros_realtime_deadline_misses``: samples whose command arrived after the deadline;
* ``ros_realtime_latency_us``: command latency (dict: p50, p99, max) [µs]; null when no command
  answered its own sample;
* ``ros_realtime_tick_lateness_us``: how late the sampling thread woke (dict: p50, p99, max) [µs]; null
  when no wake-up was measured;
* ``ros_realtime_samples_expected``: samples of the run's duration;
* ``ros_realtime_samples_recorded``: /obm/joint_states messages in the bag;
* ``ros_realtime_clock_offset_us``: final simulated minus wall time [µs];
* ``ros_realtime_watchdog_trips``: watchdog trips;
* ``ros_realtime_rmse``: ē of a 20 s realtime run (the recorded run's own when its duration is the same);
* ``ros_realtime_rmse_over_lockstep``: that over the 20 s lockstep run's (the events run above); null
  when the lockstep ē is 0;
* ``ros_realtime_fifo_mp_duration_s``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_overruns``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_overruns_host``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_overruns_rig``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_host_probe_stalls``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_deadline_misses``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_latency_us``: the same, multi-process, SCHED_FIFO (null likewise);
* ``ros_realtime_fifo_mp_tick_lateness_us``: the same, multi-process, SCHED_FIFO (null likewise);
* ``ros_realtime_fifo_mp_samples_expected``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_samples_recorded``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_clock_offset_us``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_watchdog_trips``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_rmse``: the same, multi-process, SCHED_FIFO;
* ``ros_realtime_fifo_mp_rmse_over_lockstep``: the same, multi-process, SCHED_FIFO (null when the
  lockstep ē is 0).

Realtime at Ts = 1 ms with SMC-RSSI (``--sampling-period 0.001 --controller SMC-RSSI``, one process,
default scheduling, beside the host probe, as long as the recorded run above); null in quick mode:

* ``ros_realtime_1khz_overruns``: sample instants the plant skipped; null in quick mode;
* ``ros_realtime_1khz_overruns_rig``: those that were not the host's (the probe's attribution); null
  in quick mode;
* ``ros_realtime_1khz_latency_us``: command latency (dict: p50, p99, max) [µs]; null in quick mode
  or when no command answered its own sample;
* ``ros_realtime_1khz_samples_expected``: samples of the run; null in quick mode;
* ``ros_realtime_1khz_samples_recorded``: /obm/joint_states messages in the bag; null in quick mode.
"""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from obm_msgs_py.errors import UsageError

from obm_plant.stage_trace import ENV

from .common import all_null, missing_module, quantiles, ros_domain, ros_graph_lock, section_entry

PROG = "obm bench ros"


@contextlib.contextmanager
def stage_trace(directory: Path):
    """``OBM_STAGE_TRACE=directory`` for the rig processes started inside (obm_plant.stage_trace)."""
    old = os.environ.get(ENV)
    os.environ[ENV] = str(directory)
    try:
        yield directory
    finally:
        if old is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = old


def _breakdown(directory: Path, lockstep: bool) -> dict | None:
    """The latency breakdown of a traced run (p50, p99, mean per stage), None without its files."""
    from ..graph.latency import breakdown
    try:
        return breakdown(directory, lockstep=lockstep)
    except (OSError, ValueError):
        return None


def _run(tmp: Path, name: str, *args: str) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=ros_domain(), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    with ros_graph_lock():
        p = subprocess.run([sys.executable, "-m", "obm_control.apps.rig", "--bag", str(tmp / f"{name}.mcap"), "--json", *args],
                           capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"obm rig {' '.join(args)} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    return json.loads(p.stdout)


def bench(realtime_s: float = 60.0, quick: bool = False) -> dict:
    reason = missing_module("rclpy")
    if reason:
        return all_null(__doc__, reason)
    lock_s = "5" if quick else "20"           # the events run: also the lockstep reference of the realtime RMSE
    one = ("--duration", "1") if quick else ()
    lockstep = {"events": ("--duration", lock_s), "single": one,
                "multi": ("--duration", "1" if quick else "2")}      # multi: ~100x slower
    out = {}
    breakdowns = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for ex, extra in lockstep.items():
            if ex == "events":
                with stage_trace(tmp / "trace-lock"):
                    m = _run(tmp, f"lock-{ex}", "--executor", ex, *extra)
                breakdowns["lockstep_single_process"] = _breakdown(tmp / "trace-lock", True)
                lock_rmse = m["rmse"]
                held = m["cpu_latency"]         # "0 us", or "refused: <reason>"
                out["ros_cpu_latency_us"] = int(held.split()[0]) if held.endswith(" us") else None
            else:
                m = _run(tmp, f"lock-{ex}", "--executor", ex, *extra)
            out[f"ros_lockstep_single_process_{ex}_rtf"] = m["real_time_factor"]
        out["ros_lockstep_single_process_rtf"] = out["ros_lockstep_single_process_events_rtf"]
        out["ros_lockstep_rtf"] = out["ros_lockstep_single_process_events_rtf"]
        m = _run(tmp, "lock-mp", "--layout", "multi-process", *one)
        out["ros_lockstep_multi_process_rtf"] = m["real_time_factor"]
        reasons1k = {}
        if quick:
            out["ros_lockstep_1khz_rtf"] = None
            reasons1k["ros_lockstep_1khz_rtf"] = "not measured in quick mode"
        else:
            out["ros_lockstep_1khz_rtf"] = _run(tmp, "lock-1khz", "--sampling-period", "0.001",
                                                "--duration", "10")["real_time_factor"]
        duration = 5.0 if quick else realtime_s
        rt = realtime(tmp, duration, float(lock_s), lockstep_rmse=lock_rmse, trace=tmp / "trace-rt")
        breakdowns["realtime_single_process"] = _breakdown(tmp / "trace-rt", False)
        # the configuration that holds the clock on a loaded machine (docs/rig.md): one process per
        # node, SCHED_FIFO (silently the default policy where CAP_SYS_NICE is missing)
        fifo = realtime(tmp, duration, float(lock_s), "--layout", "multi-process", "--realtime-priority", "10",
                        tag="rt-fifo-mp", lockstep_rmse=lock_rmse, trace=tmp / "trace-rt-mp")
        breakdowns["realtime_multi_process"] = _breakdown(tmp / "trace-rt-mp", False)
        out.update(realtime_1khz(tmp, duration, reasons1k) if not quick else
                   {k: None for k in RT_1KHZ_KEYS})
        if quick:
            reasons1k.update({k: "not measured in quick mode" for k in RT_1KHZ_KEYS})
    rename = lambda k: k.replace("ros_realtime_", "ros_realtime_fifo_mp_")   # noqa: E731
    reasons = {**rt.pop("null_reasons"), **{rename(k): v for k, v in fifo.pop("null_reasons").items()}}
    reasons.update(reasons1k)
    if out.get("ros_cpu_latency_us") is None:
        reasons["ros_cpu_latency_us"] = f"the CPU latency request was {held}"
    out.update(rt)
    out.update({rename(k): v for k, v in fifo.items()})
    out["ros_latency_breakdown_us"] = {k: v for k, v in breakdowns.items() if v} or None
    if out["ros_latency_breakdown_us"] is None:
        reasons["ros_latency_breakdown_us"] = "no run left its stage traces"
    if reasons:
        out["null_reasons"] = reasons
    return out


def realtime(tmp: Path, duration: float = 60.0, rmse_duration: float = 20.0, *extra: str, tag: str = "rt",
             lockstep_rmse: float | None = None, trace: Path | None = None) -> dict:
    """Issue 11's realtime figures: a recorded ``duration`` run (overruns, latency, tick lateness,
    samples expected/recorded, final |sim - wall|) and a ``rmse_duration`` realtime run's RMSE over
    the lockstep run's (PID, default scenario); the recorded run's own RMSE when the durations are
    equal, ``lockstep_rmse`` if given (a lockstep run of ``rmse_duration``). ``extra``: ``obm rig``
    options (e.g. --layout). ``null_reasons``: {key: why it is null}. ``trace``: the recorded run
    leaves its stage stamps there (``OBM_STAGE_TRACE``)."""
    from ..apps.rt_attribution import one_run     # beside the host probe: whose overruns they are
    with ros_graph_lock(), (stage_trace(trace) if trace is not None else contextlib.nullcontext()):
        a = one_run(0, duration, 30, ["--domain-id", ros_domain(), *extra], tmp)
    m = a["metrics"]
    if rmse_duration == duration:
        rt_rmse = a["rmse_deg"]
    else:
        rt_rmse = _run(tmp, f"{tag}-rmse", "--mode", "realtime", "--duration", str(rmse_duration), *extra)["rmse"]
    if lockstep_rmse is None:
        lockstep_rmse = _run(tmp, f"{tag}-lock-rmse", "--duration", str(rmse_duration))["rmse"]
    ratio = rt_rmse / lockstep_rmse if lockstep_rmse > 0 else None
    reasons = {} if ratio is not None else {
        "ros_realtime_rmse_over_lockstep": f"the lockstep RMSE of the {rmse_duration:g} s run is 0"}
    latency = quantiles(m["latency_us"], "ros_realtime_latency_us", reasons,
                        "command latency (no command answered its own sample)")
    lateness = quantiles(m["tick_lateness_us"], "ros_realtime_tick_lateness_us", reasons, "tick lateness")
    return dict(ros_realtime_duration_s=duration, ros_realtime_overruns=a["overruns"],
                ros_realtime_overruns_host=a["overruns_host"], ros_realtime_overruns_rig=a["overruns_rig"],
                ros_realtime_host_probe_stalls=a["probe_stalls"],
                ros_realtime_deadline_misses=m["deadline_misses"], ros_realtime_latency_us=latency,
                ros_realtime_tick_lateness_us=lateness,
                ros_realtime_samples_expected=m["samples_expected"],
                ros_realtime_samples_recorded=m["completeness"]["/obm/joint_states"]["recorded"],
                ros_realtime_clock_offset_us=a["clock_offset_us"], ros_realtime_watchdog_trips=m["watchdog_trips"],
                ros_realtime_rmse=rt_rmse, ros_realtime_rmse_over_lockstep=ratio, null_reasons=reasons)


RT_1KHZ_KEYS = ("ros_realtime_1khz_overruns", "ros_realtime_1khz_overruns_rig", "ros_realtime_1khz_latency_us",
                "ros_realtime_1khz_samples_expected", "ros_realtime_1khz_samples_recorded")


def realtime_1khz(tmp: Path, duration: float, reasons: dict) -> dict:
    """Issue 21's 1 kHz figures: a recorded realtime run at Ts = 1 ms with SMC-RSSI beside the host
    probe (one process, default scheduling)."""
    from ..apps.rt_attribution import one_run
    with ros_graph_lock():
        a = one_run(1, duration, 30, ["--domain-id", ros_domain(), "--sampling-period", "0.001",
                                      "--controller", "SMC-RSSI"], tmp)
    m = a["metrics"]
    return dict(ros_realtime_1khz_overruns=a["overruns"], ros_realtime_1khz_overruns_rig=a["overruns_rig"],
                ros_realtime_1khz_latency_us=quantiles(m["latency_us"], "ros_realtime_1khz_latency_us", reasons,
                                                       "command latency (no command answered its own sample)"),
                ros_realtime_1khz_samples_expected=m["samples_expected"],
                ros_realtime_1khz_samples_recorded=m["completeness"]["/obm/joint_states"]["recorded"])


def _arguments(ap) -> None:
    ap.add_argument("--realtime-duration", type=float, default=60.0, metavar="S",
                    help="length of the recorded realtime run [s] (default 60; quick: 5)")


def _kwargs(args) -> dict:
    if not args.realtime_duration > 0:
        raise UsageError(f"--realtime-duration {args.realtime_duration:g}: must be > 0 s")
    return {"realtime_s": args.realtime_duration}


parser, main = section_entry(PROG, __doc__, bench, _arguments, _kwargs)


if __name__ == "__main__":
    sys.exit(main())
