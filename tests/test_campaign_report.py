"""Report tables (obm_control.campaign.report) regenerated from a small campaign: every cited entry
equals its stored row; reruns give identical bytes; optional studies are detected at run time."""
import json
import math

import pytest

from obm_control.campaign import report as rp
from obm_control.campaign.analysis import ok_rows, plot_campaign
from obm_control.campaign.engine import run_campaign
from obm_control.campaign.spec import parse_campaign
from obm_control.campaign.store import Store

SMALL = {
    "name": "small", "scenario": "{problem}_{oscillation}",
    "axes": {"problem": ["attitude_local", "position_global"], "oscillation": ["single", "double"],
             "controller": ["PID", "K[12][12]"], "payload_width_mm": [0, 5, 10],
             "encoder_resolution_deg": [0.18, 0.36], "duration": [12.0]},
    "rules": [{"when": {"controller": "K?1"}, "only": {"oscillation": ["single"]}},
              {"when": {"controller": "K?2"}, "only": {"oscillation": ["double"]}}],
}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    camp = parse_campaign(SMALL)
    assert len(camp.cells) == 2 * 2 * 3 * 3 * 2
    run_campaign(camp, out, workers=1, progress=False)
    table = Store(out).read()
    return out, table, ok_rows(table)


def check_cites(t, rows):
    """Each cited value is the stored row's RMSE in the table's format, and the Markdown shows it."""
    by_id = {r["cell_id"]: r for r in rows}
    assert t.cites
    md = t.markdown()
    for row_label, col, value, campaign, cid in t.cites:
        assert value == f"{by_id[cid]['rmse']:.4f}"
        assert any(value in line and line.startswith(f"| {row_label.split()[-1]}") or
                   (value in line and row_label.split()[0] in line) for line in md.splitlines())
    return by_id


def test_nominal_table_cites_its_rows(small):
    _, _, rows = small
    t = rp.table_nominal(rows, "small", "table_5_1", "nominal", ("attitude_local",))
    by_id = check_cites(t, rows)
    assert [r[0] for r in t.rows] == ["PID", "K1j", "K2j"]
    assert t.header[1:] == ["attitude_local single [deg]", "attitude_local double [deg]"]
    for _, col, _, _, cid in t.cites:
        r = by_id[cid]
        assert r["payload_width_mm"] == 5.0 and r["encoder_resolution_deg"] == 0.18 and col.endswith(r["oscillation"])
    # K1j on double is K12, found independently
    k12 = [r for r in rows if r["controller"] == "K12" and r["problem"] == "attitude_local"
           and r["payload_width_mm"] == 5.0 and r["encoder_resolution_deg"] == 0.18]
    assert t.rows[1][2] == f"{k12[0]['rmse']:.4f}"


def test_robust_table_worst_and_mean(small):
    _, _, rows = small
    t = rp.table_robust(rows, "small")
    check_cites(t, rows)
    for line in t.rows:
        prob, ctrl, worst, mean = line[:4]
        sel = [r["rmse"] for r in rows if r["problem"] == prob and r["controller"] == ctrl
               and r["encoder_resolution_deg"] == 0.18]
        assert worst == f"{max(sel):.4f}" and mean == f"{math.fsum(sel) / len(sel):.4f}" and line[-1] == str(len(sel))


def test_resolution_table(small):
    _, _, rows = small
    t = rp.table_resolution(rows, "small")
    check_cites(t, rows)
    assert t.header[2:] == ["0.18°", "0.36°"]
    assert len(t.rows) == 2 * 3          # problems x (PID, K12/K22 on double ... K11/K21 on single)


def test_report_is_byte_identical_on_rerun(small, tmp_path):
    out_dir, table, rows = small
    tabs = [rp.table_nominal(rows, "small", "table_5_2", "nominal", ("position_global",)), rp.table_robust(rows, "s")]
    a, b = tmp_path / "a", tmp_path / "b"
    pa = rp.write_report(tabs, a) + plot_campaign(table, a)
    pb = rp.write_report(tabs, b) + plot_campaign(table, b)
    assert [p.name for p in pa] == [p.name for p in pb]
    for x, y in zip(pa, pb):
        assert x.read_bytes() == y.read_bytes(), x.name
    assert b"Date" not in (a / "heatmap_attitude_local.png").read_bytes()[:400]


def test_optional_tables_are_detected_at_run_time(tmp_path, monkeypatch):
    designs = {"K11": {"gamma": 0.05, "order": 6}}
    assert "Not available" in rp.table_mu(designs).markdown()
    designs["K1b1red"] = {"mu_upper": 0.93, "mu_lower": 0.9, "order": 12}
    t = rp.table_mu(designs)
    assert t.rows == [["K1b1red", "0.93", "0.9"]]
    assert rp.table_orders(designs).rows[-1][:2] == ["K1b1red", "12"]
    monkeypatch.setattr(rp, "SCRIPTS", tmp_path)
    assert "Not available" in rp.table_smc().markdown()
    (tmp_path / "smc_study.py").write_text(
        "import argparse, json\nap = argparse.ArgumentParser()\nap.add_argument('--table')\n"
        "ap.add_argument('--json', action='store_true')\na = ap.parse_args()\n"
        "print(json.dumps([{'controller': 'SMC-I', 'rmse': 0.0123456}]))\n")
    t = rp.table_smc()
    assert t.header == ["controller", "rmse"] and t.rows == [["SMC-I", "0.01235"]]
    assert "Not available" in rp.table_muc().markdown()


def test_tune_tables_from_stores(tmp_path):
    from obm_control.campaign.spec import Campaign, Cell
    cells = [Cell(i, {"controller": "PID", "controller.gains": {"FP": [fp, 0.32], "FD": [0.05, 0.01], "FI": [2.9, 0.19]}})
             for i, fp in enumerate((2.0, 2.3))]
    run_campaign(Campaign("pid", "", "attitude_global_double", cells), tmp_path / "pid", workers=1, progress=False)
    f, p = rp.table_tune(tmp_path)
    assert "Not available" in f.markdown()
    rows = ok_rows(Store(tmp_path / "pid").read())
    best = min(rows, key=lambda r: r["rmse"])
    assert p.cites[0][2] == f"{best['rmse']:.4f}"
    assert p.rows[0] == ["FP", f"{json.loads(best['controller.gains'])['FP'][0]:.6g}", "0.32"]


def test_campaign_plots_cli(small, tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    out_dir, _, rows = small
    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, str(root / "scripts" / "campaign_plots.py"), str(out_dir), "--out",
                        str(tmp_path), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert sorted(Path(p).name for p in res["figures"]) == sorted(
        [f"{k}_{p}.png" for k in ("rmse_vs_width", "heatmap") for p in ("attitude_local", "position_global")]
        + ["worst_mean_per_controller.png"])
    for s in res["summary"]:     # worst case over all widths, resolutions and oscillations of the rows
        sel = [x["rmse"] for x in rows if x["problem"] == s["problem"] and x["controller"] == s["controller"]]
        assert s["worst"] == max(sel) and s["n"] == len(sel)


def test_pivots_of_other_studies():
    t = rp.pivot_cells("t", "T", "c", [
        {"problem": "position_global", "oscillation": "double", "column": "SMC", "rmse": 0.123456, "rmse_unit": "mm"},
        {"problem": "attitude_local", "oscillation": "double", "column": "SMC", "rmse": 0.5, "rmse_unit": "deg"},
        {"problem": "attitude_local", "oscillation": "double", "column": "K2j", "rmse": 0.25, "rmse_unit": "deg"}])
    assert t.header == ["problem", "oscillation", "unit", "SMC", "K2j"]
    assert t.rows == [["attitude_local", "double", "deg", "0.5000", "0.2500"],
                      ["position_global", "double", "mm", "0.1235", "—"]]
    m = rp.pivot_nested("m", "M", "c", {"a": {"K22": 0.5, "PID": 2.0}, "b": {"K22": 0.75}, "details": {}})
    assert m.header == ["controller", "a", "b"] and m.rows == [["PID", "2", "—"], ["K22", "0.5", "0.75"]]
    assert rp.pivot_nested("m", "M", "c", {"a": {"K22": "x"}}) is None
