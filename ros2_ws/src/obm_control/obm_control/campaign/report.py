"""The reproduction report (``obm report``): the monograph's result tables, generated.

Every table names the command that produced it and, for campaign tables, the rows: the Markdown
shows the values, ``<table>.csv`` next to it lists (row, column, value, campaign, cell_id) for each
entry, so a value can be traced to its stored run. A table or value whose inputs are absent (no
design file with ``mu_upper``, a missing study result) is detected at run time and reported as
unavailable with the reason (:func:`unavailable`, or a — cell with a footnote); a rerun fills it once
the inputs exist, without code changes.

The book beside every number: Tables 4.1–4.4, 4.7–4.9, 5.1 and 5.2 carry the
monograph's printed value (``config/book/book_values.json``) and the ratio ours/book next to each
cell; every ratio outside [0.67, 1.5] gets a sentence under its table linking to
``docs/findings.md``. Values are recomputed, not copied: γ of every design is its own closed-loop
norm (:func:`nominal_gamma`). Campaign RMSE cells print ``median [p05–p95]`` when the store has an
ensemble per cell (``ensemble_n > 0``), else the single unperturbed run, said so under the table;
"X beats Y" is stated only where the [p05, p95] intervals separate.

Deterministic: fixed float formats, rows in a fixed order, no dates; PNGs without metadata.
"""
from __future__ import annotations

import csv
import io
import json
import math
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from obm_plant.paths import config_dir

from .analysis import OSC_ORDER, PROBLEM_ORDER, controller_key, ok_rows

ROOT = Path(__file__).resolve().parents[5]
SCRIPTS = ROOT / "scripts"
NOMINAL_WIDTH = 5.0
NOMINAL_RES = 0.18

#: the monograph's printed values for the book column (config/book/book_values.json)
BOOK_FILE = ROOT / "config" / "book" / "book_values.json"
#: docs/findings.md as linked from docs/results/README.md
FINDINGS = "../findings.md"
#: ratios ours/book outside this band get a sentence and a findings link under their table
RATIO_BAND = (0.67, 1.5)
#: findings.md anchor per table key
BOOK_ANCHOR = {"table_4_1": "book-table-4-1", "table_4_2": "book-table-4-2", "table_4_3": "book-table-4-3",
               "table_4_4": "book-table-4-4", "table_4_7": "book-tables-4-7-4-9", "table_5_1": "book-tables-5-1-5-2",
               "table_5_2": "book-tables-5-1-5-2"}

PROBLEM_LABEL = {"attitude_local": "attitude (local)", "attitude_global": "attitude (global)",
                 "position_global": "position (global)"}
OSC_LABEL = {"none": "none", "single": "single", "double": "double", "bretschneider": "Bretschneider",
             "ship_roll": "ship roll"}
#: μc analyses: (header label, monograph table)
MUC_ANALYSES = {"robust_stability": ("μc robust stability", "4.7"),
                "rp_no_wn": ("μc robust performance without Wn", "4.8"),
                "rp_wn": ("μc robust performance with Wn", "4.9")}
#: unit of a header over rows of mixed problems
MIXED_UNIT = "deg; mm for position"
SUP = "¹²³⁴⁵⁶⁷⁸⁹"


def problem_label(p: str) -> str:
    return PROBLEM_LABEL.get(p, str(p).replace("_", " "))


def osc_label(o: str) -> str:
    return OSC_LABEL.get(o, str(o).replace("_", " "))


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
    footnotes: list = field(default_factory=list)    # (mark, text); cells carry the mark
    notes: list = field(default_factory=list)        # sentences under the table (ratios outside the band …)
    comparison: str = ""                             # one line: which controller beats which (RMSE tables)

    def footnote(self, text: str) -> str:
        """The superscript mark of footnote ``text`` (added once)."""
        for mark, t in self.footnotes:
            if t == text:
                return mark
        mark = SUP[sum(m in SUP for m, _ in self.footnotes)]
        self.footnotes.append((mark, text))
        return mark

    def flag(self, what: str, ratio: float | None) -> None:
        """A sentence under the table if ``ratio`` (ours/book) lies outside :data:`RATIO_BAND`."""
        if ratio is None or in_band(ratio):
            return
        anchor = BOOK_ANCHOR.get(self.key, "book-values")
        self.notes.append(f"{what} is {ratio_text(ratio)}× the book: see [findings]({FINDINGS}#{anchor}).")

    def markdown(self) -> str:
        out = [f"### {self.title}", "", f"Command: `{self.command}`", ""]
        if self.note:
            out += [self.note, ""]
        if self.rows:
            out.append("| " + " | ".join(map(_cell, self.header)) + " |")
            out.append("|" + "|".join("---" for _ in self.header) + "|")
            out += ["| " + " | ".join(map(_cell, r)) + " |" for r in self.rows]
            out.append("")
        for mark, text in self.footnotes:
            out += [("\\*" if mark == "*" else mark) + " " + text, ""]      # '* …' would be a list item
        if self.notes:
            out += ["Notes:", ""] + [f"- {n}" for n in self.notes] + [""]
        if self.comparison:
            out += [self.comparison, ""]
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


def _cell(text) -> str:
    """A Markdown table cell: '|' escaped (GFM)."""
    return re.sub(r"(?<!\\)\|", r"\\|", str(text))


def f4(x) -> str:
    return "—" if x is None else f"{x:.4f}"


def sig(x, n: int = 4) -> str:
    """``x`` with ``n`` significant digits, trailing zeros kept (0.05000, 1.234, 12.30)."""
    if x is None or not math.isfinite(x):
        return "—"
    s = f"{x:#.{n}g}"
    return s if "e" in s else s.rstrip(".")


def unavailable(key, title, command, why) -> Table:
    return Table(key, title, command, [], note=f"**Not available yet:** {why}")


# ------------------------------------------------------------------ the monograph's values
def load_book(path: Path | None = None) -> dict:
    """The monograph's printed values ({} if the file is missing: the book columns then say —)."""
    p = Path(path) if path else BOOK_FILE
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {}


def _book_or_default(book):
    return load_book() if book is None else book


def ratio(ours, book) -> float | None:
    if ours is None or book is None or not book or not math.isfinite(ours):
        return None
    return float(ours) / float(book)


def in_band(r: float) -> bool:
    return RATIO_BAND[0] <= r <= RATIO_BAND[1]


def ratio_text(r: float | None) -> str:
    """3 decimals, more where rounding would put a ratio outside the band on its edge (0.6696 → 0.6696)."""
    if r is None:
        return "—"
    for d in range(3, 7):
        s = f"{r:.{d}f}"
        if in_band(float(s)) == in_band(r):
            return s
    return s


def _num(x):
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


_NAME = re.compile(r"K([12])(b?)([123])(red)?")


def book_design_key(name: str):
    """K12 → ('K1j', 1); K1b3 → ('K1bj', 2); K2b1red → ('K2bj_red', 0) (book family, index j − 1)."""
    m = _NAME.fullmatch(name)
    if not m:
        return None
    c, b, j, red = m.groups()
    return f"K{c}{b}j" + ("_red" if red else ""), int(j) - 1


def book_gamma(book: dict, name: str):
    m = re.fullmatch(r"K([12])([123])", name)
    vals = (book.get("gamma_table_4_2") or {}).get(f"Paug{m.group(1)}") if m else None
    return _num(vals[int(m.group(2)) - 1]) if vals else None


def book_mu(book: dict, name: str):
    m = re.fullmatch(r"K([12])b([123])", name)            # the book prints full-order designs only
    vals = (book.get("mu_table_4_3") or {}).get(f"Paug{m.group(1)}b") if m else None
    return _num(vals[int(m.group(2)) - 1]) if vals else None


def book_muc(book: dict, analysis: str, name: str):
    table = next((v for k, v in book.items() if k.startswith("mu_c_table_") and k.endswith("_" + analysis)), None)
    key = book_design_key(name)
    if not table or not key or key[0] not in table:
        return None
    return _num(table[key[0]][key[1]])


def book_rmse(book: dict, family_name: str, problem: str, oscillation: str):
    """(book RMSE, monograph table) of a controller family (K1j, K1bjred, K2j, K2bjred, PID) or (None, None).

    The monograph's Table 5.1 has K1j, K1bj_red, K2j, K2bj_red on every problem and base motion; its
    Table 5.2 has K22 and PID on the double-frequency base (K22 = K2j there)."""
    t = book.get("rmse_table_5_1") or {}
    cols = t.get("_cols") or []
    fam = family_name.replace("bjred", "bj_red")
    if fam in cols and problem in (t.get(oscillation) or {}):
        return _num(t[oscillation][problem][cols.index(fam)]), "5.1"
    t2 = book.get("rmse_table_5_2_double") or {}
    if oscillation == "double" and family_name in t2 and problem in t2[family_name]:
        return _num(t2[family_name][problem]), "5.2"
    return None, None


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


def table_polytope(nominal, book: dict | None = None) -> Table:
    from ..design.inertia import inertia_uncertainty
    book = _book_or_default(book)
    u = inertia_uncertainty(nominal).as_dict()
    t = Table("table_4_1", "Table 4.1 — inertia uncertainty polytope (ΔI1, ΔI2, fit ε1, ε2)",
              "obm robustness --json", ["quantity", "ours [–]", "book [–]", "ours/book [–]"],
              note="ΔI = M_n⁻¹(M − M_n) [4.41] is dimensionless; ΔI1, ΔI2 at width 10 mm, q2 = 0° and 180° [4.42]; "
                   "ranges over widths 0–10 mm and q2 ∈ [0°, 180°].")

    def add(label, ours, bk):
        r = ratio(ours, bk)
        t.rows.append([label, f"{ours:.5g}", "—" if bk is None else f"{bk:g}", ratio_text(r)])
        t.flag(label, r)

    for m in ("dI1", "dI2"):
        rows = _as_rows(u[m])
        bm = book.get(m)
        for i, row in enumerate(rows):
            for j, v in enumerate(row):
                bk = _num(bm[i][j]) if bm and i < len(bm) and j < len(bm[i]) else None
                add(f"Δ{m[1:]} entry ({i + 1},{j + 1})", v, bk)
    add("ε1 [4.49]", u["eps1"], _num(book.get("eps1")))
    add("ε2 [4.50]", u["eps2"], _num(book.get("eps2")))
    babs = book.get("dI_range_abs") or {}
    for k in sorted(u["dI_range"]):
        lo, hi = u["dI_range"][k]
        add(f"max |ΔI{k[2:]}| over the set", max(abs(lo), abs(hi)), _num(babs.get(k)))
    return t


def _as_rows(m):
    if m and isinstance(m[0], list):
        return m
    n = int(round(len(m) ** 0.5))
    return [m[i * n:(i + 1) * n] for i in range(n)] if n * n == len(m) else [m]


def nominal_gamma(d: dict) -> float | None:
    """γ of a design file recomputed from its controller: ‖F_l(P, K_h)‖∞ (ab13dd) of the nominal
    performance channel (Δ = 0) on the design's own generalized plant.

    γ-iteration designs (configurations 1, 2): P = Paug1 / Paug2 [4.70], [4.72], the whole F_l — the
    quantity the file's ``gamma`` is (docs/hinf.md). D–K designs (1b, 2b, full order and ``*red``):
    P = Paug1b / Paug2b (widths' ΔI1, ΔI2), F_l(P, K_h) from the performance inputs to the performance
    outputs, the δ channels open (Δ = 0); with diag(K, K) on Paug1b (Paug2b) this equals the file's
    γ of K1j (K2j). The file's ``gamma`` of a D–K design is the *scaled* norm of its best iteration,
    which needs the fitted scalings (not stored). None if the file has no controller or the loop is
    unstable."""
    try:
        import control
        import numpy as np

        from ..design import dk, synthesis
        from ..design.designfile import design_from_dict
        from ..design.lft import lft_lower_ss
        from ..design.muc import as_mimo
        des = design_from_dict(d)
        F = tuple(float(x) for x in d["F"])
        model, config = d["oscillation_model"], str(d["configuration"])
        if des.mimo:
            P, structure = dk.generalized_plant(config, model, None, F)
            cl = lft_lower_ss(P, -as_mimo(des), 2, 2)
            nd = sum(b[1] for b in structure if b[0] == "s")       # δ_i I2 blocks: square
            cl = control.ss(cl.A, cl.B[:, nd:], cl.C[nd:, :], cl.D[nd:, nd:])
        else:
            P = synthesis.CONFIGS[config](model, F)
            cl = lft_lower_ss(P, -control.ss(des.Ac, des.Bc, des.Cc, des.Dc), 1, 1)
        if cl.nstates and np.max(np.linalg.eigvals(cl.A).real) >= 0.0:
            return None
        return synthesis.hinf_norm(cl)[0]
    except Exception:                     # no controller in the dict, unknown configuration, …
        return None


def table_gamma(designs: dict, book: dict | None = None) -> Table:
    book = _book_or_default(book)
    t = Table("table_4_2", "Table 4.2 — γ of the H∞ and D–K designs", "obm design --json",
              ["controller", "configuration", "base-motion model", "γ = ‖F_l(P, K)‖∞, Δ = 0 (recomputed) [–]",
               "book γ [–]", "ours/book [–]", "scaled ‖D F_l D⁻¹‖∞, D–K (design file) [–]", "γ_opt [–]",
               "γ bound (1 + margin)·γ_opt [–]"],
              note="γ is recomputed for every design from its own controller on its own generalized plant "
                   "(Paug1, Paug2 for K1j, K2j; Paug1b, Paug2b with the δ channels open for the D–K designs, "
                   "reduced ones included): `obm_control.campaign.report.nominal_gamma` (lft_lower_ss + ab13dd). "
                   "The scaled column is a D–K design file's `gamma`: ‖D F_l(P, K_h) D⁻¹‖∞ of its best iteration "
                   "with the fitted scalings, before the fast modes were residualised.")
    na_book = "the monograph's Table 4.2 gives γ for Paug1 and Paug2 (γ-iteration designs) only."
    na_scaled = "γ-iteration design: no D-scalings."
    na_red = ("the D–K scalings are not stored in the design files, so the reduced controller's scaled norm "
              "cannot be recomputed (its file's `gamma` is a copy of the full-order design's).")
    na_opt = ("γ_opt and the γ bound are quantities of the γ-iteration (Paug1, Paug2); a D–K design has a "
              f"γ_min per iteration (`dk_iterations` in its file; for the K2b designs see [findings]({FINDINGS}"
              "#book-table-4-3)).")
    na_g = "no controller in the design file, or the loop is unstable."
    for name, d in designs.items():
        if "gamma" not in d:
            continue
        mu = "mu_upper" in d or d.get("mimo")
        g = nominal_gamma(d)
        bk = book_gamma(book, name)
        r = ratio(g, bk)
        if g is not None and not mu and abs(g - float(d["gamma"])) > 1e-6 * abs(float(d["gamma"])):
            t.notes.append(f"{name}: recomputed γ {g:.6g} differs from the design file's `gamma` {d['gamma']:.6g}.")
        if mu:
            scaled = "—" + t.footnote(na_red) if name.endswith("red") else f"{float(d['gamma']):.6g}"
            opt = bound = "—" + t.footnote(na_opt)
        else:
            scaled = "—" + t.footnote(na_scaled)
            opt = f"{d['gamma_opt']:.6g}" if _num(d.get("gamma_opt")) is not None else "—"
            bound = f"{d['gamma_bound']:.6g}" if _num(d.get("gamma_bound")) is not None else "—"
        t.rows.append([name, str(d.get("configuration", "")), osc_label(str(d.get("oscillation_model", ""))),
                       f"{g:.6g}" if g is not None else "—" + t.footnote(na_g),
                       f"{bk:g}" if bk is not None else "—" + t.footnote(na_book), ratio_text(r), scaled, opt, bound])
        t.flag(f"{name} γ", r)
    return t


def table_mu(designs: dict, book: dict | None = None) -> Table:
    book = _book_or_default(book)
    sel = [(n, d) for n, d in designs.items() if isinstance(d.get("mu_upper"), (int, float))]
    if not sel:
        return unavailable("table_4_3", "Table 4.3 — μ of the D–K designs", "obm design",
                           "no design file in config/controllers/ carries a `mu_upper` key (the D–K / μ designs "
                           "K1bjred, K2bjred write it).")
    t = Table("table_4_3", "Table 4.3 — μ of the D–K designs (upper/lower bound)",
              "obm design (D–K designs)",
              ["controller", "μ upper [–]", "μ lower [–]", "book μ [–]", "ours/book (μ upper) [–]"],
              note="Peak μ over the refined [4.88] grid of the design's own structure (Paug1b for K1bj, Paug2b "
                   "for K2bj), δ treated as complex (docs/mu.md).")
    na_red = "the monograph's Table 4.3 gives μ of the full-order D–K designs only."
    for n, d in sel:
        bk = book_mu(book, n)
        r = ratio(d["mu_upper"], bk)
        t.rows.append([n, f"{d['mu_upper']:.6g}", f"{d['mu_lower']:.6g}" if "mu_lower" in d else "—",
                       f"{bk:g}" if bk is not None else "—" + t.footnote(na_red), ratio_text(r)])
        t.flag(f"{n} μ", r)
    return t


def table_orders(designs: dict, book: dict | None = None) -> Table:
    book = _book_or_default(book)
    orders = book.get("orders_table_4_4") or {}
    t = Table("table_4_4", "Table 4.4 — controller orders", "obm design --json",
              ["controller", "order [states]", "book order [states]", "ours/book [–]",
               "fast modes residualised [count]", "order before balanced truncation [states]"],
              note="Order of the stored continuous controller, after residualising modes faster than π/Ts; "
                   "the `*red` designs are balanced truncations of the D–K designs.")
    for name, d in designs.items():
        if "order" in d:
            removed = len(d.get("removed_poles") or [])
            full = d.get("order_full", d.get("full_order", d["order"] + removed))
            bk = _num(orders.get(name))
            r = ratio(d["order"], bk)
            t.rows.append([name, str(d["order"]), "—" if bk is None else f"{bk:g}", ratio_text(r), str(removed),
                           str(full)])
            t.flag(f"{name} order", r)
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


def _unit_header(units) -> str:
    units = sorted({u for u in units if u})
    return units[0] if len(units) == 1 else MIXED_UNIT if set(units) == {"deg", "mm"} else ", ".join(units) or "–"


def smc_column_label(column: str, cell: dict, unit: str) -> str:
    """'SMC-RSSI_0.18deg_5xTorque' + its cell → 'SMC-RSSI, 0.18° encoders, 5× torque limits, Ts = 1 ms: RMSE [deg]'."""
    fam = column.split("_")[0]
    parts = [fam]
    if _num(cell.get("resolution_deg")) is not None:
        parts.append(f"{cell['resolution_deg']:g}° encoders")
    tls = _num(cell.get("torque_limit_scale"))
    if tls is not None and tls != 1.0:
        parts.append(f"{tls:g}× torque limits")
    if _num(cell.get("sampling_period")) is not None:
        parts.append(f"Ts = {1e3 * cell['sampling_period']:g} ms")
    if len(parts) == 1:
        parts = [column.replace("_", " ")]
    return ", ".join(parts) + f": RMSE [{unit}]"


def pivot_cells(key, title, command, cells: list) -> Table | None:
    """[{problem, oscillation, column, rmse, rmse_unit, (sampling_period, resolution_deg,
    torque_limit_scale)}, …] (Table 6.3 layout) as (problem, base motion) × column, readable headers;
    the sampling periods are stated where the columns' differ."""
    need = ("problem", "oscillation", "column", "rmse")
    if not cells or not all(isinstance(c, dict) and all(k in c for k in need) for c in cells):
        return None
    cols = list(dict.fromkeys(c["column"] for c in cells))
    keys = sorted({(c["problem"], c["oscillation"]) for c in cells},
                  key=lambda k: (PROBLEM_ORDER.index(k[0]) if k[0] in PROBLEM_ORDER else 9,
                                 OSC_ORDER.index(k[1]) if k[1] in OSC_ORDER else 9, k))
    val = {(c["problem"], c["oscillation"], c["column"]): c for c in cells}
    first = {col: next(c for c in cells if c["column"] == col) for col in cols}
    units = {col: _unit_header(c.get("rmse_unit", "") for c in cells if c["column"] == col) for col in cols}
    t = Table(key, title, command, ["problem", "base motion", "unit",
                                    *(smc_column_label(c, first[c], units[c]) for c in cols)])
    for p, o in keys:
        unit = next((c.get("rmse_unit", "") for c in cells if c["problem"] == p and c["oscillation"] == o), "")
        t.rows.append([problem_label(p), osc_label(o), unit,
                       *(rmse_of(val[(p, o, c)]).text() if (p, o, c) in val else "—" for c in cols)])
    ts = {}
    for c in cells:
        if _num(c.get("sampling_period")) is not None:
            ts.setdefault(c["column"].split("_")[0], set()).add(c["sampling_period"])
    if len({x for v in ts.values() for x in v}) > 1:
        t.note = ensemble_note([rmse_of(c) for c in cells], book=False) + " " + \
            "Sampling periods differ: " + ", ".join(
            f"{fam} at Ts = {' / '.join(f'{1e3 * x:g}' for x in sorted(v))} ms" for fam, v in ts.items()) + "."
    return t


def muc_table(key, title, command, data: dict, book: dict | None = None) -> Table | None:
    """μc per analysis (robust_stability, rp_no_wn, rp_wn) × controller with the book value and the
    ratio beside each; values the LMI did not certify (``details[a][n]['certified']`` false) carry *."""
    book = _book_or_default(book)
    an = [a for a in MUC_ANALYSES if isinstance(data.get(a), dict)]
    if not an or not all(isinstance(v, (int, float)) for a in an for v in data[a].values()):
        return None
    det = data.get("details") if isinstance(data.get("details"), dict) else {}
    header = ["controller"]
    for a in an:
        label, tab = MUC_ANALYSES[a]
        header += [f"{label} ({tab}) [–]", f"book ({tab}) [–]", f"ours/book ({tab}) [–]"]
    t = Table(key, title, command, header,
              note="Constant-scaling μc [4.90]–[4.94]: the exact ab13dd norm of the loop with the best constant scaling "
                   "found (a rigorous upper bound), certified by the scaled bounded-real-lemma LMI: feasible just above "
                   "the value, infeasible 0.5 % below it (docs/mu.md).")
    star = ("not certified: the LMI did not confirm that no constant scaling is 0.5 % better; the value is still "
            "the exact norm of the loop with the scaling found (rigorous upper bound; docs/mu.md).")
    na_book = "no value for this controller in the monograph's table."
    used_star = False
    for n in sorted({r for a in an for r in data[a]}, key=controller_key):
        line = [n]
        for a in an:
            label, tab = MUC_ANALYSES[a]
            v = data[a].get(n)
            if v is None:
                line += ["—", "—", "—"]
                continue
            mark = ""
            d_an = (det.get(a) or {}).get(n, {})
            if d_an.get("certified", d_an.get("lmi_feasible")) is False:
                mark, used_star = "*", True
            bk = book_muc(book, a, n)
            r = ratio(v, bk)
            line += [f"{v:.4g}{mark}", f"{bk:g}" if bk is not None else "—" + t.footnote(na_book), ratio_text(r)]
            t.flag(f"{n} {label} ({tab})", r)
        t.rows.append(line)
    if used_star:
        t.footnotes.append(("*", star))
    return t


def table_muc(book: dict | None = None) -> Table:
    cmd = "obm robustness --muc --json"
    if "--muc" not in _help("robustness_report.py"):
        return unavailable("table_4_7", "Tables 4.7–4.9 — μc of the closed loops", cmd,
                           "`obm robustness` has no `--muc` option yet (μ analysis of the closed loops).")
    try:
        data = _run_json([str(SCRIPTS / "robustness_report.py"), "--muc", "--json"])
    except (RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:
        return unavailable("table_4_7", "Tables 4.7–4.9 — μc of the closed loops", cmd, f"the command failed: {exc}")
    data = data.get("muc", data) if isinstance(data, dict) else data
    title = "Tables 4.7–4.9 — μc of the closed loops"
    return (isinstance(data, dict) and (muc_table("table_4_7", title, cmd, data, book)
                                        or pivot_nested("table_4_7", title, cmd, data))) or \
        generic_table("table_4_7", title, cmd, data)


def table_smc() -> Table:
    cmd = f"obm smc study --table 6.3 --ensemble {SMC_ENSEMBLE} --json"
    h = _help("smc_study.py")
    if not h or "--table" not in h:
        return unavailable("table_6_3", "Table 6.3 — sliding-mode controllers", cmd,
                           "`obm smc study` with `--table 6.3 --json` does not exist yet (SMC laws).")
    try:
        data = _run_json([str(SCRIPTS / "smc_study.py"), "--table", "6.3", "--ensemble", str(SMC_ENSEMBLE), "--json"])
    except (RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:
        return unavailable("table_6_3", "Table 6.3 — sliding-mode controllers", cmd, f"the command failed: {exc}")
    title = "Table 6.3 — sliding-mode controllers"
    cells = data.get("cells") if isinstance(data, dict) else None
    return pivot_cells("table_6_3", title, cmd, cells) or generic_table("table_6_3", title, cmd, data)


ESTIMATION_SEEDS = 16      # seeds (ship phases and gyro noise) per chapter-7 case


def table_estimation() -> Table:
    cmd = f"obm estimate --seeds {ESTIMATION_SEEDS} --json"
    title = "Chapter 7 — base-angle estimator RMSE per period [deg]"
    if not (SCRIPTS / "estimation_study.py").is_file():
        return unavailable("table_7", title, cmd, "`obm estimate` does not exist.")
    try:
        data = _run_json([str(SCRIPTS / "estimation_study.py"), "--seeds", str(ESTIMATION_SEEDS), "--json"])
    except (RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:
        return unavailable("table_7", title, cmd, f"the command failed: {exc}")
    if isinstance(data, dict) and "summary" in data:          # seeds: median [p05–p95] per cell
        periods = data["runs"][0]["periods"]
        t = Table("table_7", title, cmd, ["case", "method", *(f"{'all periods' if p == 'all' else 'period ' + str(p)}: "
                                                              "RMSE median [p05–p95] [deg]" for p in periods)],
                  note=f"Each cell: median [p05–p95] over {ESTIMATION_SEEDS} seeds (Bretschneider phases of the ship "
                       "roll and gyro noise), 4 significant digits.")
        for case, methods in data["summary"].items():
            for method, s in methods.items():
                t.rows.append([case, method.replace("_", " "),
                               *(f"{sig(m)} [{sig(a)}–{sig(b)}]" for m, a, b in zip(s["median"], s["p05"], s["p95"]))])
        return t
    cases = data if isinstance(data, list) else [data]
    periods = cases[0]["periods"]
    t = Table("table_7", title, cmd, ["case", "method", *(f"{'all periods' if p == 'all' else 'period ' + str(p)} [deg]"
                                                          for p in periods)])
    for c in cases:
        for method in ("proposed", "best_single", "worst_single", "integral_only"):
            if method in c:
                t.rows.append([c["case"], method.replace("_", " "), *(f"{v:.4f}" for v in c[method])])
    return t


# ------------------------------------------------------------------ campaign tables (5.1, 5.2, robustness, §5.2.7)
#: ensemble columns of a campaign row (same unit as ``rmse``); ``ensemble_n`` = 0 or absent: no ensemble
ENSEMBLE_KEYS = ("rmse_median", "rmse_p05", "rmse_p95")
SMC_ENSEMBLE = 16          # perturbed copies per Table 6.3 cell
SINGLE_RUN = "single run, no ensemble"


@dataclass(frozen=True)
class Rmse:
    """RMSE of one campaign cell: the ensemble's median and [p05, p95] (n > 0) or the single run (n = 0)."""

    value: float
    p05: float | None = None
    p95: float | None = None
    n: int = 0

    def text(self) -> str:
        """'median [p05–p95]' with 4 significant digits, or the single run with 4 decimals."""
        return f"{sig(self.value)} [{sig(self.p05)}–{sig(self.p95)}]" if self.n else f4(self.value)


def rmse_of(row: dict) -> Rmse:
    """The cell's RMSE: ensemble statistics when ``ensemble_n > 0`` and they are present, else ``rmse``."""
    n = row.get("ensemble_n")
    try:
        n = int(n) if n is not None and math.isfinite(float(n)) else 0
    except (TypeError, ValueError):
        n = 0
    if n > 0 and all(_num(row.get(k)) is not None for k in ENSEMBLE_KEYS):
        return Rmse(float(row["rmse_median"]), float(row["rmse_p05"]), float(row["rmse_p95"]), n)
    return Rmse(float(row["rmse"]))


def compare(a_label: str, a: Rmse, b_label: str, b: Rmse) -> str:
    """'X beats Y' (lower RMSE) only where the [p05, p95] intervals separate, else 'indistinguishable'."""
    if not (a.n and b.n):
        return f"{a_label} vs {b_label} not compared ({SINGLE_RUN})"
    if a.p95 < b.p05:
        return f"{a_label} beats {b_label}"
    if b.p95 < a.p05:
        return f"{b_label} beats {a_label}"
    return f"{a_label} and {b_label} indistinguishable"


def comparison_line(groups) -> str:
    """One line for a table: per group (label, [(controller, Rmse), …]) the lowest RMSE against the runner-up."""
    groups = [(g, e) for g, e in groups if len(e) >= 2]
    if not groups:
        return ""
    if not any(s.n for _, e in groups for _, s in e):
        return f"Comparison: none ({SINGLE_RUN}: no [p05, p95] intervals to separate)."
    parts = []
    for label, entries in groups:
        (na, a), (nb, b) = sorted(entries, key=lambda e: (e[1].value, controller_key(e[0])))[:2]
        parts.append(f"{label}: {compare(na, a, nb, b)}")
    return ("Comparison (lowest RMSE against the runner-up; “beats” only where the [p05, p95] intervals "
            "separate): " + "; ".join(parts) + ".")


def ensemble_note(stats, book: bool = True) -> str:
    """The table note on its cells: ensemble size (``book``: the ratios are median/book) or single runs."""
    ns = sorted({s.n for s in stats if s.n})
    if not ns:
        return (f"**{SINGLE_RUN}:** each cell is the RMSE of the single unperturbed run (the store has no "
                f"ensembles, or their statistics are undefined because a member stopped).")
    n = f"n = {ns[0]}" if len(ns) == 1 else f"n = {ns[0]}–{ns[-1]}"
    out = f"Each cell: median [p05–p95] over an ensemble of {n} runs (4 significant digits)" + \
        ("; ratios are median/book." if book else ".")
    if any(not s.n for s in stats):
        out += (f" Cells marked † are a {SINGLE_RUN} (the unperturbed run; no ensemble, or one with a stopped "
                "member, whose statistics are undefined).")
    return out


def _cell_text(s: Rmse, mixed: bool) -> str:
    return s.text() + (" †" if mixed and not s.n else "")


def sampling_note(rows) -> str:
    """'Ts = 10 ms for every controller.' or the periods per controller where they differ."""
    ts = {}
    for r in rows:
        if _num(r.get("sampling_period")) is not None:
            ts.setdefault(r["controller"], set()).add(float(r["sampling_period"]))
    allts = sorted({x for v in ts.values() for x in v})
    if not allts:
        return ""
    if len(allts) == 1:
        return f"Sampling period Ts = {1e3 * allts[0]:g} ms for every controller."
    return "Sampling periods differ: " + ", ".join(
        f"{c} at Ts = {' / '.join(f'{1e3 * x:g}' for x in sorted(v))} ms"
        for c, v in sorted(ts.items(), key=lambda kv: controller_key(kv[0]))) + "."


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


def table_nominal(rows, campaign: str, key: str, title: str, problems, book: dict | None = None) -> Table:
    """Nominal RMSE (5 mm, 0.18° encoders): rows base motion × controller family, per problem our RMSE,
    the monograph's value and the ratio (median/book with an ensemble)."""
    book = _book_or_default(book)
    sel = _select(rows, payload_width_mm=NOMINAL_WIDTH, encoder_resolution_deg=NOMINAL_RES)
    sel = [r for r in sel if r["problem"] in problems]
    probs = [p for p in problems if any(r["problem"] == p for r in sel)]
    oscs = [o for o in OSC_ORDER if any(r["oscillation"] == o for r in sel)]
    oscs += sorted({r["oscillation"] for r in sel} - set(oscs))
    fams = sorted({family(r["controller"], r["oscillation"]) for r in sel}, key=controller_key)
    cell = {}
    for r in sel:
        cell.setdefault((r["problem"], r["oscillation"], family(r["controller"], r["oscillation"])), (rmse_of(r), r))
    stats = [s for s, _ in cell.values()]
    ens, mixed = any(s.n for s in stats), any(s.n for s in stats) and not all(s.n for s in stats)
    what = "RMSE median [p05–p95]" if ens else "RMSE"
    header = ["base motion", "controller"]
    for p in probs:
        u = next(r["rmse_unit"] for r in sel if r["problem"] == p)
        header += [f"{problem_label(p)}: {what} [{u}]", f"{problem_label(p)}: book [{u}]",
                   f"{problem_label(p)}: ours/book [–]"]
    t = Table(key, title, f"obm campaign {campaign}", header)
    na_pid = "the monograph gives PID on the double-frequency base only (its Table 5.2)."
    na = "not in the monograph's Tables 5.1–5.2."
    from_52 = "from the monograph's Table 5.2 (double-frequency base)."
    for o in oscs:
        for fam in fams:
            if not any((p, o, fam) in cell for p in probs):
                continue
            line = [osc_label(o), fam]
            for p in probs:
                if (p, o, fam) not in cell:
                    line += ["—", "—", "—"]
                    continue
                s, r = cell[(p, o, fam)]
                bk, src = book_rmse(book, fam, p, o)
                rt = ratio(s.value, bk)
                btxt = "—" + t.footnote(na_pid if fam == "PID" else na) if bk is None else \
                    f"{bk:g}" + (t.footnote(from_52) if src == "5.2" else "")
                line += [_cell_text(s, mixed), btxt, ratio_text(rt)]
                t.cites.append((fam, f"{p} {o}", s.text(), campaign, r["cell_id"]))
                t.flag(f"{fam} on {problem_label(p)}, {osc_label(o)}: RMSE", rt)
            t.rows.append(line)
    exp = book.get("rmse_table_5_2_double") or {}
    if "attitude_global" in probs:
        parts = []
        for fam, bfam in (("K2j", "K22"), ("PID", "PID")):
            bk = _num((exp.get(bfam) or {}).get("attitude_global_experiment"))
            ours = cell.get(("attitude_global", "double", fam))
            if bk is not None and ours:
                rt = ratio(ours[0].value, bk)
                parts.append(f"{bfam} {bk:g} deg (emulated {fam} {sig(ours[0].value)} deg, ratio {ratio_text(rt)})")
                t.flag(f"{fam} on attitude (global), double, against the hardware experiment: RMSE", rt)
        if parts:
            t.notes.insert(0, "The monograph's Table 5.2 also has the hardware experiment (§5.2.8) on attitude (global), "
                              "double: " + "; ".join(parts) + ".")
    t.note = " ".join(x for x in (
        f"RMSE ē of §6 at payload width {NOMINAL_WIDTH:g} mm, encoders {NOMINAL_RES:g}°; "
        f"campaign `{campaign}` rows with payload_width_mm = {NOMINAL_WIDTH:g}.", ensemble_note(stats),
        sampling_note(sel),
        "Book: the monograph's Table 5.1 (K1j, K1bj_red, K2j, K2bj_red, every problem and base motion) and "
        "Table 5.2 (K22 and PID, double-frequency base).") if x)
    t.comparison = comparison_line(
        [(f"{problem_label(p)}, {osc_label(o)}", [(fam, cell[(p, o, fam)][0]) for fam in fams if (p, o, fam) in cell])
         for p in probs for o in oscs])
    return t


def table_robust(rows, campaign: str) -> Table:
    """Worst-case and mean RMSE over payload widths 0–10 mm per problem and controller (medians with an ensemble)."""
    sel = _select(rows, encoder_resolution_deg=NOMINAL_RES)
    groups = {}
    for r in sel:
        groups.setdefault((r["problem"], r["controller"]), []).append((rmse_of(r), r))
    order = sorted(groups, key=lambda k: (PROBLEM_ORDER.index(k[0]) if k[0] in PROBLEM_ORDER else 9, k[0],
                                          controller_key(k[1])))
    stats = [s for g in groups.values() for s, _ in g]
    ens, mixed = any(s.n for s in stats), any(s.n for s in stats) and not all(s.n for s in stats)
    unit = _unit_header(r.get("rmse_unit", "") for r in sel)
    t = Table("table_robust", "Robustness — worst-case and mean RMSE over payload widths 0–10 mm",
              f"obm campaign {campaign}; obm campaign plots <out> --out DIR",
              ["problem", "controller", f"worst-case {'RMSE median [p05–p95]' if ens else 'RMSE'} [{unit}]",
               f"mean RMSE{' of the medians' if ens else ''} [{unit}]", "unit",
               "worst case at: base motion, payload width [mm]", "cells [count]"])
    worst_by = {}
    for prob, ctrl in order:
        g = groups[(prob, ctrl)]
        ws, wr = max(g, key=lambda e: e[0].value)
        mean = math.fsum(s.value for s, _ in g) / len(g)
        worst_by.setdefault(prob, []).append((ctrl, ws))
        t.rows.append([problem_label(prob), ctrl, _cell_text(ws, mixed), sig(mean) if ens else f4(mean),
                       wr["rmse_unit"], f"{osc_label(wr.get('oscillation'))}, {wr.get('payload_width_mm'):g}",
                       str(len(g))])
        t.cites.append((f"{prob} {ctrl}", "worst", ws.text(), campaign, wr["cell_id"]))
    t.note = " ".join(x for x in (
        "Per problem and controller over every width and the oscillations the controller flies "
        "(Kij only on oscillation j); no book column (the monograph prints no such table).",
        ensemble_note(stats, book=False), sampling_note(sel)) if x)
    t.comparison = comparison_line([(f"{problem_label(p)}, worst case", e) for p, e in worst_by.items()])
    return t


def table_resolution(rows, campaign: str, oscillation: str = "double") -> Table:
    sel = _select(rows, payload_width_mm=NOMINAL_WIDTH, oscillation=oscillation)
    res = sorted({r["encoder_resolution_deg"] for r in sel})
    cell = {}
    for r in sel:
        cell.setdefault((r["problem"], r["controller"], r["encoder_resolution_deg"]), (rmse_of(r), r))
    stats = [s for s, _ in cell.values()]
    ens, mixed = any(s.n for s in stats), any(s.n for s in stats) and not all(s.n for s in stats)
    unit = _unit_header(r.get("rmse_unit", "") for r in sel)
    what = "RMSE median [p05–p95]" if ens else "RMSE"
    t = Table("table_5_2_7", "§5.2.7 — encoder resolution study (RMSE at 5 mm, double oscillation)",
              f"obm campaign {campaign}",
              ["problem", "controller", "unit",
               *(f"{'ideal encoder (0°)' if x == 0 else f'{x:g}° encoders'}: {what} [{unit}]" for x in res)])
    groups = []
    for prob in PROBLEM_ORDER:
        pr = [r for r in sel if r["problem"] == prob]
        ctrls = sorted({r["controller"] for r in pr}, key=controller_key)
        for ctrl in ctrls:
            line = [problem_label(prob), ctrl, next(r["rmse_unit"] for r in pr if r["controller"] == ctrl)]
            for x in res:
                hit = cell.get((prob, ctrl, x))
                line.append(_cell_text(hit[0], mixed) if hit else "—")
                if hit:
                    t.cites.append((f"{prob} {ctrl}", f"{x:g}", hit[0].text(), campaign, hit[1]["cell_id"]))
            t.rows.append(line)
        for x in res:
            groups.append((f"{problem_label(prob)}, {x:g}°",
                           [(c, cell[(prob, c, x)][0]) for c in ctrls if (prob, c, x) in cell]))
    t.note = " ".join(x for x in (
        "Columns: encoder resolution (0 = ideal encoder); no book column.", ensemble_note(stats, book=False),
        sampling_note(sel)) if x)
    t.comparison = comparison_line(groups)
    return t


# ------------------------------------------------------------------ gain searches (tune.py stores)
PID_UNITS = {"FP": "N m/rad", "FD": "N m s/rad", "FI": "N m/(rad s)"}


def table_tune(tune_dir: Path) -> list:
    from .store import read_table
    out = []
    fdir, pdir = tune_dir / "F", tune_dir / "pid"
    if (fdir / "results.parquet").is_file():
        rows = [r for r in ok_rows(read_table(fdir)) if r.get("F1") is not None]
        best = min(rows, key=lambda r: r["rmse"])
        t = Table("table_F", "F search [4.62] — direct search of the state feedback F",
                  "obm tune F --plot DIR",
                  ["controller", "scenario", "F1 [s⁻²]", "F2 [s⁻¹]", "‖e_s‖_F [deg]", "designs flown [count]"],
                  note="Cost ‖e_s‖_F = RMSE·√802 over the steady-state samples (as design_controllers.py --search-F). "
                       f"The design file config/controllers/{best['controller']}.json has F = "
                       f"{_design_F(best['controller'])}.")
        v = f"{best['rmse'] * 802 ** 0.5:.4f}"
        t.rows.append([best["controller"], best["scenario"], f"{best['F1']:g}", f"{best['F2']:g}", v, str(len(rows))])
        t.cites.append(("best", "cost", v, "tune F", best["cell_id"]))
        out.append(t)
    else:
        out.append(unavailable("table_F", "F search [4.62]", "obm tune F --plot DIR",
                               f"no stored F search in {_shown(fdir)} (run the command, then rerun the report). "
                               + TUNE_CAVEAT))
    if (pdir / "results.parquet").is_file():
        rows = [r for r in ok_rows(read_table(pdir))]
        best = min(rows, key=lambda r: r["rmse"])
        g = json.loads(best["controller.gains"])
        t = Table("table_pid", "PID gains (§8) — optimised on attitude-global, double frequency",
                  "obm tune pid --plot DIR", ["gain", "joint 1", "joint 2", "unit"],
                  note=f"Best of {len(rows)} stored runs: ‖e_s‖_F = {best['rmse'] * 802 ** 0.5:.4f} deg "
                       f"(RMSE {best['rmse']:.4f} {best['rmse_unit']}).")
        for k in ("FP", "FD", "FI"):
            t.rows.append([k, f"{g[k][0]:.6g}", f"{g[k][1]:.6g}", PID_UNITS[k]])
        t.cites.append(("best", "rmse", f4(best["rmse"]), "tune pid", best["cell_id"]))
        out.append(t)
    else:
        out.append(unavailable("table_pid", "PID gains (§8)", "obm tune pid --plot DIR",
                               f"no stored PID search in {_shown(pdir)} (run the command, then rerun the report). "
                               + TUNE_CAVEAT))
    return out


TUNE_CAVEAT = ("The search minimises the cost of one quantised run, which is one draw of a chaotic loop "
               "([findings](../findings.md#quantised-loop-chaotic)): its optimum is not an ensemble optimum.")


def _shown(path: Path) -> str:
    """A path relative to the checkout where it lies inside it (no machine-specific prefix in the report)."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def _design_F(name: str) -> str:
    d = design_files().get(name, {})
    return "(" + ", ".join(f"{v:g}" for v in d["F"]) + ")" if "F" in d else "—"


# ------------------------------------------------------------------ the report
def render(tables, intro: str = "") -> str:
    head = ["# Results of the obm project (generated)", "",
            "Generated by `obm report`; do not edit by hand — rerun it. Every table names its command; "
            "campaign tables list the cell_id of each entry in the CSV next to this file.", "",
            "Book columns: the monograph's printed value (`config/book/book_values.json`) and the ratio ours/book "
            f"beside each cell of Tables 4.1–4.4, 4.7–4.9, 5.1 and 5.2; every ratio outside "
            f"{RATIO_BAND[0]:g}–{RATIO_BAND[1]:g} is listed under its table with a link to "
            f"[findings]({FINDINGS}). Dimensionless quantities are marked [–].", ""]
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
