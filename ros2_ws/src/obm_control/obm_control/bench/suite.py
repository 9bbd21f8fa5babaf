"""``obm bench``: the benchmarks of the project (each figure measured in this one run).

    obm bench [--json] [--quick] [--skip SECTION ...] [--jobs N]

Sections, each run in a fresh process of its own: headless, hinf, estimation, ros, smc, mu, campaign,
live, transport (:mod:`obm_control.bench`: each a ``bench(quick=False) -> dict`` whose docstring lists its keys, and
``obm bench <section>`` alone). ``mu`` takes minutes (``--skip mu``). ``--json`` prints one JSON
object.

``--quick``: the same keys from tiny sizes (short runs, one or two repeats, small batches and
campaigns, one D–K iteration), for tests/test_bench.py; the figures only show that each benchmark
runs, they are not comparable with a full run's. Quick sections run two at a time (``--jobs``,
default 2 with ``--quick``, else 1). Every ROS graph of the benchmarks runs on one domain
(``ROS_DOMAIN_ID`` from the environment, else 90 + pid % 10) with LOCALHOST discovery, one graph at a
time (a lock file per domain, also across ``obm bench`` runs on this machine).

A figure that cannot be measured is null, with its reason under ``null_reasons`` (JSON; printed
beside it otherwise): a section that cannot run here (a module it needs, e.g. rclpy or dask, is
missing) gives null for each of its keys, reason ``cannot run here: module 'X' is missing``; the
keys that can be null otherwise say so in the section's docstring. A section that fails is reported
(``bench_errors``), the others still run, and the exit status is 1. Besides the figures:
``bench_quick`` (bool) and ``bench_section_wall_s`` (wall time per section, including its process
start-up).
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from obm_msgs_py.errors import UsageError

from .common import ros_domain
from ..cli.args import run_main
from ..apps import flags

PROG = "obm bench"
#: section -> module; the order of the output
SECTIONS = {s: f"obm_control.bench.{s}" for s in ("headless", "hinf", "estimation", "ros", "smc", "mu", "campaign", "live",
                                                   "transport")}
QUICK_ORDER = ("ros", "smc", "live", "transport", "campaign", "mu", "hinf", "estimation", "headless")   # the ROS graphs first


def run_section(name: str, quick: bool) -> dict:
    """One section in this process."""
    return importlib.import_module(SECTIONS[name]).bench(quick=quick)


def _section_process(name: str, quick: bool) -> tuple[dict | None, str | None, float]:
    """(figures, error, wall time) of one section run in a fresh process (stderr passes through)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "section.json"
        cmd = [sys.executable, "-m", "obm_control.bench.suite", "--section", name, "--section-out", str(out)]
        env = dict(os.environ, ROS_DOMAIN_ID=ros_domain())        # one domain for every section
        try:                                # its prints go to stderr: stdout is the figures' alone
            sink = sys.stderr.fileno()
        except (AttributeError, OSError, ValueError):
            sink = subprocess.DEVNULL
        t0 = time.perf_counter()
        p = subprocess.run(cmd + (["--quick"] if quick else []), stdout=sink, env=env)
        wall = time.perf_counter() - t0
        if p.returncode != 0 or not out.is_file():
            return None, f"section {name!r} failed (exit status {p.returncode}; its traceback is above)", wall
        return json.loads(out.read_text()), None, wall


def run(*, sections=None, quick: bool = False, jobs: int | None = None) -> dict:
    """Every section of ``sections`` (default all) in a fresh process each, ``jobs`` at a time (default 2
    with ``quick``, else 1); the figures merged, with ``null_reasons``, ``bench_quick``,
    ``bench_section_wall_s`` and ``bench_errors`` (a section that failed)."""
    sections = list(SECTIONS) if sections is None else list(sections)
    jobs = jobs if jobs is not None else (2 if quick else 1)
    results, errors, walls = {}, {}, {}

    def one(name):
        res, err, wall = _section_process(name, quick)
        walls[name] = wall
        if err:
            print(f"note: {err}", file=sys.stderr)
            errors[name] = err
        else:
            results[name] = res

    if jobs <= 1:
        for s in sections:
            one(s)
    else:                                   # ros first: the longest (and mostly waiting for realtime runs)
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            for f in [pool.submit(one, s) for s in sorted(sections, key=QUICK_ORDER.index)]:
                f.result()
    out, reasons = {}, {}
    for s in sections:                      # the output in section order, whatever ran first
        res = dict(results.get(s, {}))
        reasons.update(res.pop("null_reasons", {}) or {})
        out.update(res)
    for k, v in out.items():
        if v is None and k not in reasons:
            reasons[k] = "null without a reason (a defect of the benchmark)"
    out["null_reasons"] = reasons
    out["bench_quick"] = quick
    out["bench_section_wall_s"] = {s: walls[s] for s in sections if s in walls}
    if errors:
        out["bench_errors"] = errors
    return out


def parser():
    ap = flags.parser_for(PROG, __doc__)
    flags.add_json(ap)
    ap.add_argument("--quick", action="store_true", help="the same keys from tiny sizes (seconds, for the tests)")
    ap.add_argument("--skip", nargs="*", default=[], choices=list(SECTIONS), metavar="SECTION",
                    help=f"sections to skip ({', '.join(SECTIONS)})")
    ap.add_argument("--jobs", type=int, help="sections at a time (default: 2 with --quick, else 1)")
    ap.add_argument("--section", choices=list(SECTIONS), help=argparse.SUPPRESS)       # internal: one section
    ap.add_argument("--section-out", type=Path, help=argparse.SUPPRESS)
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: must be >= 1")
    if args.section:
        res = run_section(args.section, args.quick)
        text = json.dumps(res)
        if args.section_out:
            args.section_out.write_text(text)
        else:
            print(text)
        return 0
    out = run(sections=[s for s in SECTIONS if s not in args.skip], quick=args.quick, jobs=args.jobs)
    if args.json:
        print(json.dumps(out))
    else:
        reasons = out["null_reasons"]
        for k, v in out.items():
            if k == "null_reasons":
                continue
            if v is None:
                print(f"{k:40s} null ({reasons.get(k)})")
            else:
                print(f"{k:40s} {v}")
    return 1 if out.get("bench_errors") else 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
