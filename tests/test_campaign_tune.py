"""Gain searches through the campaign engine (scripts/tune.py): the design axes F1, F2 synthesise the
H∞ law in the worker exactly as the design files were made; the optimum is the stored argmin."""
import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from obm_control.campaign.engine import run_campaign
from obm_control.campaign.spec import Campaign, Cell
from obm_control.campaign.store import Store

ROOT = Path(__file__).resolve().parents[1]


def test_design_axes_reproduce_the_design_file(tmp_path, monkeypatch):
    """K22 designed in the worker with the design file's F is the controller of config/controllers/K22.json.

    Compared by input–output quantities (obm_control.design.compare): the continuous and discrete
    frequency responses on a log grid to 0.99 Nyquist within 1e-6 relative, γ within 1e-6. A
    re-synthesis differs from the file by ~1e-9 between CPUs/BLAS kernels and the quantised loop is
    chaotic, so neither the matrices nor one trajectory's RMSE can be compared bit for bit. With
    F1 + 10 the worker designs another controller."""
    from obm_control.campaign import cells as cells_mod
    from obm_control.design.compare import design_mismatch

    flown = {}                                   # the laws the worker designed and flew, by cell
    design = cells_mod.designed_law

    def spy(sc, values):
        law = design(sc, values)
        flown[(values["F1"], values["F2"])] = law
        return law
    monkeypatch.setattr(cells_mod, "designed_law", spy)
    path = ROOT / "config" / "controllers" / "K22.json"
    F = json.loads(path.read_text())["F"]
    cells = [Cell(0, {"controller": "K22", "F1": F[0], "F2": F[1], "duration": 12.0}),
             Cell(1, {"controller": "K22", "duration": 12.0}),
             Cell(2, {"controller": "K22", "F1": F[0] + 10, "F2": F[1], "duration": 12.0})]
    # one worker: the serial engine runs the cells in this process, where the spy sees the designs
    run_campaign(Campaign("f", "", "attitude_global_double", cells), tmp_path, workers=1, progress=False)
    a, b, c = Store(tmp_path).read().to_pylist()
    assert a["error"] == b["error"] == c["error"] == ""
    assert set(flown) == {(F[0], F[1]), (F[0] + 10, F[1])}          # cell 1 flies the file itself
    assert b["design_file"] == "config/controllers/K22.json"
    assert b["design_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    same = design_mismatch(flown[(F[0], F[1])], path)
    assert same["continuous"] <= 1e-6 and same["discrete"] <= 1e-6 and same["gamma"] <= 1e-6, same
    assert tuple(flown[(F[0], F[1])].design.F) == tuple(F)
    other = design_mismatch(flown[(F[0] + 10, F[1])], path)
    assert tuple(flown[(F[0] + 10, F[1])].design.F) == (F[0] + 10, F[1])
    assert min(other["continuous"], other["discrete"]) > 1e-3 and other["gamma"] > 1e-5, other
    for r in (a, b, c):                          # every cell flew its 12 s and produced a finite metric
        assert 0.0 < r["rmse"] < 10.0 and min(r["peak_torque"]) > 0.0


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


def _gains(d):
    return np.array([d[k][j] for k, j in (("FP", 0), ("FP", 1), ("FD", 0), ("FD", 1), ("FI", 0), ("FI", 1))])


def test_tune_pid_improves_on_its_start(tmp_path):
    """The compass search of tune.py pid, re-derived from the stored rows: the start row has the default
    gains and the reported starting cost; each generation's cells are the 12 neighbours (every gain ×/÷
    the step) of the point the previous generation accepted; the accepted point is the cheapest stored
    row so far; the result is the cheapest stored row, no costlier than the start."""
    from obm_control.laws.pid import DEFAULT_GAINS
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune.py"), "pid", "--iterations", "2", "--surface", "0",
                        "--out", str(tmp_path / "pid"), "--workers", "1", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    # 1 + 2 generations of 12 neighbours; a neighbour already stored (the previous point) is not rerun
    assert 1 + 12 < res["n_runs"] <= 1 + 2 * 12
    rows = pq.read_table(tmp_path / "pid" / "results.parquet").to_pylist()
    assert len(rows) == res["n_runs"] and all(x["error"] == "" for x in rows)
    pts = np.array([_gains(json.loads(x["controller.gains"])) for x in rows])
    cost = np.array([x["rmse"] * math.sqrt(802) for x in rows])

    def row_of(g):                               # the stored row with gains g (cells round to 6 digits)
        k = np.flatnonzero(np.all(np.abs(pts - g) <= 1e-5 * np.abs(g), axis=1))
        assert k.size == 1, g
        return int(k[0])

    x = np.log(_gains(DEFAULT_GAINS))
    start = row_of(np.exp(x))
    assert res["cost_default"] == pytest.approx(cost[start], rel=1e-12)
    best, step, history, seen = cost[start], math.log(1.5), [cost[start]], {start}
    for _ in range(2):
        nb = [row_of(np.exp(x + s * e)) for e in np.eye(6) for s in (step, -step)]
        seen.update(nb)
        k = nb[int(np.argmin(cost[nb]))]
        if cost[k] < best:
            best, x = cost[k], np.log(pts[k])
        else:
            step *= 0.5
        history.append(best)
    assert seen == set(range(len(rows)))          # nothing stored but the start and the two generations
    assert res["history"] == pytest.approx(history, rel=1e-12)
    assert res["cost_best"] == pytest.approx(cost.min(), rel=1e-12) and res["cost_best"] <= cost[start]
    assert res["cost_best"] == pytest.approx(best, rel=1e-12)
    assert _gains(res["gains_best"]) == pytest.approx(pts[int(np.argmin(cost))], rel=1e-12)
