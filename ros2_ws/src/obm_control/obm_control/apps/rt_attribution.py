"""``obm rt attribution``: whose overruns? A realtime rig run beside the host probe, each overrun matched to a host stall.

    obm rt attribution [--runs N] [--duration S] [--probe-priority P] [--json] [-- rig args]

Each run is a fresh ``obm rig --mode realtime`` process (default scenario, recording) with the
plant's per-wake-up trace (``lateness_trace``), and beside it ``obm host jitter`` (a bare
absolute-deadline loop at the rig's period, SCHED_FIFO ``--probe-priority`` where allowed), one per
CPU the rig may run on, each kept on its CPU. A rig overrun (a wake-up a period or more late) whose
late interval overlaps a wake-up of any probe at least min(``HOST_STALL``, Ts) late is the host's: a
bare loop, with no work and top priority, was stalled at the same moment on a CPU the rig runs on, so
no code in the rig could have taken that sample (the sampling thread was there, or the thread whose
interpreter lock it waited for). One probe on a virtual machine of two CPUs mostly runs on the CPU
the rig does not, and the host can stop one virtual CPU and not the other: it missed most of the
stalls of a 1 kHz run (docs/rig.md). The rest of the overruns the rig's clock counted are
the rig's own. The trace is read with the run's own sampling period (at 1 kHz a wake-up 1.5 ms late
skipped an instant). Prints one line (or JSON
object) per run and the min / median / max over the runs. Arguments after ``--`` go to ``obm rig``.
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from obm_msgs_py.errors import RunFailed, UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm rt attribution"
HOST_STALL = 5e-3        # a probe wake-up this late marks a host stall [s]
SUMMARY_KEYS = ("overruns", "overruns_host", "overruns_rig", "latency_p99_us", "tick_lateness_p99_us", "rmse_deg",
                "probe_stalls")


def attribute(trace: np.ndarray, probe_late: list, Ts: float, stall: float = HOST_STALL) -> dict:
    """Split the overruns of a plant trace (rows: wake time [s], lateness [us]) into host and rig.

    Returns the overrun count (sample instants skipped), those overlapping a host stall (a probe
    wake-up at least ``stall`` s late) and the rest.
    """
    stalls = [(t - x * 1e-6, t) for t, x in probe_late if x * 1e-6 >= stall]
    total = host = 0
    for t, late_us in trace:
        skipped = int(np.floor(late_us * 1e-6 / Ts + 1e-9))
        if skipped <= 0:
            continue
        total += skipped
        a, b = t - late_us * 1e-6, t
        if any(a < s1 and s0 < b for s0, s1 in stalls):
            host += skipped
    return {"overruns_in_trace": total, "overruns_host": host, "overruns_rig": total - host}


def merge_probes(probes: list[dict]) -> dict:
    """One probe's figures from the probes of several CPUs (``obm host jitter --cpu``): every late
    wake-up of any of them (in time order), the stalls summed, the lateness of the worst, FIFO if
    all of them were, and per CPU its stalls (``stalls_per_cpu``)."""
    late = sorted((row for p in probes for row in p["late"]), key=lambda row: row[0])
    return {"late": late, "stalls": sum(p["stalls"] for p in probes),
            "lateness_us": max((p["lateness_us"] for p in probes), key=lambda x: x["max"]),
            "sched_fifo": all(p["sched_fifo"] for p in probes),
            "stalls_per_cpu": {str(p.get("cpu")): p["stalls"] for p in probes}}


def _sampling_period(rig_args) -> float:
    """Ts [s] of the scenario the rig's arguments run (its file and ``--sampling-period``), parsed as
    ``obm rig`` parses them."""
    from . import flags
    from .rig import parser
    return float(flags.load_scenario_from_args(parser().parse_args(list(rig_args))).Ts)


def one_run(i: int, duration: float, probe_priority: int, rig_args: list, tmp: Path) -> dict:
    """One realtime rig run (a fresh process) beside the host probe; its figures and attribution."""
    import yaml

    from obm_plant.paths import config_dir
    params = yaml.safe_load((config_dir() / "nodes" / "rig.yaml").read_text())
    trace = tmp / f"trace{i}.npy"
    params.setdefault("plant_node", {}).setdefault("ros__parameters", {})["lateness_trace"] = str(trace)
    pfile = tmp / f"params{i}.yaml"
    pfile.write_text(yaml.safe_dump(params))
    ts = _sampling_period(rig_args)      # the probe ticks at the rig's period: at 1 kHz a 2 ms stall is the host's
    outs = {c: tmp / f"probe{i}-cpu{c}.json" for c in sorted(os.sched_getaffinity(0))}
    probes = [subprocess.Popen([sys.executable, "-m", "obm_control.apps.host_jitter", "--duration", str(duration + 12),
                                "--period", repr(ts), "--priority", str(probe_priority), "--cpu", str(c),
                                "--out", str(out)], stdout=subprocess.DEVNULL) for c, out in outs.items()]
    try:
        rig = subprocess.run([sys.executable, "-m", "obm_control.apps.rig", "--mode", "realtime", "--duration",
                              str(duration), "--json", "--bag", str(tmp / f"run{i}.mcap"), "--params", str(pfile),
                              *rig_args], capture_output=True, text=True, check=False)
    finally:
        for probe in probes:
            probe.wait()
    if rig.returncode != 0:
        raise RunFailed(f"obm rig failed ({rig.returncode}): {(rig.stderr.strip().splitlines() or [''])[-1]}")
    m = json.loads(rig.stdout)
    p = merge_probes([json.loads(out.read_text()) for out in outs.values()])
    Ts = float(m["sampling_period"])                 # the run's own Ts (1 kHz too)
    a = attribute(np.load(trace), p["late"], Ts, stall=min(HOST_STALL, Ts))
    # the rig's own: every overrun its clock counted that no host stall explains (one the trace does
    # not show is the rig's, not nobody's)
    a["overruns_rig"] = max(0, int(m["overruns"]) - a["overruns_host"])
    comp = m["completeness"]["/obm/ground_truth"]
    (tmp / f"run{i}.mcap").unlink(missing_ok=True)
    return {"overruns": m["overruns"], **a, "samples_recorded": comp["recorded"], "samples_expected": comp["expected"],
            "latency_p99_us": m["latency_us"]["p99"], "tick_lateness_p99_us": m["tick_lateness_us"]["p99"],
            "clock_offset_us": m["clock_offset_us"], "rmse_deg": m["rmse"],
            "probe_stalls": p["stalls"], "probe_stalls_per_cpu": p["stalls_per_cpu"],
            "probe_max_ms": p["lateness_us"]["max"] / 1e3, "probe_fifo": p["sched_fifo"],
            "metrics": {k: m[k] for k in ("latency_us", "tick_lateness_us", "deadline_misses", "watchdog_trips",
                                          "samples_expected", "completeness")}}


def run(*, runs: int = 3, duration: float = 60.0, probe_priority: int = 30, rig_args=(), on_run=None) -> dict:
    """``runs`` attributed runs: {"runs": [...], "min_median_max": {key: [min, median, max]}};
    ``on_run(i, row)`` is called after each."""
    if runs < 1:
        raise UsageError(f"--runs {runs}: must be >= 1")
    if not duration > 0:
        raise UsageError(f"--duration {duration:g}: must be > 0 s")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            rows.append(one_run(i, duration, probe_priority, list(rig_args), Path(tmp)))
            if on_run is not None:
                on_run(i, rows[-1])
    summary = {k: [min(r[k] for r in rows), statistics.median(r[k] for r in rows), max(r[k] for r in rows)]
               for k in SUMMARY_KEYS}
    return {"runs": rows, "min_median_max": summary}


def format_run(i: int, r: dict) -> str:
    return (f"run {i + 1}: overruns {r['overruns']} (host {r['overruns_host']}, rig {r['overruns_rig']}), "
            f"samples {r['samples_recorded']}/{r['samples_expected']}, latency p99 {r['latency_p99_us']:.0f} us, "
            f"tick p99 {r['tick_lateness_p99_us']:.0f} us, |sim-wall| {abs(r['clock_offset_us']):.0f} us, "
            f"rmse {r['rmse_deg']:.4f} deg; probe: {r['probe_stalls']} stalls, max {r['probe_max_ms']:.1f} ms")


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--runs", type=int, default=3, help="fresh rig runs (default 3)")
    ap.add_argument("--duration", type=float, default=60.0, metavar="S", help="length of each run [s] (default 60)")
    ap.add_argument("--probe-priority", type=int, default=30, metavar="P",
                    help="SCHED_FIFO priority of the probe (0: none; default 30)")
    flags.add_json(ap)
    return ap


def _main(argv) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    rig_args = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    args = parser().parse_args(argv)
    res = run(runs=args.runs, duration=args.duration, probe_priority=args.probe_priority, rig_args=rig_args,
              on_run=None if args.json else (lambda i, r: print(format_run(i, r), flush=True)))
    if args.json:
        print(json.dumps(res))
    else:
        for k, (lo, med, hi) in res["min_median_max"].items():
            print(f"{k:22s} min {lo:.4g}  median {med:.4g}  max {hi:.4g}")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
