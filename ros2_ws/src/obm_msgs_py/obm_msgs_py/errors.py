"""The project's expected errors and their one-line report.

Every error a user can cause (a bad flag, a malformed scenario, a missing file) or meet in a run
that cannot complete subclasses :class:`UserError`. The command line reports it as one line,

    obm <verb>: error: <message>

on stderr, with exit status :attr:`UserError.status`: 2 for bad input, 1 for a run that failed.
Anything else is a defect and keeps its traceback under ``OBM_DEBUG=1``.
"""
from __future__ import annotations

import sys


class UserError(Exception):
    """An expected error, reported as one line; exit status 2 (bad input)."""

    status = 2


class UsageError(UserError):
    """A command-line argument that cannot be used (the message names the flag as typed)."""


class RunFailed(UserError):
    """A run that started from valid input and could not complete; exit status 1."""

    status = 1


def expected_errors() -> tuple[type[BaseException], ...]:
    """The exception types reported as one line: :class:`UserError`, the file-system errors a
    path argument raises, and rclpy's parameter errors when rclpy is importable."""
    expected: list[type[BaseException]] = [UserError, FileNotFoundError, FileExistsError, IsADirectoryError,
                                           NotADirectoryError, PermissionError]
    try:
        from rclpy.exceptions import InvalidParameterValueException, ParameterException
        expected += [InvalidParameterValueException, ParameterException]
    except ImportError:      # pragma: no cover - headless use without ROS
        pass
    return tuple(expected)


def status_of(exc: BaseException) -> int:
    """The exit status for an expected error: its ``status``, 2 for the non-project ones."""
    return int(getattr(exc, "status", 2))


def message_of(exc: BaseException) -> str:
    """The first line of the error's text (file errors as ``<path>: <reason>``)."""
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror.lower()}"
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def report(prog: str, exc: BaseException) -> int:
    """Print ``<prog>: error: <message>`` on stderr; return the exit status."""
    print(f"{prog}: error: {message_of(exc)}", file=sys.stderr)
    return status_of(exc)
