"""``obm under-load``: run a command with a CPU burner on every core (the ROS tests must pass under load).

    obm under-load [--burners N] -- COMMAND ...

Starts N busy-loop processes (default: one per core) at the normal priority, runs COMMAND, stops
the burners (also on Ctrl-C) and returns COMMAND's exit status. ``make test-ros-load`` runs the ROS
integration tests this way.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import subprocess
import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm under-load"


def _burn() -> None:          # pragma: no cover - runs in the burner processes
    while True:
        pass


def run(*, command, burners: int | None = None) -> int:
    """COMMAND's exit status, run beside ``burners`` busy loops (default one per core)."""
    if not command:
        raise UsageError("no command given (obm under-load -- COMMAND ...)")
    n = (os.cpu_count() or 2) if burners is None else burners
    if n < 0:
        raise UsageError(f"--burners {n}: must be >= 0")
    procs = [mp.Process(target=_burn, daemon=True) for _ in range(n)]
    for b in procs:
        b.start()
    try:
        return subprocess.call(list(command))
    except KeyboardInterrupt:
        return 130
    finally:
        for b in procs:
            b.terminate()
            b.join()


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--burners", type=int, metavar="N", help="busy-loop processes (default: one per core)")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="the command to run, after --")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    cmd = args.command[1:] if args.command[:1] == ["--"] else args.command
    return run(command=cmd, burners=args.burners)


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
