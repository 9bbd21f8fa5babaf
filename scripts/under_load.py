#!/usr/bin/env python3
"""Run a command with a CPU burner on every core (issue 11: the ROS tests must pass under load).

    scripts/under_load.py [--burners N] -- COMMAND ...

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


def _burn() -> None:          # pragma: no cover - runs in the burner processes
    while True:
        pass


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--burners", type=int, default=os.cpu_count() or 2)
    ap.add_argument("command", nargs=argparse.REMAINDER)
    args = ap.parse_args(argv)
    cmd = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not cmd:
        print("error: no command given (scripts/under_load.py -- COMMAND ...)", file=sys.stderr)
        return 2
    burners = [mp.Process(target=_burn, daemon=True) for _ in range(max(0, args.burners))]
    for b in burners:
        b.start()
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 130
    finally:
        for b in burners:
            b.terminate()
            b.join()


if __name__ == "__main__":
    sys.exit(main())
