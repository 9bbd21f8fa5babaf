"""What every command shares: an argument parser whose errors are one line, and the wrapper that
turns the project's expected errors (:mod:`obm_msgs_py.errors`) into that line and an exit status."""
from __future__ import annotations

import argparse
import os
import sys

from obm_msgs_py.errors import expected_errors, report


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the project's error style: ``<prog>: error: <message>``, one line, exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def run_main(main, argv=None, prog: str | None = None) -> int:
    """Call ``main(argv)``; an expected error becomes one line on stderr and its exit status
    (2 bad input, 1 failed run); Ctrl-C exits 130, a closed output pipe quietly; argparse's exit
    (``--help``, a bad argument, already reported) its status, so the caller always gets an int."""
    prog = prog or os.path.basename(sys.argv[0] or "obm")
    try:
        return int(main(argv) or 0)
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            return int(exc.code or 0)
        print(f"{prog}: error: {exc.code}", file=sys.stderr)
        return 1
    except expected_errors() as exc:
        if os.environ.get("OBM_DEBUG"):
            raise
        return report(prog, exc)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:              # output piped into e.g. head, which closed early
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
