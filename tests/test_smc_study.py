"""Chapter-6 studies (obm_control.smc_study), the 1 kHz pipeline and the --sampling-period /
--torque-limit-scale options of obm simulate."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from obm_control import smc_study

ROOT = Path(__file__).resolve().parents[1]


def test_hf_rms_against_a_known_signal():
    t = np.arange(0, 20.0 + 1e-9, 1e-3)
    tau = np.column_stack([0.3 + 0.1 * np.sin(2 * np.pi * 2 * t) + 0.02 * np.sin(2 * np.pi * 100 * t),
                           0.05 * np.sin(2 * np.pi * 7 * t)])
    hf = smc_study.torque_hf_rms(t, tau, cutoff_hz=20.0)
    assert hf[0] == pytest.approx(0.02 / math.sqrt(2), rel=1e-3)       # only the 100 Hz line is above 20 Hz
    assert hf[1] < 1e-4


def test_table_cells_layout(monkeypatch):
    monkeypatch.setattr(smc_study, "PROBLEMS", ("attitude_local",))
    monkeypatch.setattr(smc_study, "OSCILLATIONS", ("double",))
    res = smc_study.table_6_3(processes=2, ensemble=2)
    assert list(res) == ["cells"]
    cells = res["cells"]
    assert [c["column"] for c in cells] == ["SMC-RSSI_0.18deg_5xTorque", "SMC-RSSI_0.0018deg", "K2j_0.18deg",
                                            "K2j_0.0018deg"]
    # ē [p05, p95] of 16 perturbed copies (docs/results Table 6.3, attitude local, double), widened by ±30 %
    bands = [(0.06870, 0.07259), (0.002881, 0.003637), (0.04592, 0.05084), (0.01296, 0.01303)]
    for c, (p05, p95) in zip(cells, bands):
        assert set(c) == {"problem", "oscillation", "column", "rmse", "rmse_unit", "sampling_period",
                          "resolution_deg", "torque_limit_scale", "ensemble_n", "rmse_median", "rmse_p05",
                          "rmse_p95", "rmse_min", "rmse_max"}
        assert c["rmse_unit"] == "deg" and 0.7 * p05 < c["rmse"] < 1.3 * p95, c
        assert c["ensemble_n"] == 2 and c["rmse_min"] <= c["rmse_median"] <= c["rmse_max"]
        assert 0.7 * p05 < c["rmse_median"] < 1.3 * p95, c
    assert [(c["sampling_period"], c["resolution_deg"], c["torque_limit_scale"]) for c in cells] == \
        [(0.001, 0.18, 5.0), (0.001, 0.0018, 1.0), (0.01, 0.18, 1.0), (0.01, 0.0018, 1.0)]
    # the finer encoder helps both families
    assert cells[1]["rmse"] < cells[0]["rmse"] and cells[3]["rmse"] < cells[2]["rmse"]


def test_beyond_the_admissible_period_the_loop_diverges():
    """10 ms is past the nominal set's limit (9.78 ms): run anyway it does not track; 5 ms does."""
    bad, ok = smc_study.run_jobs([smc_study.job("attitude_global", "double", "SMC-RSSI", 0.01, 0.0018, check_Ts=False),
                                  smc_study.job("attitude_global", "double", "SMC-RSSI", 0.005, 0.0018)], processes=1)
    assert not (bad["rmse"] < 5.0) and ok["rmse"] < 0.05


def test_1khz_pipeline_samples_reference_window(nominal):
    from obm_control.references import filtered_steps
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    sc = load_scenario("attitude_local_double", controller="SMC-RSSI", Ts=0.001, resolution_deg=0.18)
    res = simulate(scenario=sc)
    log = res.log
    assert len(log["t"]) == 20001 and np.array_equal(log["t"], np.arange(20001) * 0.001)
    assert res.metrics["steady_state_samples"] == 4001                   # t = 16.000 … 20.000
    res_rad = math.radians(0.18)
    np.testing.assert_allclose(log["enc"][:, 1:], res_rad * np.round(log["q"] / res_rad), atol=1e-15)
    g = [filtered_steps(t, 0.0, ((10.0, math.radians(60.0)),))[0] for t in log["t"][::997]]
    np.testing.assert_allclose(log["goal"][::997, 1], g, atol=1e-15)
    # ZOH: the torque changes only at samples, and the plant state is continuous
    assert np.all(np.isfinite(log["q"])) and np.abs(np.diff(log["q"], axis=0)).max() < 0.01


def test_simulate_cli_sampling_and_torque_scale_in_json_and_summary():
    script = [sys.executable, str(ROOT / "scripts" / "simulate.py"), "--controller", "SMC-RSSI",
              "--sampling-period", "0.001", "--torque-limit-scale", "5", "--duration", "5"]
    p = subprocess.run(script + ["--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)
    assert m["torque_limit_scale"] == 5.0 and m["sampling_period"] == 0.001 and m["steady_state_samples"] == 4001
    p = subprocess.run(script, capture_output=True, text=True)
    assert "limits scaled x5" in p.stdout
    p = subprocess.run(script[:4] + ["--sampling-period", "0.01"], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "'Ts'" in p.stderr and "allowed: 0 < Ts <" in p.stderr


def test_study_cli_bad_table():
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "smc_study.py"), "--table", "6.4"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.strip() == "obm smc study: error: --table '6.4' is unknown; allowed: 6.3"


def test_run_rig_scenario_overrides_file():
    from obm_plant.scenario import load_scenario
    from obm_control.apps.rig import scenario_with_overrides
    assert scenario_with_overrides("attitude_local_double") == ("attitude_local_double", None)
    path, tmp = scenario_with_overrides("attitude_local_double", Ts=0.001, torque_limit_scale=5.0)
    try:
        sc = load_scenario(path)
        assert (sc.name, sc.Ts, sc.torque_limit_scale, sc.problem) == ("attitude_local_double", 0.001, 5.0,
                                                                        "attitude_local")
    finally:
        tmp.unlink()


def test_implicit_table_cell_meets_the_bars(monkeypatch):
    """``obm smc study --implicit`` on one cell (attitude_local double, ensembles of 2): the implicit law at
    10 ms within 1.3x of the explicit law's RMSE at 1 ms and at most 1/5 of its chatter, in all three settings
    (docs/smc.md: 1.01 / 0.58 / 0.65 and 0.066 / 0.073 / 0.065 with 16 members)."""
    monkeypatch.setattr(smc_study, "PROBLEMS", ("attitude_local",))
    monkeypatch.setattr(smc_study, "OSCILLATIONS", ("double",))
    res = smc_study.implicit_table(processes=2, ensemble=2)
    assert [c["config"] for c in res["cells"]] == ["0.18deg_5xTorque", "0.18deg_1xTorque", "0.0018deg"]
    for c in res["cells"]:
        ex, im = c["explicit"], c["implicit"]
        assert (ex["controller"], ex["Ts"], im["controller"], im["Ts"]) == ("SMC-RSSI", 0.001, "SMC-RSSI-implicit", 0.01)
        assert ex["ensemble_n"] == im["ensemble_n"] == 2
        assert c["rmse_ratio"] == pytest.approx(im["rmse_median"] / ex["rmse_median"])
        assert c["rmse_ratio"] < 1.3 and c["chatter_ratio"] < 0.2, c
        assert ex["chatter_median"][0] > 0.01                     # the explicit law's sign switching, ~k M_n
    assert res["max_rmse_ratio"] == max(c["rmse_ratio"] for c in res["cells"])


def test_implicit_sweep_flags_the_explicit_law_beyond_its_period():
    res = smc_study.implicit_sweep(processes=2, ensemble=0, periods=(0.005, 0.01), configs=(("fine", 0.0018, 1.0),))
    rows = {(r["controller"], r["Ts"]): r for r in res["rows"]}
    assert rows[("SMC-RSSI", 0.005)]["admissible"] and not rows[("SMC-RSSI", 0.01)]["admissible"]
    assert not (rows[("SMC-RSSI", 0.01)]["rmse"] < 5.0)                   # diverges
    assert rows[("SMC-RSSI-implicit", 0.01)]["rmse"] < 0.01 and rows[("SMC-RSSI-implicit", 0.01)]["admissible"]
    assert set(res["slopes"]) == {"SMC-RSSI-implicit_fine"}             # the explicit law has one tracking point
