"""From a campaign cell to a scenario, a run and one result row (with provenance).

:func:`cell_scenario` applies a cell's axis values to its base scenario exactly as
``scripts/simulate.py`` applies its flags (a controller other than the file's replaces the whole
controller block); :func:`run_task` runs it through :func:`obm_control.runner.simulate` (the compiled engine
:mod:`obm_control.fast` where it covers the law) and returns the row: every axis value, every metric of ``simulate.py --json``, wall
times and the hashes of the scenario and design file that ran.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from obm_plant.paths import config_dir
from obm_plant.scenario import ScenarioError, load_scenario

from .spec import CampaignError, scenario_path

# columns whose values differ between otherwise identical runs (excluded when comparing tables)
TIMING_COLUMNS = ("wall_time_s", "real_time_factor", "cell_wall_s")
# axis keys that collide with metric names: the axis value goes to "<key>_axis"
METRIC_NAMES = ("controller", "scenario")


@dataclass
class Task:
    """What a worker needs for one cell (picklable)."""

    index: int
    cell_id: str
    values: dict
    scenario: object
    scenario_sha256: str
    design_file: str
    design_sha256: str
    ensemble: int | None = None        # perturbed members (obm_control.ensemble.EnsembleSpec(n=…))


@functools.lru_cache(maxsize=256)
def _base_scenario(spec: str):
    return load_scenario(spec)


def file_sha256(path: str) -> str:
    """SHA-256 of a file, hashed again only when its size or modification time changes."""
    st = os.stat(path)
    return _sha256_of(str(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=256)
def _sha256_of(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """HEAD of the project checkout (empty when not a git checkout)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def _set(data: dict, path: str, value) -> None:
    *heads, last = path.split(".")
    d = data
    for h in heads:
        if not isinstance(d.get(h), dict):
            d[h] = {}
        d = d[h]
    d[last] = value


def design_file_of(controller: dict) -> str:
    """The design file a controller block uses ('' for a law without one)."""
    design = controller.get("design")
    if design:
        p = Path(design)
        if not p.is_absolute() and not p.exists():
            p = config_dir() / p
        return str(p)
    p = config_dir() / "controllers" / f"{controller['name']}.json"
    return str(p) if p.is_file() else ""


def controller_block(name: str, base: dict) -> dict:
    """Controller block of a campaign controller name (as simulate.py --controller NAME does).

    A name with a design file but no registered law runs the H∞ law on that file.
    """
    from ..laws import law_names
    if name == base.get("name"):
        return dict(base)
    registered = [n for n in law_names() if name == n or (n.endswith("*") and name.startswith(n[:-1]))]
    if registered:
        return {"name": name}
    return {"name": "K11", "design": str(config_dir() / "controllers" / f"{name}.json")}


def cell_scenario(template: str, values: dict):
    """The validated scenario of a cell: base scenario (``template`` formatted with the values) + values."""
    spec = str(values.get("scenario", template))
    try:
        spec = spec.format(**values)
    except (KeyError, IndexError, ValueError) as exc:
        raise CampaignError(f"campaign key 'scenario' = {template!r}: no axis value for {exc}") from None
    sc = _base_scenario(spec)
    data = sc.to_dict()
    if "controller" in values:
        data["controller"] = controller_block(str(values["controller"]), sc.controller)
    for key, val in values.items():
        path = scenario_path(key)
        if path is None or key == "controller":
            continue
        _set(data, path, val)
    data["description"] = sc.description
    return load_scenario(data, source=sc.source)


def scenario_sha256(sc) -> str:
    """Hash of the scenario that ran (its canonical JSON, every key)."""
    return hashlib.sha256(json.dumps(sc.to_dict(), sort_keys=True).encode()).hexdigest()


def make_task(template: str, cell, ensemble: int | None = None) -> Task:
    try:
        sc = cell_scenario(template, cell.values)
    except ScenarioError as exc:
        raise CampaignError(f"campaign cell {cell.index} {cell.values}: {exc}") from None
    dfile = design_file_of(sc.controller)
    return Task(cell.index, cell.cell_id, dict(cell.values), sc, scenario_sha256(sc), dfile,
                file_sha256(dfile) if dfile and Path(dfile).is_file() else "", ensemble)


@functools.lru_cache(maxsize=1)
def _nominal():
    from obm_plant.params import load_rig_params
    return load_rig_params()


def rig_sha256() -> str:
    return file_sha256(str(config_dir() / "rig.yaml"))


_LAWS: dict = {}


def cached_law(sc):
    """The law of a scenario, reused across cells of a worker for PID and H∞ laws (their ``reset``,
    which every run calls first, restores the whole state); None for any other law (built per run)."""
    from ..laws import make_law
    from ..laws.hinf import HinfLaw
    from ..laws.pid import PID
    key = (json.dumps(sc.controller, sort_keys=True), sc.problem, sc.Ts)
    if key not in _LAWS:
        law = make_law(sc.controller["name"], sc, _nominal())
        _LAWS[key] = law if type(law) in (PID, HinfLaw) else None
    return _LAWS[key]


def designed_law(sc, values: dict):
    """The H∞ law synthesised with F = [F1, F2] [4.62] for this cell (as design_controllers.py --search-F)."""
    from ..design.designfile import design_from_dict, design_to_dict
    from ..design.synthesis import DEFAULT_MARGIN, design_siso
    from ..laws.hinf import HinfLaw
    d = design_siso(sc.controller["name"], margin=float(values.get("margin", DEFAULT_MARGIN)), Ts=sc.Ts,
                    F=(float(values["F1"]), float(values["F2"])))
    return HinfLaw(design_from_dict(design_to_dict(d)), _nominal(), local=(sc.problem == "attitude_local"))


def run_task(task: Task, commit: str = "") -> dict:
    """Run one cell; its row (metrics None and ``error`` set when the run stops)."""
    from ..laws import LawError
    from ..metrics import run_summary
    from ..runner import SimulationError
    from ..runner import simulate_any
    t0 = time.perf_counter()
    error, metrics, path = "", {}, ""
    try:
        if "F1" in task.values or "F2" in task.values:
            law = designed_law(task.scenario, task.values)
        else:
            law = cached_law(task.scenario)
        res, path = simulate_any(scenario=task.scenario, nominal=_nominal(), law=law)
        metrics = run_summary(task.scenario, res)          # the keys of simulate --json
        if task.ensemble:
            metrics.update(ensemble_metrics(task.scenario, task.ensemble, law))
    except (SimulationError, LawError, ValueError) as exc:
        error = str(exc) or type(exc).__name__
    except Exception as exc:             # no admissible design for this F (as in --search-F)
        error = f"{type(exc).__name__}: {exc}"
    row = {"cell": task.index, "cell_id": task.cell_id}
    for k, v in task.values.items():
        row[f"{k}_axis" if k in METRIC_NAMES else k] = v
    row.update(metrics)
    row.update(error=error, driver=path, cell_wall_s=time.perf_counter() - t0, git_commit=commit,
               scenario_sha256=task.scenario_sha256, design_file=_rel(task.design_file),
               design_sha256=task.design_sha256, rig_sha256=rig_sha256())
    return row


def ensemble_metrics(sc, n: int, law) -> dict:
    """The ensemble columns of a row: :func:`obm_control.ensemble.summarise` of ``n`` perturbed copies
    (member RMSEs in ``ensemble_rmse``)."""
    from ..ensemble import EnsembleSpec, member_scenarios, summarise
    from ..runner import ensemble_rmse_fast, simulate_any
    members = member_scenarios(sc, EnsembleSpec(n=int(n)))
    rmses = ensemble_rmse_fast(scenario=sc, members=members, nominal=_nominal(), law=law)
    if rmses is not None:
        return dict(summarise(rmses), ensemble_rmse=rmses)
    rmses = []
    for m in members:
        try:
            rmses.append(simulate_any(scenario=m, nominal=_nominal(), law=law)[0].metrics["rmse"])
        except Exception:                # a member that stops: the statistics become None
            rmses.append(None)
    return dict(summarise(rmses), ensemble_rmse=rmses)


def _rel(path: str) -> str:
    """``path`` relative to the project root (the parent of config/), else as given."""
    return _rel_to(path, str(config_dir()), os.getcwd()) if path else ""


@functools.lru_cache(maxsize=512)
def _rel_to(path: str, config: str, cwd: str) -> str:        # (cwd: a relative path resolves against it)
    try:
        return str(Path(path).resolve().relative_to(Path(config).resolve().parent))
    except ValueError:
        return path


def run_chunk(tasks, commit: str = "") -> list[dict]:
    """Rows of a list of tasks (the unit of work of every engine)."""
    return [run_task(t, commit) for t in tasks]


def warm_up(tasks) -> None:
    """Load the compiled kernels each (law, base source, problem) needs with a 10-sample run."""
    from ..runner import simulate_any
    seen = set()
    for t in tasks:
        sc = t.scenario
        try:
            law = cached_law(sc)
            key = (type(law).__name__ if law is not None else sc.controller.get("name"), sc.base_source)
            if key in seen:
                continue
            seen.add(key)
            simulate_any(scenario=sc.replace(duration=10 * sc.Ts), nominal=_nominal(), law=law)
        except Exception:        # the real run reports it
            pass

