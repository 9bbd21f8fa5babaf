"""The ``ideal`` rig profile is today's rig bit for bit (issue 20).

tests/data/ideal_rig_digests.json holds SHA-256 digests of the full run records of main's code before
the rig profile existed (computed by main's checkout at e5112ed, both engines; the laws here are
scalar kernels, no BLAS). The runs are repeated with no rig block, with ``rig: {profile: ideal}`` and
with the ``rig_profile="ideal"`` override and must give the same bytes.
"""
from __future__ import annotations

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


@pytest.mark.parametrize("key", sorted(DIGESTS))
@pytest.mark.parametrize("how", ["none", "block", "override"])
def test_ideal_profile_equals_main(key, how):
    name, ctrl, engine = key.split("/")
    sc = _scenario(name, ctrl, how)
    assert sc.rig_profile == "ideal"
    res = simulate(scenario=sc, engine=engine)
    assert res.metrics["rmse"] == DIGESTS[key]["rmse"]
    assert _digest(res) == DIGESTS[key]["sha256"]


def test_ideal_scenario_dict_has_no_rig_key():
    """Bags record Scenario.to_dict(): an ideal scenario without a rig block records what it did before."""
    assert "rig" not in load_scenario("attitude_global_double").to_dict()
