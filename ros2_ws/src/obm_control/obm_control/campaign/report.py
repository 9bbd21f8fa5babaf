"""The reproduction report (``scripts/report.py``): the monograph's result tables, generated.

Every table names the command that produced it and, for campaign tables, the rows: the Markdown
shows the values, ``<table>.csv`` next to it lists (row, column, value, campaign, cell_id) for each
entry, so a value can be traced to its stored run. What the project cannot reproduce yet is
detected at run time and reported as such (design files without ``mu_upper``, no
``scripts/smc_study.py``, no ``--muc`` in ``scripts/robustness_report.py``); once those exist a
rerun fills the tables without code changes.

Deterministic: fixed float formats, rows in a fixed order, no dates; PNGs without metadata.
"""
from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from obm_plant.paths import config_dir

from .analysis import OSC_ORDER, PROBLEM_ORDER, controller_key, ok_rows, worst_and_mean

ROOT = Path(__file__).resolve().parents[5]
SCRIPTS = ROOT / "scripts"
NOMINAL_WIDTH = 5.0
NOMINAL_RES = 0.18


@dataclass
class Table:
    """A result table: Markdown cells plus, for campaign tables, the cited rows."""

    key: str                      # file stem, e.g. table_5_1
    title: str
    command: str
    header: list
    rows: list = field(default_factory=list)         # lists of strings
    cites: list = field(default_factory=list)        # (row label, column label, value str, campaign, cell_id)
    note: str = ""
    figures: list = field(default_factory=list)      # PNG file names

    def markdown(self) -> str:
        out = [f"### {self.title}", "", f"Command: `{self.command}`", ""]
        if self.note:
            out += [self.note, ""]
        if self.rows:
            out.append("| " + " | ".join(self.header) + " |")
            out.append("|" + "|".join("---" for _ in self.header) + "|")
            out += ["| " + " | ".join(r) + " |" for r in self.rows]
            out.append("")
        if self.cites:
            out += [f"Rows: `{self.key}.csv` (campaign cell_id of every entry).", ""]
        out += [f"![{f}]({f})" for f in self.figures] + ([""] if self.figures else [])
        return "\n".join(out)

    def csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["row", "column", "value", "campaign", "cell_id"])
        w.writerows(self.cites)
        return buf.getvalue()


def f4(x) -> str:
    return "—" if x is None else f"{x:.4f}"


def unavailable(key, title, command, why) -> Table:
    return Table(key, title, command, [], note=f"**Not available yet:** {why}")


# ------------------------------------------------------------------ design tables (4.1–4.4, 4.7–4.9)
def design_files(directory: Path | None = None) -> dict:
    """{name: parsed JSON} of config/controllers/*.json, sorted by name."""
    d = directory or config_dir() / "controllers"
    out = {}
    for p in sorted(d.glob("*.json")):
        try:
            out[p.stem] = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
    return out


def table_polytope(nominal) -> Table:
    from ..design.inertia import inertia_uncertainty
    u = inertia_uncertainty(nominal).as_dict()
    t = Table("table_4_1", "Table 4.1 — inertia uncertainty polytope (ΔI1, ΔI2, fit ε1, ε2)",
              "scripts/robustness_report.py --json", ["quantity", "value"])

    def mat(m):
        return "[" + "; ".join(" ".join(f"{v:.6e}" for v in row) for row in _as_rows(m)) + "]"
    t.rows = [["ΔI1 [kg m²]", mat(u["dI1"])], ["ΔI2 [kg m²]", mat(u["dI2"])],
              ["ε1 [4.49]", f"{u['eps1']:.6e}"], ["ε2 [4.50]", f"{u['eps2']:.6e}"]]
    for k in sorted(u["dI_range"]):
        lo, hi = u["dI_range"][k]
        t.rows.append([f"range {k} [kg m²]", f"{lo:.6e} … {hi:.6e}"])
    return t


def _as_rows(m):
    if m and isinstance(m[0], list):
        return m
    n = int(round(len(m) ** 0.5))
    return [m[i * n:(i + 1) * n] for i in range(n)] if n * n == len(m) else [m]


def table_gamma(designs: dict) -> Table:
    t = Table("table_4_2", "Table 4.2 — γ of the H∞ designs", "scripts/design_controllers.py --json",
              ["controller", "γ", "γ_opt", "γ bound", "configuration", "oscillation model"])
    for name, d in designs.items():
        if "gamma" in d:
            t.rows.append([name, f"{d['gamma']:.6g}", f"{d.get('gamma_opt', float('nan')):.6g}",
                           f"{d.get('gamma_bound', float('nan')):.6g}", str(d.get("configuration", "")),
                           str(d.get("oscillation_model", ""))])
    return t


def table_mu(designs: dict) -> Table:
    rows = [[n, f"{d['mu_upper']:.6g}", f"{d['mu_lower']:.6g}" if "mu_lower" in d else "—"]
            for n, d in designs.items() if isinstance(d.get("mu_upper"), (int, float))]
    if not rows:
        return unavailable("table_4_3", "Table 4.3 — μ of the D–K designs", "scripts/design_controllers.py",
                           "no design file in config/controllers/ carries a `mu_upper` key (the D–K / μ designs "
                           "K1bjred, K2bjred write it).")
    return Table("table_4_3", "Table 4.3 — μ of the D–K designs (upper/lower bound)",
                 "scripts/design_controllers.py (D–K designs)", ["controller", "μ upper", "μ lower"], rows)


def table_orders(designs: dict) -> Table:
    t = Table("table_4_4", "Table 4.4 — controller orders", "scripts/design_controllers.py --json",
              ["controller", "order", "removed poles", "full order"])
    for name, d in designs.items():
        if "order" in d:
            removed = len(d.get("removed_poles") or [])
            full = d.get("order_full", d.get("full_order", d["order"] + removed))
            t.rows.append([name, str(d["order"]), str(removed), str(full)])
    return t


def _help(script: str) -> str:
    p = SCRIPTS / script
    if not p.is_file():
        return ""
    r = subprocess.run([sys.executable, str(p), "--help"], capture_output=True, text=True, timeout=120)
    return r.stdout if r.returncode == 0 else ""


def _run_json(args: list, timeout=1800):
    r = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    if r.returncode != 0:
        raise RuntimeError((r.stderr.strip().splitlines() or ["failed"])[-1])
    return json.loads(r.stdout)


def generic_table(key, title, command, data) -> Table:
    """A table from a JSON result of another script: a list of flat dicts → columns = keys; a dict →
    (key, value) rows. Floats with 4 significant decimals."""
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, (list, dict)):
            return json.dumps(v, sort_keys=True)
        return str(v)
    if isinstance(data, dict) and isinstance(data.get("rows"), list):
        data = data["rows"]
    if isinstance(data, list) and data and all(isinstance(r, dict) for r in data):
        cols = list(dict.fromkeys(k for r in data for k in r))
        return Table(key, title, command, cols, [[fmt(r.get(c, "")) for c in cols] for r in data])
    if isinstance(data, dict):
        return Table(key, title, command, ["key", "value"], [[k, fmt(data[k])] for k in sorted(data)])
    return Table(key, title, command, ["value"], [[fmt(data)]])


def pivot_nested(key, title, command, data: dict) -> Table | None:
    """{column: {row: number}} (e.g. μc per analysis and controller) as rows × columns; None otherwise."""
    cols = [c for c in data if c != "details" and isinstance(data[c], dict)]
    if not cols or not all(isinstance(v, (int, float)) for c in cols for v in data[c].values()):
        return None
    rows = sorted({r for c in cols for r in data[c]}, key=controller_key)
    return Table(key, title, command, ["controller", *cols],
                 [[r, *(f"{data[c][r]:.4g}" if r in data[c] else "—" for c in cols)] for r in rows])


def pivot_cells(key, title, command, cells: list) -> Table | None:
    """[{problem, oscillation, column, rmse, rmse_unit}, …] (Table 6.3 layout) as (problem, oscillation) × column."""
    need = ("problem", "oscillation", "column", "rmse")
    if not cells or not all(isinstance(c, dict) and all(k in c for k in need) for c in cells):
        return None
    cols = list(dict.fromkeys(c["column"] for c in cells))
    keys = sorted({(c["problem"], c["oscillation"]) for c in cells},
                  key=lambda k: (PROBLEM_ORDER.index(k[0]) if k[0] in PROBLEM_ORDER else 9,
                                 OSC_ORDER.index(k[1]) if k[1] in OSC_ORDER else 9, k))
    val = {(c["problem"], c["oscillation"], c["column"]): c for c in cells}
    t = Table(key, title, command, ["problem", "oscillation", "unit", *cols])
    for p, o in keys:
        unit = next((c.get("rmse_unit", "") for c in cells if c["problem"] == p and c["oscillation"] == o), "")
        t.rows.append([p, o, unit, *(f4(val[(p, o, c)]["rmse"]) if (p, o, c) in val else "—" for c in cols)])
    return t


def table_muc() -> Table:
    cmd = "scripts/robustness_report.py --muc --json"
    if "--muc" not in _help("robustness_report.py"):
        return unavailable("table_4_7", "Tables 4.7–4.9 — μc of the closed loops", cmd,
                           "`scripts/robustness_report.py` has no `--muc` option yet (μ analysis of the closed loops).")
    try:
        data = _run_json([str(SCRIPTS / "robustness_report.py"), "--muc", "--json"])
    except (RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:
        return unavailable("table_4_7", "Tables 4.7–4.9 — μc of the closed loops", cmd, f"the command failed: {exc}")
    data = data.get("muc", data) if isinstance(data, dict) else data
    title = "Tables 4.7–4.9 — μc of the closed loops"
    return (isinstance(data, dict) and pivot_nested("table_4_7", title, cmd, data)) or \
        generic_table("table_4_7", title, cmd, data)


def table_smc() -> Table:
    cmd = "scripts/smc_study.py --table 6.3 --json"
    h = _help("smc_study.py")
    if not h or "--table" not in h:
        return unavailable("table_6_3", "Table 6.3 — sliding-mode controllers", cmd,
                           "`scripts/smc_study.py` with `--table 6.3 --json` does not exist yet (SMC laws).")
    try:
        data = _run_json([str(SCRIPTS / "smc_study.py"), "--table", "6.3", "--json"])
    except (RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:
        return unavailable("table_6_3", "Table 6.3 — sliding-mode controllers", cmd, f"the command failed: {exc}")
    title = "Table 6.3 — sliding-mode controllers"
    cells = data.get("cells") if isinstance(data, dict) else None
    return pivot_cells("table_6_3", title, cmd, cells) or generic_table("table_6_3", title, cmd, data)


def table_estimation() -> Table:
    cmd = "scripts/estimation_study.py --json"
    title = "Chapter 7 — base-angle estimator RMSE per period [deg]"
    if not (SCRIPTS / "estimation_study.py").is_file():
        return unavailable("table_7", title, cmd, "`scripts/estimation_study.py` does not exist.")
    try:
        cases = _run_json([str(SCRIPTS / "estimation_study.py"), "--json"])
    except (RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:
        return unavailable("table_7", title, cmd, f"the command failed: {exc}")
    cases = cases if isinstance(cases, list) else [cases]
    periods = cases[0]["periods"]
    t = Table("table_7", title, cmd, ["case", "method", *periods])
    for c in cases:
        for method in ("proposed", "best_single", "worst_single", "integral_only"):
            if method in c:
                t.rows.append([c["case"], method.replace("_", " "), *(f"{v:.4f}" for v in c[method])])
    return t


# ------------------------------------------------------------------ campaign tables (5.1, 5.2, §5.2.7)
def family(name: str, oscillation: str) -> str:
    """K12 on 'double' → 'K1j'; K1b2red → 'K1bjred'; other names unchanged (PID, SMC-…)."""
    j = {"single": "1", "double": "2", "bretschneider": "3"}.get(oscillation)
    if j and name.startswith("K"):
        if len(name) == 3 and name[2] == j:
            return name[:2] + "j"
        if name.endswith(f"b{j}red"):
            return name[: -len(f"{j}red")] + "jred"
    return name


def _select(rows, **eq):
    return [r for r in rows if all(abs(r.get(k, float("nan")) - v) < 1e-12 if isinstance(v, float) else r.get(k) == v
                                   for k, v in eq.items())]


def table_nominal(rows, campaign: str, key: str, title: str, problems) -> Table:
    """Nominal RMSE (5 mm, 0.18° encoders): rows controller families, columns problem × oscillation."""
    sel = _select(rows, payload_width_mm=NOMINAL_WIDTH, encoder_resolution_deg=NOMINAL_RES)
    sel = [r for r in sel if r["problem"] in problems]
    cols = [(p, o) for p in problems for o in OSC_ORDER if any(r["problem"] == p and r["oscillation"] == o for r in sel)]
    fams = sorted({family(r["controller"], r["oscillation"]) for r in sel}, key=controller_key)
    unit = sel[0]["rmse_unit"] if sel else ""
    t = Table(key, title, f"scripts/campaign.py {campaign}", ["controller", *(f"{p} {o} [{unit}]" for p, o in cols)],
              note=f"RMSE ē of §6 at payload width {NOMINAL_WIDTH:g} mm, encoders {NOMINAL_RES:g}°; "
                   f"campaign `{campaign}` rows with payload_width_mm = {NOMINAL_WIDTH:g}.")
    for fam in fams:
        line = [fam]
        for p, o in cols:
            hit = [r for r in sel if r["problem"] == p and r["oscillation"] == o
                   and family(r["controller"], o) == fam]
            if hit:
                v = f4(hit[0]["rmse"])
                line.append(v)
                t.cites.append((fam, f"{p} {o}", v, campaign, hit[0]["cell_id"]))
            else:
                line.append("—")
        t.rows.append(line)
    return t


def table_robust(rows, campaign: str) -> Table:
    """Worst-case and mean RMSE over payload widths 0–10 mm per problem and controller."""
    sel = _select(rows, encoder_resolution_deg=NOMINAL_RES)
    t = Table("table_robust", "Robustness — worst-case and mean RMSE over payload widths 0–10 mm",
              f"scripts/campaign.py {campaign}; scripts/campaign_plots.py <out> --out DIR",
              ["problem", "controller", "worst", "mean", "unit", "worst at (oscillation, width mm)", "runs"],
              note="Per problem and controller over every width and the oscillations the controller flies "
                   "(Kij only on oscillation j).")
    for (prob, ctrl), v in worst_and_mean(sel).items():
        at = v["worst_at"]
        t.rows.append([prob, ctrl, f4(v["worst"]), f4(v["mean"]), v["unit"],
                       f"{at.get('oscillation')}, {at.get('payload_width_mm'):g}", str(v["n"])])
        worst = max((r for r in sel if r["problem"] == prob and r["controller"] == ctrl), key=lambda r: r["rmse"])
        t.cites.append((f"{prob} {ctrl}", "worst", f4(v["worst"]), campaign, worst["cell_id"]))
    return t


def table_resolution(rows, campaign: str, oscillation: str = "double") -> Table:
    sel = _select(rows, payload_width_mm=NOMINAL_WIDTH, oscillation=oscillation)
    res = sorted({r["encoder_resolution_deg"] for r in sel})
    t = Table("table_5_2_7", "§5.2.7 — encoder resolution study (RMSE at 5 mm, double oscillation)",
              f"scripts/campaign.py {campaign}", ["problem", "controller", *(f"{x:g}°" for x in res)],
              note="Columns: encoder resolution (0 = ideal encoder). RMSE in deg (attitude) or mm (position).")
    for prob in PROBLEM_ORDER:
        pr = [r for r in sel if r["problem"] == prob]
        for ctrl in sorted({r["controller"] for r in pr}, key=controller_key):
            line = [prob, ctrl]
            for x in res:
                hit = [r for r in pr if r["controller"] == ctrl and r["encoder_resolution_deg"] == x]
                v = f4(hit[0]["rmse"]) if hit else "—"
                line.append(v)
                if hit:
                    t.cites.append((f"{prob} {ctrl}", f"{x:g}", v, campaign, hit[0]["cell_id"]))
            t.rows.append(line)
    return t


# ------------------------------------------------------------------ gain searches (tune.py stores)
def table_tune(tune_dir: Path) -> list:
    from .store import read_table
    out = []
    fdir, pdir = tune_dir / "F", tune_dir / "pid"
    if (fdir / "results.parquet").is_file():
        rows = [r for r in ok_rows(read_table(fdir)) if r.get("F1") is not None]
        best = min(rows, key=lambda r: r["rmse"])
        t = Table("table_F", "F search [4.62] — direct search of the state feedback F",
                  "scripts/tune.py F --plot DIR", ["controller", "scenario", "F1", "F2", "‖e_s‖_F [deg]", "designs flown"],
                  note="Cost ‖e_s‖_F = RMSE·√802 over the steady-state samples (as design_controllers.py --search-F). "
                       f"The design file config/controllers/{best['controller']}.json has F = "
                       f"{_design_F(best['controller'])}.")
        v = f"{best['rmse'] * 802 ** 0.5:.4f}"
        t.rows.append([best["controller"], best["scenario"], f"{best['F1']:g}", f"{best['F2']:g}", v, str(len(rows))])
        t.cites.append(("best", "cost", v, "tune F", best["cell_id"]))
        out.append(t)
    else:
        out.append(unavailable("table_F", "F search [4.62]", "scripts/tune.py F --plot DIR",
                               f"no stored F search in {fdir} (run the command, then rerun the report)."))
    if (pdir / "results.parquet").is_file():
        rows = [r for r in ok_rows(read_table(pdir))]
        best = min(rows, key=lambda r: r["rmse"])
        g = json.loads(best["controller.gains"])
        t = Table("table_pid", "PID gains (§8) — optimised on attitude-global, double frequency",
                  "scripts/tune.py pid --plot DIR", ["gain", "joint 1", "joint 2"],
                  note=f"Best of {len(rows)} stored runs: ‖e_s‖_F = {best['rmse'] * 802 ** 0.5:.4f} deg "
                       f"(RMSE {best['rmse']:.4f} {best['rmse_unit']}).")
        for k in ("FP", "FD", "FI"):
            t.rows.append([k, f"{g[k][0]:.6g}", f"{g[k][1]:.6g}"])
        t.cites.append(("best", "rmse", f4(best["rmse"]), "tune pid", best["cell_id"]))
        out.append(t)
    else:
        out.append(unavailable("table_pid", "PID gains (§8)", "scripts/tune.py pid --plot DIR",
                               f"no stored PID search in {pdir} (run the command, then rerun the report)."))
    return out


def _design_F(name: str) -> str:
    d = design_files().get(name, {})
    return "(" + ", ".join(f"{v:g}" for v in d["F"]) + ")" if "F" in d else "—"


# ------------------------------------------------------------------ the report
def render(tables, intro: str = "") -> str:
    head = ["# Results of the obm project (generated)", "",
            "Generated by `scripts/report.py`; do not edit by hand — rerun it. Every table names its command; "
            "campaign tables list the cell_id of each entry in the CSV next to this file.", ""]
    return "\n".join(head + ([intro, ""] if intro else []) + [t.markdown() for t in tables]).rstrip() + "\n"


def write_report(tables, out: Path, intro: str = "") -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "README.md"]
    paths[0].write_text(render(tables, intro))
    for t in tables:
        if t.cites:
            p = out / f"{t.key}.csv"
            p.write_text(t.csv())
            paths.append(p)
    return paths
