"""The ``ideal`` rig profile is the rig without a profile, bit for bit (issue 20).

The runs are repeated with no rig block, with ``rig: {profile: ideal}`` and with the
``rig_profile="ideal"`` override, in one process, and must give the same bytes. The cases are those of
tests/data/ideal_rig_digests.json: SHA-256 digests of the full run records of main's code before the
rig profile existed (its checkout at e5112ed, both engines). Those are not asserted: the plant's
numba kernels call LAPACK, and under OPENBLAS_CORETYPE=Sandybridge the same code gives other bytes
and RMSEs 0.1-0.3 % apart (K22 0.26170 against 0.26255 deg), a chaotic quantised loop's spread.
"""
from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from obm_control.loop import LOG_FIELDS
from obm_control.runner import simulate
from obm_plant.scenario import load_scenario, resolve_scenario_path

import yaml

DIGESTS = json.loads((Path(__file__).parent / "data" / "ideal_rig_digests.json").read_text())


def _digest(res) -> str:
    n = len(res.log["t"])
    rec = np.concatenate([np.asarray(res.log[k], float).reshape(n, -1) for k in LOG_FIELDS], axis=1)
    return hashlib.sha256(np.ascontiguousarray(rec).tobytes()).hexdigest()


def _scenario(name, ctrl, how):
    kw = dict(controller=ctrl, duration=8.0, **({"Ts": 0.005} if ctrl.startswith("SMC") else {}))
    if how == "none":
        return load_scenario(name, **kw)
    if how == "override":
        return load_scenario(name, rig_profile="ideal", **kw)
    data = yaml.safe_load(resolve_scenario_path(name).read_text())
    data["rig"] = {"profile": "ideal"}
    return load_scenario(data, **kw)


@functools.lru_cache(maxsize=None)
def _reference(key) -> tuple[float, str]:
    name, ctrl, engine = key.split("/")
    res = simulate(scenario=_scenario(name, ctrl, "none"), engine=engine)
    return res.metrics["rmse"], _digest(res)


@pytest.mark.parametrize("key", sorted(DIGESTS))
@pytest.mark.parametrize("how", ["block", "override"])
def test_ideal_profile_equals_main(key, how):
    name, ctrl, engine = key.split("/")
    assert _scenario(name, ctrl, "none").rig_profile == "ideal"
    sc = _scenario(name, ctrl, how)
    assert sc.rig_profile == "ideal"
    res = simulate(scenario=sc, engine=engine)
    rmse, digest = _reference(key)
    assert res.metrics["rmse"] == rmse
    assert _digest(res) == digest


def test_ideal_scenario_dict_has_no_rig_key():
    """Bags record Scenario.to_dict(): an ideal scenario without a rig block records what it did before."""
    assert "rig" not in load_scenario("attitude_global_double").to_dict()
