"""``obm host jitter``: how late can a wake-up be on this machine, with no rig at all?

    obm host jitter [--duration S] [--period S] [--priority P] [--cpu N] [--json] [--out FILE]

A bare loop sleeping to absolute deadlines (the plant's ``realtime.sleep_until``: clock_nanosleep,
CLOCK_MONOTONIC, TIMER_ABSTIME) with no work, no ROS and, with ``--priority``, SCHED_FIFO. Every
wake-up later than 1 ms is listed with its time.monotonic(); ``stalls`` are wake-ups a whole period
or more late (the sample instants a rig on this machine would skip however good its code). ``--cpu N``
keeps the loop on CPU N: on a virtual machine the host can stop one virtual CPU and not another, and
a loop sees only the stalls of the CPU it runs on.
Run it alone to see the machine, or beside a realtime run (``obm rt attribution``) to tell the
rig's own overruns from the host's.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm host jitter"
LATE = 1e-3         # a wake-up later than this is listed [s]


def probe(duration: float, period: float = 0.01, priority: int = 0, cpu: int | None = None) -> dict:
    """Run the loop (on CPU ``cpu`` if given); returns the lateness percentiles [us], the late
    wake-ups and the stall count."""
    from obm_plant.realtime import sleep_until
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    fifo = False
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            fifo = True
        except (PermissionError, OSError):
            pass
    n = int(round(duration / period))
    late, listed = [0.0] * n, []
    t0 = time.monotonic() + 0.05
    for k in range(n):
        deadline = t0 + (k + 1) * period
        sleep_until(deadline)
        now = time.monotonic()
        late[k] = now - deadline
        if late[k] > LATE:
            listed.append((now, late[k]))
    s = sorted(late)
    return {"duration_s": duration, "period_s": period, "sched_fifo": fifo, "cpu": cpu, "wakeups": n,
            "lateness_us": {"p50": s[n // 2] * 1e6, "p99": s[min(n - 1, int(0.99 * n))] * 1e6, "max": s[-1] * 1e6},
            "stalls": sum(1 for _, x in listed if x >= period),
            "periods_lost": sum(int(math.floor(x / period)) for _, x in listed),
            "late": [[round(t, 6), round(x * 1e6, 1)] for t, x in listed]}


def run(*, duration: float = 60.0, period: float = 0.01, priority: int = 0, cpu: int | None = None) -> dict:
    """:func:`probe` with checked arguments."""
    if not duration > 0 or not period > 0 or duration < period:
        raise UsageError(f"--duration {duration:g} / --period {period:g}: must be positive, the duration at least "
                         "one period")
    if priority < 0:
        raise UsageError(f"--priority {priority}: must be >= 0")
    if cpu is not None and cpu not in os.sched_getaffinity(0):
        raise UsageError(f"--cpu {cpu}: allowed: {', '.join(str(c) for c in sorted(os.sched_getaffinity(0)))}")
    return probe(duration, period, priority, cpu)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--duration", type=float, default=60.0, metavar="S", help="seconds (default 60)")
    ap.add_argument("--period", type=float, default=0.01, metavar="S", help="loop period [s] (default 0.01, the rig's Ts)")
    ap.add_argument("--priority", type=int, default=0, metavar="P", help="SCHED_FIFO priority (0: default policy)")
    ap.add_argument("--cpu", type=int, metavar="N", help="keep the loop on CPU N (default: wherever it is scheduled)")
    flags.add_json(ap)
    ap.add_argument("--out", metavar="FILE", help="also write the JSON object to this file")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    r = run(duration=args.duration, period=args.period, priority=args.priority, cpu=args.cpu)
    text = json.dumps(r)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    if args.json:
        print(text)
    else:
        lat = r["lateness_us"]
        print(f"{r['wakeups']} wake-ups at {1 / args.period:g} Hz ({'SCHED_FIFO' if r['sched_fifo'] else 'default policy'}): "
              f"lateness p50 {lat['p50']:.0f} us, p99 {lat['p99']:.0f} us, max {lat['max'] / 1e3:.1f} ms; "
              f"{r['stalls']} stalls of a period or more ({r['periods_lost']} periods)")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
