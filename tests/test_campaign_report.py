"""Report tables (obm_control.campaign.report) regenerated from a small campaign: every cited entry
equals its stored row; reruns give identical bytes; optional studies are detected at run time.
The book beside every number (issue 18), on synthetic rows: the ensemble cell format, the [p05, p95]
separation rule, the ratio notes outside 0.67–1.5, the book columns (none for Table 6.3 and §5.2.7),
readable headers with units, every design's own γ."""
import json
import math
import re
from pathlib import Path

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


LABEL_TO_PROBLEM = {v: k for k, v in rp.PROBLEM_LABEL.items()}


def check_cites(t, rows):
    """Each cited value is the stored row's RMSE in the table's format, and the Markdown shows it
    on the line of its row (every word of the row label, problems by their readable label)."""
    by_id = {r["cell_id"]: r for r in rows}
    assert t.cites
    md = t.markdown()
    for row_label, col, value, campaign, cid in t.cites:
        assert value == f"{by_id[cid]['rmse']:.4f}"
        words = [rp.problem_label(w) if w in rp.PROBLEM_LABEL else w for w in row_label.split()]
        assert any(value in line and all(f"| {w} |" in line for w in words) for line in md.splitlines()), row_label
    return by_id


def test_nominal_table_cites_its_rows(small):
    _, _, rows = small
    t = rp.table_nominal(rows, "small", "table_5_1", "nominal", ("attitude_local",))
    by_id = check_cites(t, rows)
    assert [r[:2] for r in t.rows] == [[o, c] for o in ("single", "double") for c in ("PID", "K1j", "K2j")]
    assert t.header == ["base motion", "controller", "attitude (local): RMSE [deg]", "attitude (local): book [deg]",
                        "attitude (local): ours/book [–]"]
    for _, col, _, _, cid in t.cites:
        r = by_id[cid]
        assert r["payload_width_mm"] == 5.0 and r["encoder_resolution_deg"] == 0.18 and col.endswith(r["oscillation"])
    # K1j on double is K12, found independently; the book value is the monograph's K1j, double, ratio beside it
    k12 = [r for r in rows if r["controller"] == "K12" and r["problem"] == "attitude_local"
           and r["payload_width_mm"] == 5.0 and r["encoder_resolution_deg"] == 0.18]
    book = rp.load_book()["rmse_table_5_1"]["double"]["attitude_local"][0]
    assert t.rows[4] == ["double", "K1j", f"{k12[0]['rmse']:.4f}", f"{book:g}", f"{k12[0]['rmse'] / book:.3f}"]
    assert "single run, no ensemble" in t.markdown()             # the small store has no ensembles


def test_robust_table_worst_and_mean(small):
    _, _, rows = small
    t = rp.table_robust(rows, "small")
    check_cites(t, rows)
    for line in t.rows:
        prob, ctrl, worst, mean = line[:4]
        sel = [r["rmse"] for r in rows if r["problem"] == LABEL_TO_PROBLEM[prob] and r["controller"] == ctrl
               and r["encoder_resolution_deg"] == 0.18]
        assert worst == f"{max(sel):.4f}" and mean == f"{math.fsum(sel) / len(sel):.4f}" and line[-1] == str(len(sel))


def test_resolution_table(small):
    _, _, rows = small
    t = rp.table_resolution(rows, "small")
    check_cites(t, rows)
    assert t.header[3:] == ["0.18° encoders: RMSE [deg; mm for position]", "0.36° encoders: RMSE [deg; mm for position]"]
    assert len(t.rows) == 2 * 3          # problems x (PID, K12/K22 on double ... K11/K21 on single)
    assert not any("book" in h for h in t.header)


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
    assert t.rows == [["K1b1red", "0.93", "0.9", "—¹", "—"]]        # the book prints full-order μ only
    assert rp.table_orders(designs).rows[-1][:2] == ["K1b1red", "12"]
    monkeypatch.setattr(rp, "SCRIPTS", tmp_path)
    assert "Not available" in rp.table_smc().markdown()
    (tmp_path / "smc_study.py").write_text(
        "import argparse, json\nap = argparse.ArgumentParser()\nap.add_argument('--table')\nap.add_argument('--ensemble')\n"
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
    assert p.rows[0] == ["FP", f"{json.loads(best['controller.gains'])['FP'][0]:.6g}", "0.32", "N m/rad"]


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
    assert t.header == ["problem", "base motion", "unit", "SMC: RMSE [deg; mm for position]", "K2j: RMSE [deg]"]
    assert t.rows == [["attitude (local)", "double", "deg", "0.5000", "0.2500"],
                      ["position (global)", "double", "mm", "0.1235", "—"]]
    m = rp.pivot_nested("m", "M", "c", {"a": {"K22": 0.5, "PID": 2.0}, "b": {"K22": 0.75}, "details": {}})
    assert m.header == ["controller", "a", "b"] and m.rows == [["PID", "2", "—"], ["K22", "0.5", "0.75"]]
    assert rp.pivot_nested("m", "M", "c", {"a": {"K22": "x"}}) is None


# ------------------------------------------------------------------ the book beside every number (issue 18)
ROOT = Path(__file__).resolve().parents[1]
BOOK = rp.load_book()
#: a code key in a header: snake_case or a study's column key (robust_stability, rp_no_wn, SMC-RSSI_0.18deg…)
CODE_KEY = re.compile(r"[A-Za-z0-9.]_[A-Za-z0-9.]{2,}")
CATEGORICAL = {"controller", "problem", "base motion", "unit", "configuration", "base-motion model", "quantity"}
J = {"single": "1", "double": "2", "bretschneider": "3"}


def synthetic_rows(ensemble=None, problems=tuple(rp.PROBLEM_ORDER), widths=(5.0,), res=(0.18,), value=None):
    """Campaign-like rows for PID, K1j, K2j, K1bjred, K2bjred on every base motion.

    ``ensemble(row) -> (n, median, p05, p95)`` adds the ensemble columns; ``value(p, o, ctrl, w, x)`` the rmse."""
    rows = []
    for p in problems:
        for o in ("single", "double", "bretschneider"):
            for c in ("PID", f"K1{J[o]}", f"K2{J[o]}", f"K1b{J[o]}red", f"K2b{J[o]}red"):
                for w in widths:
                    for x in res:
                        v = value(p, o, c, w, x) if value else 0.1 + 0.01 * len(rows)
                        r = {"problem": p, "oscillation": o, "controller": c, "payload_width_mm": float(w),
                             "encoder_resolution_deg": float(x), "rmse": v, "sampling_period": 0.01,
                             "rmse_unit": "mm" if p == "position_global" else "deg", "cell_id": f"id{len(rows)}"}
                        if ensemble:
                            n, med, lo, hi = ensemble(r)
                            r.update(ensemble_n=n, rmse_median=med, rmse_p05=lo, rmse_p95=hi,
                                     rmse_min=None if med is None else lo * 0.9, rmse_max=None if med is None else hi * 1.1)
                        rows.append(r)
    return rows


def cells_of(t, row_key):
    """{header: cell} of the table row whose first cells are ``row_key``."""
    line = next(r for r in t.rows if r[:len(row_key)] == list(row_key))
    return dict(zip(t.header, line))


def test_ensemble_cell_format():
    assert rp.sig(0.052134) == "0.05213" and rp.sig(0.1) == "0.1000" and rp.sig(12.3) == "12.30"
    s = rp.rmse_of({"rmse": 0.05, "ensemble_n": 20, "rmse_median": 0.052134, "rmse_p05": 0.04, "rmse_p95": 0.0612345})
    assert (s.n, s.text()) == (20, "0.05213 [0.04000–0.06123]")
    assert rp.rmse_of({"rmse": 0.05, "ensemble_n": 0, "rmse_median": None}).text() == "0.0500"   # n = 0: the run
    assert rp.rmse_of({"rmse": 0.05}).text() == "0.0500"                                          # old store
    # a nominal table with ensembles: median [p05–p95], book beside it, ratio = median / book
    rows = synthetic_rows(lambda r: (16, 2 * r["rmse"], 1.5 * r["rmse"], 2.5 * r["rmse"]))
    t = rp.table_nominal(rows, "c", "table_5_1", "T", ("attitude_local", "attitude_global"), BOOK)
    r = next(x for x in rows if x["controller"] == "K12" and x["problem"] == "attitude_local")
    book = BOOK["rmse_table_5_1"]["double"]["attitude_local"][0]
    c = cells_of(t, ("double", "K1j"))
    assert c["attitude (local): RMSE median [p05–p95] [deg]"] == \
        f"{rp.sig(2 * r['rmse'])} [{rp.sig(1.5 * r['rmse'])}–{rp.sig(2.5 * r['rmse'])}]"
    assert c["attitude (local): book [deg]"] == f"{book:g}"
    assert c["attitude (local): ours/book [–]"] == f"{2 * r['rmse'] / book:.3f}"
    md = t.markdown()
    assert "ensemble of n = 16 runs" in md and "single run, no ensemble" not in md
    # the same rows without the ensemble columns: the single run, said so visibly
    old = [{k: v for k, v in x.items() if not k.startswith(("ensemble", "rmse_")) or k == "rmse_unit"} for x in rows]
    t0 = rp.table_nominal(old, "c", "table_5_1", "T", ("attitude_local", "attitude_global"), BOOK)
    assert cells_of(t0, ("double", "K1j"))["attitude (local): RMSE [deg]"] == f"{r['rmse']:.4f}"
    assert "**single run, no ensemble:**" in t0.markdown() and "beats" not in t0.markdown()
    # mixed: the cells without an ensemble are marked
    mixed = rp.table_nominal(rows[:3] + old[3:], "c", "table_5_1", "T", ("attitude_local",), BOOK)
    assert "†" in mixed.markdown() and "Cells marked †" in mixed.markdown()


def test_separation_rule():
    a, b = rp.Rmse(0.05, 0.045, 0.055, 20), rp.Rmse(0.07, 0.065, 0.075, 20)
    assert rp.compare("K1j", a, "K2j", b) == "K1j beats K2j"
    assert rp.compare("K2j", b, "K1j", a) == "K1j beats K2j"
    c = rp.Rmse(0.058, 0.050, 0.066, 20)                      # medians differ, intervals overlap
    assert rp.compare("K1j", a, "K2j", c) == "K1j and K2j indistinguishable"
    touch = rp.Rmse(0.06, 0.055, 0.07, 20)                    # p95 of a == p05: not separated
    assert rp.compare("K1j", a, "K2j", touch) == "K1j and K2j indistinguishable"
    assert "not compared" in rp.compare("K1j", a, "K2j", rp.Rmse(0.07))
    # in a table: best against the runner-up per column, "beats" only where the intervals separate

    def ens(r):
        key = (r["oscillation"], rp.family(r["controller"], r["oscillation"]))
        med = {("single", "K1j"): 0.05, ("single", "K2j"): 0.07, ("double", "K1j"): 0.05, ("double", "K2j"): 0.055}
        m = med.get(key, 0.5)
        half = 0.005 if key[0] == "single" else 0.01
        return 20, m, m - half, m + half
    t = rp.table_nominal(synthetic_rows(ens, problems=("attitude_local",)), "c", "table_5_1", "T",
                         ("attitude_local",), BOOK)
    line = t.comparison
    assert "attitude (local), single: K1j beats K2j" in line
    assert "attitude (local), double: K1j and K2j indistinguishable" in line
    assert line.count("beats") == 2                           # single: K1j beats K2j, Bretschneider: the tie-break
    assert line in t.markdown()
    rob = rp.table_robust(synthetic_rows(ens, problems=("attitude_local",)), "c")
    assert rob.comparison.startswith("Comparison") and "worst case" in rob.comparison


def test_ratio_note_outside_the_band_links_findings():
    book = {"rmse_table_5_1": {"_cols": ["K1j", "K1bj_red", "K2j", "K2bj_red"],
                               "single": {"attitude_local": [0.05, 0.2, 0.2, 0.2]}},
            "mu_table_4_3": {"Paug1b": [0.6, 0.5, 0.5]}}
    rows = synthetic_rows(problems=("attitude_local",),
                          value=lambda p, o, c, w, x: {"K11": 0.1, "K21": 0.2, "K1b1red": 0.3, "K2b1red": 0.15}.get(c, 1))
    t = rp.table_nominal(rows, "c", "table_5_1", "T", ("attitude_local",), book)
    # K1j 0.1 / 0.05 = 2 (note); K2j 0.2 / 0.2 = 1, K1bjred 0.3 / 0.2 = 1.5 (edge, inside), K2bjred 0.75 (inside)
    assert t.notes == ["K1j on attitude (local), single: RMSE is 2.000× the book: see "
                       "[findings](../findings.md#book-tables-5-1-5-2)."]
    assert "- K1j on attitude (local), single: RMSE is 2.000× the book" in t.markdown()
    m = rp.table_mu({"K1b1": {"mu_upper": 0.9, "mu_lower": 0.9}, "K1b2": {"mu_upper": 0.334, "mu_lower": 0.3}}, book)
    assert m.notes == ["K1b2 μ is 0.668× the book: see [findings](../findings.md#book-table-4-3)."]  # 1.5: none
    # every anchor the notes link to exists in docs/findings.md
    findings = (ROOT / "docs" / "findings.md").read_text()
    for anchor in set(rp.BOOK_ANCHOR.values()) | {"book-values"}:
        assert f'<a id="{anchor}"></a>' in findings, anchor


def synthetic_designs():
    d = {f"K{c}{j}": {"gamma": 0.1, "gamma_opt": 0.09, "gamma_bound": 0.099, "configuration": c, "order": 6,
                      "oscillation_model": rp.OSC_LABEL[m].lower()}
         for c in "12" for j, m in zip("123", J)}
    for c in "12":
        for j, m in zip("123", J):
            for red in ("", "red"):
                d[f"K{c}b{j}{red}"] = {"gamma": 1.5, "mu_upper": 0.8, "mu_lower": 0.79, "configuration": f"{c}b",
                                       "oscillation_model": m, "order": 12 if red else 30, "mimo": True}
    return d


def smc_cells():
    cols = {"SMC-RSSI_0.18deg_5xTorque": (0.001, 0.18, 5.0), "SMC-RSSI_0.0018deg": (0.001, 0.0018, 1.0),
            "K2j_0.18deg": (0.01, 0.18, 1.0), "K2j_0.0018deg": (0.01, 0.0018, 1.0)}
    return [{"problem": p, "oscillation": o, "column": c, "rmse": 0.1, "rmse_unit": "mm" if p[0] == "p" else "deg",
             "sampling_period": ts, "resolution_deg": res, "torque_limit_scale": tls}
            for p in rp.PROBLEM_ORDER for o in J for c, (ts, res, tls) in cols.items()]


def muc_data():
    names = [f"K{c}{j}" for c in "12" for j in "123"] + [f"K{c}b{j}{r}" for c in "12" for j in "123" for r in ("", "red")]
    data = {a: {n: 0.5 + 0.01 * i for i, n in enumerate(names)} for a in rp.MUC_ANALYSES}
    data["details"] = {a: {n: {"lmi_feasible": n != "K11"} for n in names} for a in rp.MUC_ANALYSES}
    return data


def book_tables():
    from obm_plant.params import load_rig_params
    designs = synthetic_designs()
    rows = synthetic_rows(widths=(0.0, 5.0, 10.0))
    return {"4.1": rp.table_polytope(load_rig_params(), BOOK), "4.2": rp.table_gamma(designs, BOOK),
            "4.3": rp.table_mu(designs, BOOK), "4.4": rp.table_orders(designs, BOOK),
            "4.7": rp.muc_table("table_4_7", "T", "c", muc_data(), BOOK),
            "5.1": rp.table_nominal(rows, "c", "table_5_1", "T", ("attitude_local", "attitude_global"), BOOK),
            "5.2": rp.table_nominal(rows, "c", "table_5_2", "T", ("position_global",), BOOK)}


def test_book_column_beside_every_book_cell():
    t = book_tables()
    # 4.1: every printed entry, ratio beside it
    q = {r[0]: r for r in t["4.1"].rows}
    for m in ("dI1", "dI2"):
        for i in range(2):
            for j in range(2):
                assert q[f"Δ{m[1:]} entry ({i + 1},{j + 1})"][2] == f"{BOOK[m][i][j]:g}"
    for k, v in BOOK["dI_range_abs"].items():
        assert q[f"max |ΔI{k[2:]}| over the set"][2] == f"{v:g}"
    assert q["ε1 [4.49]"][2] == f"{BOOK['eps1']:g}" and q["ε2 [4.50]"][2] == f"{BOOK['eps2']:g}"
    assert all(re.fullmatch(r"\d+\.\d{3,}", r[3]) for r in t["4.1"].rows)
    # 4.2, 4.3, 4.4
    for c, vals in BOOK["gamma_table_4_2"].items():
        for j, v in enumerate(vals):
            assert cells_of(t["4.2"], (f"K{c[-1]}{j + 1}",))["book γ [–]"] == f"{v:g}"
    for c, vals in BOOK["mu_table_4_3"].items():
        for j, v in enumerate(vals):
            assert cells_of(t["4.3"], (f"K{c[-2]}b{j + 1}",))["book μ [–]"] == f"{v:g}"
    for n, v in BOOK["orders_table_4_4"].items():
        assert cells_of(t["4.4"], (n,))["book order [states]"] == f"{v:g}"
    # 4.7–4.9: every family the book prints, * on the values the LMI did not certify
    for a, (label, tab) in rp.MUC_ANALYSES.items():
        bk = next(v for k, v in BOOK.items() if k.startswith("mu_c_table") and k.endswith(a))
        for fam, vals in bk.items():
            for j, v in enumerate(vals):
                name = fam.replace("j", str(j + 1)).replace("_red", "red")
                assert cells_of(t["4.7"], (name,))[f"book ({tab}) [–]"] == f"{v:g}", (a, name)
    assert cells_of(t["4.7"], ("K11",))["μc robust stability (4.7) [–]"].endswith("*")
    assert not cells_of(t["4.7"], ("K12",))["μc robust stability (4.7) [–]"].endswith("*")
    assert "not certified" in t["4.7"].markdown()
    # 5.1, 5.2: the book's Table 5.1 for the four families, PID from its Table 5.2 (double only)
    tb = BOOK["rmse_table_5_1"]
    for o in J:
        for p in rp.PROBLEM_ORDER:
            tab = t["5.2"] if p == "position_global" else t["5.1"]
            for fam, v in zip(tb["_cols"], tb[o][p]):
                c = cells_of(tab, (rp.osc_label(o), fam.replace("_red", "red")))
                assert c[f"{rp.problem_label(p)}: book [{'mm' if p[0] == 'p' else 'deg'}]"] == f"{v:g}"
            c = cells_of(tab, (rp.osc_label(o), "PID"))[f"{rp.problem_label(p)}: book [{'mm' if p[0] == 'p' else 'deg'}]"]
            if o == "double":
                assert c == f"{BOOK['rmse_table_5_2_double']['PID'][p]:g}²"
            else:
                assert c == "—¹"
    assert "hardware experiment" in t["5.1"].markdown() and "0.1842" in t["5.1"].markdown()


def test_no_book_column_for_table_6_3_and_5_2_7():
    smc = rp.pivot_cells("table_6_3", "T", "c", smc_cells())
    res = rp.table_resolution(synthetic_rows(res=(0.0, 0.18, 0.36)), "c")
    rob = rp.table_robust(synthetic_rows(widths=(0.0, 5.0)), "c")
    for t in (smc, res, rob):
        assert not any("book" in h for h in t.header) and not t.notes
    # Table 6.3: readable columns with the sampling periods, stated where they differ
    assert smc.header[3:] == [
        "SMC-RSSI, 0.18° encoders, 5× torque limits, Ts = 1 ms: RMSE [deg; mm for position]",
        "SMC-RSSI, 0.0018° encoders, Ts = 1 ms: RMSE [deg; mm for position]",
        "K2j, 0.18° encoders, Ts = 10 ms: RMSE [deg; mm for position]",
        "K2j, 0.0018° encoders, Ts = 10 ms: RMSE [deg; mm for position]"]
    assert smc.note.endswith(" Sampling periods differ: SMC-RSSI at Ts = 1 ms, K2j at Ts = 10 ms.")
    assert smc.note.startswith("**single run, no ensemble:**")
    ens = [dict(c, ensemble_n=16, rmse_median=0.1, rmse_p05=0.09, rmse_p95=0.125) for c in smc_cells()]
    t = rp.pivot_cells("table_6_3", "T", "c", ens)
    assert all(r[3:] == ["0.1000 [0.09000–0.1250]"] * 4 for r in t.rows)
    assert t.note.startswith("Each cell: median [p05–p95] over an ensemble of n = 16 runs")
    assert res.header[3] == "ideal encoder (0°): RMSE [deg; mm for position]"


def test_no_code_key_and_a_unit_in_every_header():
    tabs = list(book_tables().values()) + [
        rp.pivot_cells("table_6_3", "T", "c", smc_cells()),
        rp.table_resolution(synthetic_rows(res=(0.0, 0.18)), "c"),
        rp.table_robust(synthetic_rows(widths=(0.0, 5.0)), "c"),
        rp.table_nominal(synthetic_rows(lambda r: (8, r["rmse"], r["rmse"] * 0.9, r["rmse"] * 1.1)), "c",
                         "table_5_1", "T", ("attitude_local", "attitude_global"), BOOK)]
    old = ["robust_stability", "rp_no_wn", "attitude_local single [deg]", "SMC-RSSI_0.18deg_5xTorque", "K2j_0.0018deg"]
    assert all(CODE_KEY.search(h) for h in old)              # the check catches the old headers
    for t in tabs:
        for h in t.header:
            assert not CODE_KEY.search(h), (t.key, h)
            assert h in CATEGORICAL or re.search(r"\[[^\]]+\]$", h), (t.key, h)
        md = t.markdown()
        assert "nan" not in md
        lines = [x for x in md.splitlines() if x.startswith("|")]
        n = len(re.findall(r"(?<!\\)\|", lines[0]))
        assert all(len(re.findall(r"(?<!\\)\|", x)) == n for x in lines), t.key       # '|' in cells escaped


def test_gamma_of_every_design_is_its_own():
    designs = rp.design_files()
    t = rp.table_gamma(designs, BOOK)
    col = "γ = ‖F_l(P, K)‖∞, Δ = 0 (recomputed) [–]"
    assert "nan" not in t.markdown()
    for name, d in designs.items():
        if "gamma" not in d:
            continue
        c = cells_of(t, (name,))
        g = rp.nominal_gamma(d)
        assert g is not None and c[col] == f"{g:.6g}", name
        if "mu_upper" not in d:                               # γ-iteration: the file's gamma, recomputed
            assert g == pytest.approx(d["gamma"], rel=1e-6)
            assert c["γ_opt [–]"] == f"{d['gamma_opt']:.6g}"
        else:
            assert c["γ_opt [–]"].startswith("—") and c["book γ [–]"].startswith("—")
            if name.endswith("red"):
                assert c["scaled ‖D F_l D⁻¹‖∞, D–K (design file) [–]"].startswith("—")
    # the reduced design's γ is its own, not the full design's (they agree to 1e-5 now that the
    # truncations are good, so the check is that they are two computations: not bit-equal anywhere)
    pairs = [(designs[n + "red"], designs[n]) for n in ("K1b1", "K1b2", "K1b3", "K2b1", "K2b2", "K2b3")]
    assert all(rp.nominal_gamma(r) != rp.nominal_gamma(f) for r, f in pairs)
    assert max(abs(rp.nominal_gamma(r) / rp.nominal_gamma(f) - 1) for r, f in pairs) > 1e-6
    assert rp.nominal_gamma({"gamma": 1.0}) is None


def test_estimation_table_prints_median_and_interval_over_seeds(tmp_path, monkeypatch):
    monkeypatch.setattr(rp, "SCRIPTS", tmp_path)
    summary = {"A1": {"proposed": {"median": [1.5, 2.0], "p05": [1.25, 1.75], "p95": [1.75, 2.5]}}}
    (tmp_path / "estimation_study.py").write_text(
        "import argparse, json\nap = argparse.ArgumentParser()\nap.add_argument('--seeds')\n"
        "ap.add_argument('--json', action='store_true')\na = ap.parse_args()\nassert int(a.seeds) >= 16\n"
        f"print(json.dumps({{'runs': [{{'periods': [1, 'all']}}], 'summary': {summary!r}}}))\n")
    t = rp.table_estimation()
    assert t.rows == [["A1", "proposed", "1.500 [1.250–1.750]", "2.000 [1.750–2.500]"]]
    assert t.header[2:] == ["period 1: RMSE median [p05–p95] [deg]", "all periods: RMSE median [p05–p95] [deg]"]
