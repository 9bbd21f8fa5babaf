"""Scenario files (OBM_SPEC §4–§10): problem, base motion, payload, sensors, sampling, perturbation,
estimator, controller.

A scenario is a YAML mapping; see ``config/scenarios/default.yaml`` for every key with comments.
:func:`load_scenario` is THE loader (the runner, the three nodes, campaigns and scripts call it): it
reads a file (or takes a mapping), applies the command-line overrides and validates every block
against :mod:`obm_plant.schema`, including the controller's name and the law's options and the
estimator's window against Ts; any problem is one :class:`ScenarioError` line naming the full key
path and the allowed values. :func:`controller_options` validates a controller block on its own
(the laws of ``obm_control.laws`` build themselves from it).
"""
from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from obm_msgs_py.validation import FileFormatError, StrictModel, load_structured_text, read_text, validate

from .paths import config_dir, resolve_config_file
from .schema import (BASE_SOURCES, LAW_NAMES, PROBLEMS, ControllerBlock,  # noqa: F401  (PROBLEMS, BASE_SOURCES
                     ScenarioFile)                                      # re-exported)
from obm_msgs_py.errors import UserError

DEFAULT_ONSET = {"attitude_local": 4.0, "attitude_global": 4.0, "position_global": 10.0}   # §4
TOP_KEYS = tuple(ScenarioFile.model_fields)


class ScenarioError(UserError, ValueError):
    """A malformed or incomplete scenario (the message names the key and the allowed values)."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Angles in the file are in degrees where the key says so; here SI."""

    name: str
    problem: str
    duration: float = 20.0
    Ts: float = 0.01
    payload_width_mm: float = 5.0
    oscillation: dict = field(default_factory=lambda: {"model": "double", "seed": 0})
    encoder_resolution_deg: float = 0.18
    base_encoder_resolution_deg: float | None = None   # None: the joints' encoder_resolution_deg
    gyro: dict = field(default_factory=dict)
    controller: dict = field(default_factory=lambda: {"name": "PID"})
    base_source: str = "encoder"
    estimator: dict = field(default_factory=dict)
    substeps: int = 2
    perturbation: dict = field(default_factory=dict)   # encoder offsets, initial state (only the keys set)
    torque_limit_scale: float = 1.0
    rmse_window: tuple | None = None   # [t0, t1] s of the steady-state RMSE (None: the metric's default)
    rig: dict = field(default_factory=dict)   # the rig block as given ({} : profile ideal), obm_plant.lab
    reference: dict = field(default_factory=dict)   # {} : the problem's steps; else a multisine (schema)
    base_filter: dict = field(default_factory=dict)   # {} : none; {model: resonator} (obm_control.base_filter)
    description: str = ""
    source: str = ""            # YAML text the scenario was read from (recorded into bags)

    @property
    def onset(self) -> float:
        return float(self.oscillation.get("onset", DEFAULT_ONSET[self.problem]))

    @property
    def encoder_res(self) -> float:
        """The joint encoders' quantum [rad] (and the base encoder's unless it has its own)."""
        return math.radians(self.encoder_resolution_deg)

    @property
    def base_encoder_res(self) -> float:
        """The base encoder's quantum [rad]."""
        b = self.base_encoder_resolution_deg
        return self.encoder_res if b is None else math.radians(b)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.Ts))

    @property
    def encoder_offsets(self) -> tuple:
        """Zero offsets [rad] of the encoders in reading order (qb, q1, q2)."""
        p = self.perturbation
        o1, o2 = p.get("encoder_offset_rad", (0.0, 0.0))
        return float(p.get("base_encoder_offset_rad", 0.0)), float(o1), float(o2)

    @property
    def q0(self) -> tuple:
        """Initial joint angles [rad] (q1, q2)."""
        a, b = self.perturbation.get("q0_rad", (0.0, 0.0))
        return float(a), float(b)

    @property
    def rig_profile(self) -> str:
        """'ideal' (today's rig) or 'lab' (:mod:`obm_plant.lab`)."""
        return str(self.rig.get("profile", "ideal"))

    @property
    def gyro_sigma(self) -> float:
        return math.radians(float(self.gyro.get("sigma_deg_s", 8.0)))

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {"name": self.name, "problem": self.problem, "duration": self.duration, "Ts": self.Ts,
                "payload_width_mm": self.payload_width_mm, "oscillation": dict(self.oscillation),
                "sensors": {"encoder_resolution_deg": self.encoder_resolution_deg, "gyro": dict(self.gyro),
                            **({"base_encoder_resolution_deg": self.base_encoder_resolution_deg}
                               if self.base_encoder_resolution_deg is not None else {})},
                "controller": dict(self.controller), "base_source": self.base_source,
                "estimator": dict(self.estimator), "integrator": {"substeps": self.substeps},
                "torque_limit_scale": self.torque_limit_scale,
                **({"perturbation": dict(self.perturbation)} if self.perturbation else {}),
                **({"rmse_window": list(self.rmse_window)} if self.rmse_window is not None else {}),
                **({"rig": dict(self.rig)} if self.rig else {}),
                **({"reference": dict(self.reference)} if self.reference else {}),
                **({"base_filter": dict(self.base_filter)} if self.base_filter else {})}


def _scenario(f: ScenarioFile, name: str, source: str) -> Scenario:
    """The :class:`Scenario` of a validated file."""
    osc = f.oscillation.model_dump(exclude_unset=True)
    osc.setdefault("seed", f.oscillation.seed)
    return Scenario(
        name=f.name if f.name is not None else str(name),
        problem=f.problem,
        duration=f.duration,
        Ts=f.Ts,
        payload_width_mm=f.payload_width_mm,
        oscillation=osc,
        encoder_resolution_deg=f.sensors.encoder_resolution_deg,
        base_encoder_resolution_deg=f.sensors.base_encoder_resolution_deg,
        gyro=f.sensors.gyro.model_dump(exclude_unset=True),
        controller=f.controller.model_dump(exclude_unset=True),
        base_source=f.base_source,
        estimator=f.estimator.model_dump(exclude_unset=True),
        substeps=f.integrator.substeps,
        perturbation=f.perturbation.model_dump(exclude_unset=True),
        torque_limit_scale=f.torque_limit_scale,
        rmse_window=tuple(f.rmse_window) if f.rmse_window is not None else None,
        rig=f.rig.model_dump(exclude_none=True) if "rig" in f.model_fields_set else {},
        reference=f.reference.model_dump() if f.reference is not None else {},
        base_filter=f.base_filter.model_dump() if f.base_filter is not None else {},
        description=f.description,
        source=source,
    )


def resolve_scenario_path(spec: str | Path | None) -> Path:
    """A scenario file path from a path or a bare name under ``config/scenarios/`` (None: default)."""
    if spec is None:
        return config_dir() / "scenarios" / "default.yaml"
    return resolve_config_file(spec, "scenarios", "scenario", ScenarioError)


def _read(spec) -> tuple[object, str, str]:
    """(parsed mapping, name, text) of a scenario file."""
    path = resolve_scenario_path(spec)
    try:
        text = read_text(path, "scenario file")
        data = load_structured_text(text, f"scenario file {path}")
    except FileFormatError as exc:
        raise ScenarioError(str(exc)) from None
    return data, path.stem, text


def _controller_block(block) -> dict:
    """A controller block as a mapping (``controller: K22`` is ``{name: K22}``; absent: the default)."""
    if block is None:
        return {"name": "PID"}
    return {"name": block} if isinstance(block, str) else block


def load_scenario(spec: str | Path | Mapping | None = None, *, source: str | None = None,
                  controller: str | None = None, payload_width_mm: float | None = None,
                  resolution_deg: float | None = None, duration: float | None = None,
                  base_source: str | None = None, Ts: float | None = None,
                  torque_limit_scale: float | None = None, rig_profile: str | None = None,
                  base_resolution_deg: float | None = None, base_filter: str | None = None) -> Scenario:
    """Read a scenario, apply the overrides and validate every block.

    Parameters
    ----------
    spec : path, str, mapping or None
        A scenario file (path, or a name under ``config/scenarios/``), None for the embedded default,
        or an already parsed mapping (a bag's record, a campaign cell).
    source : str, optional
        The text recorded as the scenario's source (default: the file's text; '' for a mapping).
    controller, payload_width_mm, resolution_deg, duration, base_source, Ts, torque_limit_scale
        Overrides of the scenario keys ``controller.name`` (a law other than the file's replaces the
        whole controller block), ``payload_width_mm``, ``sensors.encoder_resolution_deg``,
        ``duration``, ``base_source``, ``Ts`` and ``torque_limit_scale``; None keeps the file's.
    rig_profile : {"ideal", "lab"}, optional
        Override of ``rig.profile`` (``ideal`` drops the file's ``rig.effects``; ``lab`` keeps them).
    base_resolution_deg : float, optional
        Override of ``sensors.base_encoder_resolution_deg`` (the base encoder's own quantum).
    base_filter : {"none", "resonator"}, optional
        Override of the ``base_filter`` block (``none`` drops it; ``resonator``: ``{model: resonator}``).

    Raises
    ------
    ScenarioError
        One line naming the key path and the allowed values.
    """
    if spec is None or isinstance(spec, (str, os.PathLike)):
        data, name, text = _read(spec)
    else:                                            # parsed data (anything but a mapping is reported)
        data, name, text = spec, "scenario", ""
    if controller is not None and controller not in LAW_NAMES:
        raise ScenarioError(f"controller {controller!r} is unknown; allowed: {', '.join(LAW_NAMES)}")
    if isinstance(data, Mapping):
        data = dict(data)
        if controller is not None:
            block = _controller_block(data.get("controller"))
            same = isinstance(block, dict) and block.get("name") == controller
            data["controller"] = dict(block) if same else {"name": controller}
        for key, value in (("encoder_resolution_deg", resolution_deg), ("base_encoder_resolution_deg",
                                                                        base_resolution_deg)):
            sensors = data.get("sensors")
            if value is not None and (sensors is None or isinstance(sensors, dict)):
                data["sensors"] = {**(sensors or {}), key: value}
        for key, value in (("payload_width_mm", payload_width_mm), ("duration", duration),
                           ("base_source", base_source), ("Ts", Ts), ("torque_limit_scale", torque_limit_scale)):
            if value is not None:
                data[key] = value
        if base_filter == "none":
            data.pop("base_filter", None)
        elif base_filter is not None:
            data["base_filter"] = {"model": base_filter}
        if rig_profile is not None:
            rig = data.get("rig")
            rig = dict(rig) if isinstance(rig, Mapping) and rig_profile != "ideal" else {}
            data["rig"] = {**rig, "profile": rig_profile}
    f = validate(ScenarioFile, data, "scenario", ScenarioError)
    return _scenario(f, name, text if source is None else source)


class _Controller(StrictModel):
    controller: ControllerBlock


def controller_options(block):
    """The validated options of a controller block (a mapping or a law name): a
    :class:`~obm_plant.schema.PIDController`, :class:`~obm_plant.schema.HinfController` or
    :class:`~obm_plant.schema.SMCController`; :class:`ScenarioError` (one line) otherwise."""
    return validate(_Controller, {"controller": _controller_block(block)}, "scenario", ScenarioError).controller
