"""Scenario files (OBM_SPEC §4–§6): problem, base motion, payload, sensors, sampling, controller.

A scenario is a YAML mapping; see ``config/scenarios/default.yaml`` for every key with comments.
:func:`parse_scenario` validates every block against the schema of :mod:`obm_plant.schema` and
fails with one :class:`ScenarioError` line naming the full key path and the allowed values. The
controller name and the law's own options are checked by the law registry, the estimator's
cross-checks (window against Ts) by obm_estimation (``obm_control.scenario.load_scenario`` does both).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from obm_msgs_py.validation import FileFormatError, load_structured_text, read_text, validate

from .paths import config_dir, resolve_config_file
from .schema import BASE_SOURCES, PROBLEMS, ScenarioFile  # noqa: F401  (PROBLEMS, BASE_SOURCES re-exported)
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
    gyro: dict = field(default_factory=dict)
    controller: dict = field(default_factory=lambda: {"name": "PID"})
    base_source: str = "encoder"
    estimator: dict = field(default_factory=dict)
    substeps: int = 2
    perturbation: dict = field(default_factory=dict)   # encoder offsets, initial state (only the keys set)
    torque_limit_scale: float = 1.0
    rmse_window: tuple | None = None   # [t0, t1] s of the steady-state RMSE (None: the metric's default)
    description: str = ""
    source: str = ""            # YAML text the scenario was read from (recorded into bags)

    @property
    def onset(self) -> float:
        return float(self.oscillation.get("onset", DEFAULT_ONSET[self.problem]))

    @property
    def encoder_res(self) -> float:
        return math.radians(self.encoder_resolution_deg)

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
    def gyro_sigma(self) -> float:
        return math.radians(float(self.gyro.get("sigma_deg_s", 8.0)))

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {"name": self.name, "problem": self.problem, "duration": self.duration, "Ts": self.Ts,
                "payload_width_mm": self.payload_width_mm, "oscillation": dict(self.oscillation),
                "sensors": {"encoder_resolution_deg": self.encoder_resolution_deg, "gyro": dict(self.gyro)},
                "controller": dict(self.controller), "base_source": self.base_source,
                "estimator": dict(self.estimator), "integrator": {"substeps": self.substeps},
                "torque_limit_scale": self.torque_limit_scale,
                **({"perturbation": dict(self.perturbation)} if self.perturbation else {}),
                **({"rmse_window": list(self.rmse_window)} if self.rmse_window is not None else {})}


def parse_scenario(data, name: str = "scenario", source: str = "") -> Scenario:
    """Validate a scenario mapping against :class:`obm_plant.schema.ScenarioFile` (every block) and
    return a :class:`Scenario`; any problem raises one :class:`ScenarioError` line."""
    f = validate(ScenarioFile, data, "scenario", ScenarioError)
    osc = f.oscillation.model_dump(exclude_unset=True)
    osc.setdefault("seed", f.oscillation.seed)
    controller = f.controller.model_dump(exclude_unset=True)
    return Scenario(
        name=f.name if f.name is not None else str(name),
        problem=f.problem,
        duration=f.duration,
        Ts=f.Ts,
        payload_width_mm=f.payload_width_mm,
        oscillation=osc,
        encoder_resolution_deg=f.sensors.encoder_resolution_deg,
        gyro=f.sensors.gyro.model_dump(exclude_unset=True),
        controller=controller,
        base_source=f.base_source,
        estimator=f.estimator.model_dump(exclude_unset=True),
        substeps=f.integrator.substeps,
        perturbation=f.perturbation.model_dump(exclude_unset=True),
        torque_limit_scale=f.torque_limit_scale,
        rmse_window=tuple(f.rmse_window) if f.rmse_window is not None else None,
        description=f.description,
        source=source,
    )


def resolve_scenario_path(spec: str | Path | None) -> Path:
    """A scenario file path from a path or a bare name under ``config/scenarios/`` (None: default)."""
    if spec is None:
        return config_dir() / "scenarios" / "default.yaml"
    return resolve_config_file(spec, "scenarios", "scenario", ScenarioError)


def read_scenario(spec: str | Path | None = None) -> Scenario:
    """Read and validate a scenario file (path or name; None = the embedded default)."""
    path = resolve_scenario_path(spec)
    try:
        text = read_text(path, "scenario file")
        data = load_structured_text(text, f"scenario file {path}")
    except FileFormatError as exc:
        raise ScenarioError(str(exc)) from None
    return parse_scenario(data, name=path.stem, source=text)
