"""Locating the project's ``config/`` directory.

The packages are installed editable from the repository (or by colcon on a native ROS 2 install).
``OBM_CONFIG_DIR`` overrides the search; otherwise the first ``config/rig.yaml`` found walking up
from this file, then from the current directory, is used.
"""
from __future__ import annotations

import os
from pathlib import Path


#: the search's result per working directory (the walk resolves every parent: ~0.3 ms, and a campaign
#: run asks several times); a hit is re-checked with one stat
_FOUND: dict[str, Path] = {}


def config_dir() -> Path:
    """Return the directory holding ``rig.yaml``, ``scenarios/`` and ``controllers/``."""
    env = os.environ.get("OBM_CONFIG_DIR")
    if env:
        return Path(env)
    cwd = os.getcwd()
    hit = _FOUND.get(cwd)
    if hit is not None and (hit / "rig.yaml").is_file():
        return hit
    for start in (Path(__file__).resolve(), Path(cwd).resolve()):
        for parent in [start, *start.parents]:
            cand = parent / "config" / "rig.yaml"
            if cand.is_file():
                _FOUND[cwd] = cand.parent
                return cand.parent
    raise FileNotFoundError("cannot find config/rig.yaml; set OBM_CONFIG_DIR to the project's config directory")


def resolve_config_file(spec, folder: str, what: str, error: type[Exception]) -> Path:
    """A YAML file from a path or a bare name under ``config/<folder>/`` (``.yaml`` optional).

    Raises ``error`` naming the files there when neither exists.
    """
    path = Path(spec)
    if path.is_file():
        return path
    cand = config_dir() / folder / (path.name if path.suffix in (".yaml", ".yml") else f"{path.name}.yaml")
    if cand.is_file():
        return cand
    names = sorted(p.stem for p in (config_dir() / folder).glob("*.yaml"))
    raise error(f"{what} {str(spec)!r} not found; give a YAML path or one of: {', '.join(names)}")
