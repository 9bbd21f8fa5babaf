"""The `obm` command (`obm_control.cli.main`) and the command-line plumbing the scripts share:
clear one-line errors instead of tracebacks, JSON output of numpy values."""
from __future__ import annotations

import json
import sys

import numpy as np


class CliError(Exception):
    """An error to report to the user as one line (exit status 2)."""


def expected_errors() -> tuple[type[BaseException], ...]:
    """The exceptions that are the user's input errors (reported in one line, exit status 2)."""
    from obm_plant.params import ParamError
    from obm_plant.scenario import ScenarioError

    from ..laws import LawError
    from ..runner import SimulationError
    from obm_msgs_py.bag.reader import BagFileError
    from obm_msgs_py.validation import FileFormatError

    from ..baglog import BagError
    from ..campaign.spec import CampaignError
    from ..design.designfile import DesignFileError
    expected = [CliError, ScenarioError, LawError, ParamError, SimulationError, FileNotFoundError, FileExistsError,
                FileFormatError, DesignFileError, BagFileError, BagError, CampaignError]
    try:
        from obm_msgs_py.nodeutil import ParameterFileError
        from rclpy.exceptions import InvalidParameterValueException, ParameterException
        expected += [ParameterFileError, InvalidParameterValueException, ParameterException]
    except ImportError:      # pragma: no cover - headless use without ROS
        pass
    return tuple(expected)


def run_main(main, argv=None) -> int:
    """Call ``main(argv)``; expected errors become ``error: …`` on stderr and exit status 2."""
    expected = expected_errors()
    try:
        return main(argv) or 0
    except expected as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:              # output piped into e.g. head, which closed early
        sys.stderr.close()
        return 0


def to_jsonable(obj):
    """Convert numpy scalars/arrays (and complex numbers as [re, im]) for ``json.dumps``."""
    if isinstance(obj, dict):
        return {k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [float(obj.real), float(obj.imag)]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def dumps(obj) -> str:
    return json.dumps(to_jsonable(obj))
