"""Scenario loading with controller validation (plant-side parsing in :mod:`obm_plant.scenario`)."""
from __future__ import annotations

from obm_plant.scenario import PROBLEMS, Scenario, ScenarioError, parse_scenario, read_scenario  # noqa: F401

from .laws import LawError, law_names


def load_scenario(spec=None, *, controller: str | None = None, payload_width_mm: float | None = None,
                  resolution_deg: float | None = None, duration: float | None = None,
                  base_source: str | None = None, Ts: float | None = None,
                  torque_limit_scale: float | None = None) -> Scenario:
    """Read a scenario (path, name or None for the default) and apply command-line overrides.

    Raises :class:`ScenarioError` with one clear message for any bad key or value.
    """
    sc = read_scenario(spec)
    changes = {}
    if controller is not None:
        changes["controller"] = {**sc.controller, "name": controller} if controller == sc.controller.get("name") \
            else {"name": controller}
    if payload_width_mm is not None:
        changes["payload_width_mm"] = payload_width_mm
    if resolution_deg is not None:
        changes["encoder_resolution_deg"] = resolution_deg
    if duration is not None:
        changes["duration"] = duration
    if base_source is not None:
        changes["base_source"] = base_source
    if Ts is not None:
        changes["Ts"] = Ts
    if torque_limit_scale is not None:
        changes["torque_limit_scale"] = torque_limit_scale
    if changes:
        data = sc.to_dict()
        for k, v in changes.items():
            if k == "encoder_resolution_deg":
                data["sensors"]["encoder_resolution_deg"] = v
            else:
                data[k] = v
        data["description"] = sc.description
        sc = parse_scenario(data, name=sc.name, source=sc.source)
    name = sc.controller["name"]
    if not any(name == n or (n.endswith("*") and name.startswith(n[:-1])) for n in law_names()):
        raise ScenarioError(f"controller {name!r} is unknown; allowed: {', '.join(law_names())}")
    check_estimator(sc)
    return sc


def check_estimator(sc: Scenario) -> None:
    """The estimator's own cross-checks (FFT window against Ts, ...) as a :class:`ScenarioError`."""
    if not sc.estimator and sc.base_source != "estimator":
        return
    from obm_estimation import make_estimator
    from obm_estimation.config import EstimatorConfig
    cfg = dict(sc.estimator)
    try:
        if cfg.pop("method", "proposed") == "proposed":
            EstimatorConfig.from_dict(cfg).samples(sc.Ts)
        else:
            make_estimator(sc.estimator, sc.Ts)      # the method's own key and range checks
    except ValueError as exc:
        raise ScenarioError(f"scenario key 'estimator': {exc}") from None


__all__ = ["PROBLEMS", "Scenario", "ScenarioError", "LawError", "check_estimator", "load_scenario", "parse_scenario"]
