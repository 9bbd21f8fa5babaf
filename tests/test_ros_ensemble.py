"""Ensembles on the ROS graph (obm_control.graph.ensemble): each lockstep member equals its headless run."""
import json
import os
import subprocess
import sys
import zlib

from obm_control.ensemble import EnsembleSpec, member_scenarios, summarise
from obm_control.runner import simulate
from obm_control.scenario import load_scenario

from conftest import ROOT


def test_rig_ensemble_members_equal_their_headless_runs(tmp_path):
    did = 20 + (os.getpid() * 13 + zlib.crc32(b"ros_ensemble")) % 70
    env = dict(os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    bag = tmp_path / "e.mcap"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_rig.py"), "--duration", "5", "--controller", "K22",
                        "--ensemble", "2", "--bag", str(bag), "--json"], capture_output=True, text=True, env=env,
                       timeout=500)
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    sc = load_scenario(None, controller="K22", duration=5.0)
    ref = [simulate(scenario=x).metrics["rmse"] for x in member_scenarios(sc, EnsembleSpec(n=2))]
    assert m["ensemble_rmse"] == ref and m["rmse"] == simulate(scenario=sc).metrics["rmse"]
    assert {k: m[k] for k in summarise(ref)} == summarise(ref)
    assert m["ensemble_bags"] == [str(tmp_path / "e-member00.mcap"), str(tmp_path / "e-member01.mcap")]
    assert all(os.path.getsize(b) > 0 for b in m["ensemble_bags"])
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_rig.py"), "--mode", "realtime", "--ensemble", "2"],
                         capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode != 0 and "lockstep" in bad.stderr and bad.stderr.strip().count("\n") == 0
