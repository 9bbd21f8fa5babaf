"""Estimation study (obm_estimation.study, obm estimate; OBM_SPEC §10 item 6)."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


from obm_control.apps import estimation_study as app
from obm_estimation import study

ROOT = Path(__file__).resolve().parents[1]

DT = 0.1


@pytest.fixture(scope="module")
def a1():
    return study.run_case("A1", seed=0)


# ------------------------------------------------------------------ study acceptance (case A1)
def test_a1_proposed_beats_raw_integral_and_tracks_best_single(a1):
    prop, best, raw = map(np.array, (a1["proposed"], a1["best_single"], a1["integral_only"]))
    assert prop[-1] < 0.85 * raw[-1]                    # whole run: clearly better than no filter
    for p in (0, 2, 4):                                 # periods 1, 3, 5
        assert prop[p] <= 2.5 * best[p], (p, prop[p], best[p])
    assert prop[-1] <= 1.15 * best[-1]
    assert np.all(np.array(a1["worst_single"]) >= best)
    assert 0.0 < a1["eval_start_s"] < 20.0


def test_study_json_keys_and_shapes():
    out = subprocess.run([sys.executable, "-m", "obm_control.cli", "estimate", "--case", "B2",
                          "--seed", "1", "--json"], capture_output=True, text=True, check=True, timeout=120)
    r = json.loads(out.stdout)
    for k in ("case", "periods", "proposed", "best_single", "worst_single", "integral_only", "selected_fraction"):
        assert k in r
    assert r["case"] == "B2" and r["periods"] == ["P1", "P2", "P3", "P4", "P5", "all"]
    assert all(len(r[k]) == 6 for k in ("proposed", "best_single", "worst_single", "integral_only"))
    assert len(r["selected_fraction"]) == 11 and all(0.0 <= f <= 1.0 for f in r["selected_fraction"])
    assert max(r["selected_fraction"]) > 0.5


def test_study_plot_writes_pngs(tmp_path):
    assert app.main(["--case", "C1", "--plot", str(tmp_path)]) == 0
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["estimation_C1_rmse.png", "estimation_C1_traces.png"]
    assert all((tmp_path / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_summary_over_seeds_has_median_and_interval():
    rows = [{"case": "A1", "proposed": [float(i), 2.0 * i], "best_single": [1.0, 1.0]} for i in range(1, 21)]
    s = study.summarize(rows, ["proposed"])["A1"]
    assert set(s) == {"proposed", "best_single"}                         # absent methods are skipped
    p = s["proposed"]
    assert p["n"] == 20 and p["median"] == [10.5, 21.0] and p["min"] == [1.0, 2.0] and p["max"] == [20.0, 40.0]
    assert p["p05"] == [1.95, 3.9] and p["p95"] == [19.05, 38.1]             # linear percentiles of 1 … 20
