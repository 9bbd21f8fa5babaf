"""Campaign files (``config/campaigns/*.yaml``): axes, explicit cells, per-controller rules.

A campaign is a product of axes (plus optional explicit cells), each cell one headless run of a
scenario with some keys changed. Validated with pydantic 2 at load time; any problem raises
:class:`CampaignError` with one line naming the key::

    name: robust
    scenario: "{problem}_{oscillation}"     # base scenario per cell (a name/path, may use axis values)
    axes:                                   # product in this order
      problem: [attitude_local, attitude_global, position_global]
      oscillation: [single, double, bretschneider]
      payload_width_mm: {start: 0, stop: 10, step: 1}          # inclusive range
      controller: {include: [PID, "K[12][123]"], design_Ts: 0.01}   # globs over the laws present
    cells: [{problem: attitude_global, oscillation: double, controller: PID, payload_width_mm: 5}]
    rules:
      - {when: {controller: "K?1"}, only: {oscillation: [single]}}     # drop other combinations
      - {when: {controller: "SMC*"}, set: {Ts: 0.001}}                 # change a key for these cells

Axis keys: the aliases of :data:`ALIASES` or a dotted scenario path (``oscillation.seed``,
``controller.gains``). Controller names are matched against the registered laws and the design
files ``config/controllers/*.json``; a name that is absent is skipped with a message (e.g. the SMC
laws before they exist), never an error.
"""
from __future__ import annotations

import fnmatch
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from obm_plant.paths import config_dir, resolve_config_file
from obm_plant.scenario import TOP_KEYS
from obm_msgs_py.errors import UserError


class CampaignError(UserError, ValueError):
    """A malformed campaign file (the message names the key)."""


# axis alias -> scenario path (dotted into Scenario.to_dict())
ALIASES = {
    "scenario": None,
    "problem": "problem",
    "oscillation": "oscillation.model",
    "seed": "oscillation.seed",
    "onset": "oscillation.onset",
    "payload_width_mm": "payload_width_mm",
    "controller": "controller.name",
    "encoder_resolution_deg": "sensors.encoder_resolution_deg",
    "Ts": "Ts",
    "duration": "duration",
    "torque_limit_scale": "torque_limit_scale",
    "base_source": "base_source",
    "substeps": "integrator.substeps",
    "rig_profile": "rig.profile",            # ideal | lab (docs/lab.md)
}


# axes of the controller *design* (not scenario keys): the worker synthesises the H∞ law with
# F = [F1, F2] [4.62] (and the γ margin) before the run (see cells.run_task)
DESIGN_AXES = ("F1", "F2", "margin")


def scenario_path(key: str) -> str | None:
    """Dotted scenario path of an axis key (None: not a scenario key); CampaignError for an unknown key."""
    if key in ALIASES:
        return ALIASES[key]
    if key in DESIGN_AXES:
        return None
    head = key.split(".")[0]
    if "." in key and head in TOP_KEYS and head not in ("name", "description"):
        return key
    raise CampaignError(f"campaign axis {key!r} is unknown; allowed: {', '.join((*ALIASES, *DESIGN_AXES))} or a dotted "
                        f"scenario key (e.g. oscillation.seed, controller.gains)")


class Range(BaseModel):
    model_config = ConfigDict(extra="forbid")
    start: float
    stop: float
    step: float = 1.0

    @field_validator("step")
    @classmethod
    def _positive(cls, v):
        if not v > 0:
            raise ValueError("must be > 0")
        return v

    def values(self) -> list:
        n = int(math.floor((self.stop - self.start) / self.step + 1e-9)) + 1
        if n < 1:
            raise ValueError("stop must be >= start")
        vals = [self.start + i * self.step for i in range(n)]
        return [int(v) if float(v).is_integer() and float(self.step).is_integer() else round(v, 12) for v in vals]


class ControllerAxis(BaseModel):
    model_config = ConfigDict(extra="forbid")
    include: list[str]
    exclude: list[str] = []
    design_Ts: float | None = None


class Rule(BaseModel):
    model_config = ConfigDict(extra="forbid")
    when: dict[str, Union[str, list[str]]]
    only: dict[str, list[Any]] | None = None
    set: dict[str, Any] | None = None


class CampaignModel(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str
    description: str = ""
    scenario: str = "default"
    axes: dict[str, Any] = {}
    cells: list[dict[str, Any]] = []
    rules: list[Rule] = []
    ensemble: int | None = None        # N perturbed copies per cell (obm_control.ensemble); --ensemble overrides


@dataclass
class Cell:
    """One run: its position, identity and axis values."""

    index: int
    values: dict
    cell_id: str = ""

    def __post_init__(self):
        self.cell_id = cell_id(self.values)


def cell_id(values: dict) -> str:
    """Stable identity of a cell: sha256 of its sorted JSON axis values (16 hex digits)."""
    return hashlib.sha256(json.dumps(values, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class Campaign:
    name: str
    description: str
    scenario: str
    cells: list
    skipped: list = field(default_factory=list)     # (message, number of cells)
    path: str = ""
    axis_keys: list = field(default_factory=list)
    ensemble: int | None = None        # members per cell (None: the unperturbed run only)


def _loc(err) -> str:
    return ".".join(str(p) for p in err["loc"])


def _validate(model, data, where: str):
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(x for x in (where, _loc(err)) if x)
        raise CampaignError(f"campaign key '{loc}': {err['msg']}") from None


def _axis(key: str, val):
    """An axis: a non-empty list, a range mapping, or (controller) an include/exclude mapping."""
    if isinstance(val, dict):
        return _validate(ControllerAxis if key == "controller" else Range, val, f"axes.{key}")
    if not isinstance(val, list):
        val = [val]
    return val


def available_controllers(design_dir: Path | None = None) -> dict:
    """Controller names present: {name: design Ts or None}, from the law registry and design files."""
    from ..laws import hinf, law_names
    ddir = design_dir or config_dir() / "controllers"
    # an H∞ law name is present only with its design file
    out = {n: None for n in law_names()
           if not n.endswith("*") and (n not in hinf.HINF_NAMES or (ddir / f"{n}.json").is_file())}
    for p in sorted(ddir.glob("*.json")):
        try:
            out[p.stem] = float(json.loads(p.read_text()).get("Ts"))
        except (ValueError, TypeError, OSError):
            out.setdefault(p.stem, None)
    return out


def _match(value, pattern) -> bool:
    pats = pattern if isinstance(pattern, list) else [pattern]
    return any(fnmatch.fnmatchcase(str(value), str(p)) for p in pats)


def _expand_controllers(axis, present: dict, skipped: list) -> list:
    spec = axis if isinstance(axis, ControllerAxis) else ControllerAxis(include=[str(v) for v in axis])
    names = []
    for pat in spec.include:
        if any(ch in pat for ch in "*?["):
            hit = [n for n in present if fnmatch.fnmatchcase(n, pat)]
            if not hit:
                skipped.append((f"controller pattern {pat!r} matches no law or design file present", 0))
        else:
            hit = [pat]
        for n in hit:
            if n in names or any(fnmatch.fnmatchcase(n, x) for x in spec.exclude):
                continue
            ts = present.get(n)
            if spec.design_Ts is not None and ts is not None and abs(ts - spec.design_Ts) > 1e-12:
                continue
            names.append(n)
    return names


def _axis_values(key, axis, present, skipped) -> list:
    if key == "controller":
        return _expand_controllers(axis, present, skipped)
    if isinstance(axis, ControllerAxis):
        raise CampaignError(f"campaign key 'axes.{key}' takes a list or a range (include/exclude are for controller)")
    if isinstance(axis, Range):
        try:
            return axis.values()
        except ValueError as exc:
            raise CampaignError(f"campaign key 'axes.{key}': {exc}") from None
    if not axis:
        raise CampaignError(f"campaign key 'axes.{key}' is an empty list")
    return list(axis)


def parse_campaign(data, name: str = "campaign", path: str = "", present: dict | None = None) -> Campaign:
    """Validate a campaign mapping and expand its cells (rules applied, absent controllers skipped)."""
    if not isinstance(data, dict):
        raise CampaignError(f"campaign {name!r} must be a YAML mapping, got {type(data).__name__}")
    m = _validate(CampaignModel, data, "")
    m.axes = {k: _axis(k, v) for k, v in m.axes.items()}
    for key in list(m.axes) + [k for c in m.cells for k in c]:
        scenario_path(key)
    for i, r in enumerate(m.rules):
        for key in list(r.when) + list(r.only or {}) + list(r.set or {}):
            try:
                scenario_path(key)
            except CampaignError as exc:
                raise CampaignError(f"campaign key 'rules.{i}': {exc}") from None
    present = available_controllers() if present is None else present
    skipped: list = []
    keys = list(m.axes)
    values = [_axis_values(k, m.axes[k], present, skipped) for k in keys]
    raw = [dict(zip(keys, combo)) for combo in itertools.product(*values)] if keys else []
    raw += [dict(c) for c in m.cells]
    cells, seen, dropped_absent = [], set(), {}
    for vals in raw:
        keep = True
        for r in m.rules:
            if all(k in vals and _match(vals[k], pat) for k, pat in r.when.items()):
                if r.only and not all(k in vals and any(_match(vals[k], p) for p in allowed)
                                      for k, allowed in r.only.items()):
                    keep = False
                    break
                if r.set:
                    vals.update(r.set)
        if not keep:
            continue
        ctrl = vals.get("controller")
        if ctrl is not None and str(ctrl) not in present:
            dropped_absent[ctrl] = dropped_absent.get(ctrl, 0) + 1
            continue
        c = Cell(len(cells), vals)
        if c.cell_id in seen:
            continue
        seen.add(c.cell_id)
        cells.append(c)
    for ctrl, count in dropped_absent.items():
        skipped.append((f"controller {ctrl!r} is not available (no registered law, no design file "
                        f"config/controllers/{ctrl}.json): {count} cells skipped", count))
    axis_keys = list(dict.fromkeys(k for c in cells for k in c.values))
    if m.ensemble is not None and not 1 <= m.ensemble <= 100000:
        raise CampaignError(f"campaign key 'ensemble' = {m.ensemble}: must be an integer 1..100000")
    return Campaign(m.name, m.description, m.scenario, cells, skipped, path, axis_keys, m.ensemble)


def resolve_campaign_path(spec) -> Path:
    return resolve_config_file(spec, "campaigns", "campaign", CampaignError)


def load_campaign(spec, present: dict | None = None, rig_profile: str | None = None) -> Campaign:
    """Read, validate and expand a campaign file (path or name under config/campaigns/).
    ``rig_profile`` (``obm campaign --rig-profile``): every cell in that rig profile, as an axis of
    one value ``rig_profile: [X]`` (refused where the file already has that axis or key)."""
    path = resolve_campaign_path(spec)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CampaignError(f"campaign file {path} is not valid YAML: {exc}") from None
    if rig_profile is not None and isinstance(data, dict):
        if rig_profile not in ("ideal", "lab"):
            raise CampaignError(f"--rig-profile {rig_profile!r}: allowed: ideal, lab")
        used = [k for k in ("rig_profile", "rig.profile") if k in (data.get("axes") or {})
                or any(k in c for c in data.get("cells") or [] if isinstance(c, dict))]
        if used:
            raise CampaignError(f"--rig-profile {rig_profile}: campaign {path.stem!r} already varies {used[0]} "
                                "(its own axis or cells); drop the flag or the axis")
        data = {**data, "axes": {**(data.get("axes") or {}), "rig_profile": [rig_profile]}}
    return parse_campaign(data, name=path.stem, path=str(path), present=present)
