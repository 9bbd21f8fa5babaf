"""The control-law interface and the registry of laws by name.

A law is an object with ``name``, ``reset(obs, tau0=None)`` and ``step(obs) -> tau``:

* ``step`` returns the unsaturated torque [N m] (length-2 array); :class:`ControllerStep` saturates.
* ``reset`` (re)initialises internal state from the current operating point; with ``tau0`` (the torque
  applied so far) a law that can do so chooses its state so that its first output continues it
  (bumpless switch).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from obm_msgs_py.errors import UserError

from obm_plant.scenario import ScenarioError, controller_options


class LawError(UserError, ValueError):
    """Unknown law name or an unusable law configuration (message names the allowed values)."""


@dataclass
class Observation:
    """What the controller knows at sample t (all from measurements, never the true state).

    Attributes
    ----------
    t : float
        Sample time [s].
    q, dq : ndarray
        Encoder joint angles [rad] and their backward-difference velocities [rad/s].
    qb, dqb : float
        Base angle [rad] and rate [rad/s] (encoder + difference, or the estimator's).
    r, dr, ddr : ndarray
        Joint references and derivatives ([rad], [rad/s], [rad/s²]).
    e : ndarray
        r − q [rad].
    Ts : float
        Sampling period [s].
    problem : str
        'attitude_local' | 'attitude_global' | 'position_global'.
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    qb: float
    dqb: float
    r: np.ndarray
    dr: np.ndarray
    ddr: np.ndarray
    e: np.ndarray
    Ts: float
    problem: str


_REGISTRY: dict[str, object] = {}


def register_law(name: str, factory) -> None:
    """Register ``factory(name, scenario, params) -> law``. A name ending in '*' matches a prefix."""
    _REGISTRY[name] = factory


def law_names() -> list[str]:
    return sorted(_REGISTRY)


def law_options(name: str, scenario):
    """The validated options of law ``name`` (a model of :mod:`obm_plant.schema`): the scenario's
    controller block when it names this law, else the law's defaults. :class:`LawError` (one line)
    for a bad block."""
    block = getattr(scenario, "controller", None) if scenario is not None else None
    if not isinstance(block, dict) or block.get("name") != name:
        block = {"name": name}
    try:
        return controller_options(block)
    except ScenarioError as exc:
        raise LawError(str(exc)) from None


def make_law(name: str, scenario, params):
    """Instantiate the law called ``name`` for a scenario with nominal parameters ``params``."""
    factory = _REGISTRY.get(name)
    if factory is None:
        for key, fac in _REGISTRY.items():
            if key.endswith("*") and name.startswith(key[:-1]):
                factory = fac
                break
    if factory is None:
        raise LawError(f"controller {name!r} is unknown; allowed: {', '.join(law_names())}")
    return factory(name, scenario, params)
