"""Gain searches through the campaign engine (scripts/tune.py): the design axes F1, F2 synthesise the
H∞ law in the worker exactly as the design files were made; the optimum is the stored argmin."""
import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq

from obm_control.campaign.engine import run_campaign
from obm_control.campaign.spec import Campaign, Cell
from obm_control.campaign.store import Store

ROOT = Path(__file__).resolve().parents[1]


def test_design_axes_reproduce_the_design_file(tmp_path):
    """K22 designed in the worker with the design file's F flies exactly like config/controllers/K22.json."""
    F = json.loads((ROOT / "config" / "controllers" / "K22.json").read_text())["F"]
    cells = [Cell(0, {"controller": "K22", "F1": F[0], "F2": F[1], "duration": 12.0}),
             Cell(1, {"controller": "K22", "duration": 12.0}),
             Cell(2, {"controller": "K22", "F1": F[0] + 10, "F2": F[1], "duration": 12.0})]
    run_campaign(Campaign("f", "", "attitude_global_double", cells), tmp_path, workers=1, progress=False)
    a, b, c = Store(tmp_path).read().to_pylist()
    assert a["error"] == b["error"] == c["error"] == ""
    assert a["rmse"] == b["rmse"] and a["peak_torque"] == b["peak_torque"]
    assert c["rmse"] != a["rmse"]                # F changes the loop


def test_tune_F_optimum_is_the_argmin_of_the_stored_grid(tmp_path):
    out = tmp_path / "F"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune.py"), "F", "--F1", "40:60:20", "--F2", "24:44:20",
                        "--refine", "0", "--out", str(out), "--workers", "1", "--json", "--plot", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 4 == res["n_runs"]
    best = min(rows, key=lambda x: x["rmse"])
    assert res["F_best"] == [best["F1"], best["F2"]]
    assert abs(res["cost_best"] - best["rmse"] * 802 ** 0.5) < 1e-12
    assert (tmp_path / "F_cost_surface.png").is_file()
    # rerun with --resume: nothing new to run, same answer
    r2 = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune.py"), "F", "--F1", "40:60:20", "--F2", "24:44:20",
                         "--refine", "0", "--out", str(out), "--workers", "1", "--json", "--resume"],
                        capture_output=True, text=True)
    res2 = json.loads(r2.stdout)
    assert res2["n_runs"] == 0 and res2["F_best"] == res["F_best"]


def test_tune_pid_improves_on_its_start(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune.py"), "pid", "--iterations", "2", "--surface", "0",
                        "--out", str(tmp_path / "pid"), "--workers", "1", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    # 1 + 2 generations of 12 neighbours; a neighbour already stored (the previous point) is not rerun
    assert 1 + 12 < res["n_runs"] <= 1 + 2 * 12
    assert res["cost_best"] <= res["cost_default"] and res["history"] == sorted(res["history"], reverse=True)
    rows = pq.read_table(tmp_path / "pid" / "results.parquet").to_pylist()
    assert len(rows) == res["n_runs"]
    best = min(rows, key=lambda x: x["rmse"])
    assert json.loads(best["controller.gains"]) == res["gains_best"]
