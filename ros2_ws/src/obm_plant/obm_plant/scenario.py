"""Scenario files (OBM_SPEC §4–§6): problem, base motion, payload, sensors, sampling, controller.

A scenario is a YAML mapping; see ``config/scenarios/default.yaml`` for every key with comments.
:func:`parse_scenario` validates it and fails with one :class:`ScenarioError` naming the key and
the allowed values. The plant-side keys are checked here; the ``controller`` and ``estimator``
blocks are checked by their owners (``obm_control.scenario.load_scenario`` does both).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .oscillation import OSCILLATION_MODELS
from .paths import config_dir

PROBLEMS = ("attitude_local", "attitude_global", "position_global")
BASE_SOURCES = ("encoder", "estimator")
DEFAULT_ONSET = {"attitude_local": 4.0, "attitude_global": 4.0, "position_global": 10.0}   # §4
TOP_KEYS = ("name", "description", "problem", "duration", "Ts", "payload_width_mm", "oscillation", "sensors",
            "controller", "base_source", "estimator", "integrator", "torque_limit_scale", "rmse_window")


class ScenarioError(ValueError):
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
    torque_limit_scale: float = 1.0
    description: str = ""
    source: str = ""            # YAML text the scenario was read from (recorded into bags)
    rmse_window: tuple | None = None   # (t0, t1) [s]: extra metric over this window (None: none)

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
                **({"rmse_window": list(self.rmse_window)} if self.rmse_window is not None else {})}


def _num(d: dict, key: str, where: str, default=None, *, positive=False, lo=None, hi=None, integer=False):
    val = d.get(key, default)
    name = f"{where}{key}"
    if val is None:
        raise ScenarioError(f"scenario key '{name}' is missing")
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise ScenarioError(f"scenario key '{name}' = {val!r} must be a finite number")
    if integer and int(val) != val:
        raise ScenarioError(f"scenario key '{name}' = {val!r} must be an integer")
    if positive and val <= 0:
        raise ScenarioError(f"scenario key '{name}' = {val!r} must be positive")
    if (lo is not None and val < lo) or (hi is not None and val > hi):
        raise ScenarioError(f"scenario key '{name}' = {val!r} is outside the allowed range {lo:g}–{hi:g}")
    return int(val) if integer else float(val)


def _block(d: dict, key: str, allowed: tuple | None = None) -> dict:
    val = d.get(key) or {}
    if not isinstance(val, dict):
        raise ScenarioError(f"scenario key '{key}' must be a mapping, got {type(val).__name__}")
    if allowed is not None:
        for k in val:
            if k not in allowed:
                raise ScenarioError(f"scenario key '{key}.{k}' is unknown; allowed: {', '.join(allowed)}")
    return dict(val)


def parse_scenario(data, name: str = "scenario", source: str = "") -> Scenario:
    """Validate a scenario mapping (plant-side keys) and return a :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario '{name}' must be a YAML mapping, got {type(data).__name__}")
    for k in data:
        if k not in TOP_KEYS:
            raise ScenarioError(f"scenario key '{k}' is unknown; allowed: {', '.join(TOP_KEYS)}")
    problem = data.get("problem")
    if problem is None:
        raise ScenarioError(f"scenario key 'problem' is missing; allowed: {', '.join(PROBLEMS)}")
    if problem not in PROBLEMS:
        raise ScenarioError(f"scenario key 'problem' = {problem!r} is unknown; allowed: {', '.join(PROBLEMS)}")
    osc = _block(data, "oscillation")
    model = osc.get("model")
    if model not in OSCILLATION_MODELS:
        raise ScenarioError(f"scenario key 'oscillation.model' = {model!r} is unknown; "
                            f"allowed: {', '.join(OSCILLATION_MODELS)}")
    osc["seed"] = _num(osc, "seed", "oscillation.", 0, integer=True, lo=0, hi=2**32 - 1)
    if "onset" in osc:
        osc["onset"] = _num(osc, "onset", "oscillation.", lo=0.0, hi=1e6)
    sensors = _block(data, "sensors", ("encoder_resolution_deg", "gyro"))
    gyro = sensors.get("gyro") or {}
    if not isinstance(gyro, dict):
        raise ScenarioError("scenario key 'sensors.gyro' must be a mapping")
    for k in gyro:
        if k not in ("sigma_deg_s", "bias_deg_s", "drift_deg_s_sqrt_s", "seed"):
            raise ScenarioError(f"scenario key 'sensors.gyro.{k}' is unknown; "
                                "allowed: sigma_deg_s, bias_deg_s, drift_deg_s_sqrt_s, seed")
        _num(gyro, k, "sensors.gyro.", lo=0.0, hi=1e9)
    integ = _block(data, "integrator", ("substeps",))
    base_source = data.get("base_source", "encoder")
    if base_source not in BASE_SOURCES:
        raise ScenarioError(f"scenario key 'base_source' = {base_source!r} is unknown; "
                            f"allowed: {', '.join(BASE_SOURCES)}")
    controller = data.get("controller", {"name": "PID"})
    if isinstance(controller, str):
        controller = {"name": controller}
    if not isinstance(controller, dict) or not isinstance(controller.get("name"), str):
        raise ScenarioError("scenario key 'controller.name' is missing (e.g. PID, K22)")
    sc = Scenario(
        name=str(data.get("name", name)),
        problem=problem,
        duration=_num(data, "duration", "", 20.0, positive=True),
        Ts=_num(data, "Ts", "", 0.01, positive=True),
        payload_width_mm=_num(data, "payload_width_mm", "", 5.0, lo=0.0, hi=10.0),
        oscillation=osc,
        encoder_resolution_deg=_num(sensors, "encoder_resolution_deg", "sensors.", 0.18, lo=0.0, hi=90.0),
        gyro=dict(gyro),
        controller=dict(controller),
        base_source=base_source,
        estimator=_block(data, "estimator"),
        substeps=_num(integ, "substeps", "integrator.", 2, integer=True, lo=1, hi=10000),
        torque_limit_scale=_num(data, "torque_limit_scale", "", 1.0, positive=True),
        description=str(data.get("description", "")),
        source=source,
        rmse_window=_window(data.get("rmse_window")),
    )
    if sc.Ts > sc.duration:
        raise ScenarioError(f"scenario key 'Ts' = {sc.Ts} must not exceed 'duration' = {sc.duration}")
    return sc


def _window(val) -> tuple | None:
    """``rmse_window: [t0, t1]`` [s], finite, 0 <= t0 < t1 (None when absent; the metric clips it to the run)."""
    if val is None:
        return None
    ok = isinstance(val, (list, tuple)) and len(val) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in val)
    if not ok or not (0.0 <= val[0] < val[1]):
        raise ScenarioError(f"scenario key 'rmse_window' must be [t0, t1] in seconds with 0 <= t0 < t1; got {val!r}")
    return (float(val[0]), float(val[1]))


def resolve_scenario_path(spec: str | Path | None) -> Path:
    """A scenario file path from a path or a bare name under ``config/scenarios/`` (None: default)."""
    if spec is None:
        return config_dir() / "scenarios" / "default.yaml"
    path = Path(spec)
    if path.is_file():
        return path
    cand = config_dir() / "scenarios" / (path.name if path.suffix in (".yaml", ".yml") else f"{path.name}.yaml")
    if cand.is_file():
        return cand
    names = sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))
    raise ScenarioError(f"scenario {str(spec)!r} not found; give a YAML path or one of: {', '.join(names)}")


def read_scenario(spec: str | Path | None = None) -> Scenario:
    """Read and validate a scenario file (path or name; None = the embedded default)."""
    path = resolve_scenario_path(spec)
    text = path.read_text()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"scenario file {path} is not valid YAML: {exc}") from None
    return parse_scenario(data, name=path.stem, source=text)
