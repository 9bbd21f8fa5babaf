"""The control-law interface and the registry of laws by name.

A law is an object with ``name``, ``reset(obs, tau0=None)`` and ``step(obs) -> tau``:

* ``step`` returns the unsaturated torque [N m] (length-2 array); :class:`ControllerStep` saturates.
* ``reset`` (re)initialises internal state from the current operating point; with ``tau0`` (the torque
  applied so far) a law that can do so chooses its state so that its first output continues it
  (bumpless switch).

A law the compiled engine (:mod:`obm_control.fast`) can run also has ``compiled_state() ->``
:class:`CompiledLaw` (or None): its kernel family, parameters and a copy of its current state, from
which the engine's kernel continues ``step`` sample by sample with the same arithmetic.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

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


#: ``CompiledLaw.kind`` values: the kernel families of the compiled engine
COMPILED_KINDS = ("pid", "hinf", "hinf_mimo", "smc_rssi", "smc_i", "smc_rssi_implicit")

_NONE1, _NONE2 = np.zeros(0), np.zeros((0, 0))


class CompiledLaw(NamedTuple):
    """What the compiled engine needs of a law (``law.compiled_state()``); unused fields are empty.

    Attributes
    ----------
    kind : str
        One of :data:`COMPILED_KINDS`: PID [5.1]–[5.2], the H∞ law per joint or with one 2×2
        controller ([4.32] + [4.62] + [4.89]), SMC-RSSI [6.3]–[6.19], SMC-I (constant gains), the
        discrete-time SMC-RSSI (docs/smc.md [D1]–[D9]).
    p : ndarray
        Packed nominal parameters of the model-based laws (``RigParams.packed``).
    gains : ndarray
        Per-joint gain rows (2, m): PID (FP, FD, FI); SMC-RSSI ``JointGains.row()``; SMC-I (a, b, k);
        implicit SMC-RSSI ``JointGains.row()`` + (τ_max, reaching mode).
    state : ndarray
        Copy of the law's state vector: PID (e_prev1, e_prev2, ∫e1, ∫e2, started); SMC
        (∫e1, ∫e2, e_prev1, e_prev2, s1, s2[, w_prev1, w_prev2, σ1, σ2]); the 2×2 H∞ controller's x.
    state2 : ndarray
        Copy of the per-joint H∞ controller states x (2, n).
    Ad, Bd, Cd, Dd : ndarray
        Discrete H∞ controller matrices.
    F1, F2 : float
        Linear state-feedback gains [4.62].
    phi : float
        SMC boundary layer φ (0: sgn).
    local : bool
        H∞ attitude-local gravity compensator [4.38].
    """

    kind: str
    p: np.ndarray = _NONE1
    gains: np.ndarray = _NONE2
    state: np.ndarray = _NONE1
    state2: np.ndarray = _NONE2
    Ad: np.ndarray = _NONE2
    Bd: np.ndarray = _NONE2
    Cd: np.ndarray = _NONE2
    Dd: np.ndarray = _NONE2
    F1: float = 0.0
    F2: float = 0.0
    phi: float = 0.0
    local: bool = False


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
