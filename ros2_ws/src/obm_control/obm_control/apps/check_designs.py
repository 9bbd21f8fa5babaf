"""``obm design check``: are the committed μ-synthesis designs current?

    obm design check [--only K1b1,K2b2] [--tol 0.01] [--dir DIR] [--json]
    make check-designs

For each D–K design K1b1…K2b3 (spec §7.5, :mod:`obm_control.design.dk`): the committed files
``K<ibj>.json`` and ``K<ibj>red.json`` are read; the design is re-run in memory with the file's own
settings (``parameters``: iteration cap, convergence tolerance, fit orders, margin, start) and the
reduction to the file's order; then

* the file's claim is recomputed from its controller (μ upper bound of F_l(P, K) on the refined
  [4.88] grid, :func:`obm_control.design.dk.loop_mu`): it must match ``mu_upper`` within ``tol``
  (a file whose number does not belong to its controller is stale too);
* the committed μ must not be worse than the re-run's by more than ``tol`` (default 1 %):
  μ_file ≤ (1 + tol) μ_rerun.  μ is compared, never the matrices (a re-run through BLAS and an
  iterative optimiser is not bit-reproducible, and many controllers have the same μ).

Exit status 1 if any design is stale (each is named with both numbers), 0 otherwise.  About 25 s per
design on an idle 2-core machine.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..cli.args import run_main
from . import flags

PROG = "obm design check"
DEFAULT_TOL = 0.01


def _rerun_kwargs(params: dict) -> dict:
    """dk_iteration keyword arguments from a design file's ``parameters``."""
    keys = ("max_iter", "max_order", "fit_tol_db", "margin", "rtol", "start")
    return {k: params[k] for k in keys if k in params}


def check_one(name: str, directory: Path, tol: float = DEFAULT_TOL) -> list[dict]:
    """Rows (full-order and reduced) {name, mu_file, mu_file_recomputed, mu_rerun, ok, reason}."""
    import numpy as np
    from obm_control.design import dk
    from obm_control.design.designfile import load_design
    from obm_control.design.muc import as_mimo
    rows, files = [], {}
    for n in (name, name + "red"):
        path = directory / f"{n}.json"
        if not path.is_file():
            rows.append({"name": n, "ok": False, "reason": f"{path} missing"})
            continue
        files[n] = load_design(path)
    if len(files) < 2:
        return rows
    params = files[name].data.get("parameters") or {}
    d = dk.dk_iteration(name, progress=None, **_rerun_kwargs(params))
    order = files[name + "red"].order
    r = dk.reduce_design(d, order=order)
    P, st = dk.generalized_plant(d.config, d.model, F=files[name].F)
    for n, rerun in ((name, d), (name + "red", r)):
        f = files[n]
        claim = float(f.data["mu_upper"])
        recomputed = float(dk.loop_mu(P, -as_mimo(f), st)["peak_upper"])
        reasons = []
        if abs(recomputed - claim) > tol * claim:
            reasons.append(f"the file claims mu {claim:.4f}, its controller has {recomputed:.4f}")
        mu_file = max(claim, recomputed)
        if mu_file > (1 + tol) * rerun.mu_upper:
            reasons.append(f"mu {mu_file:.4f} is worse than the re-run's {rerun.mu_upper:.4f} "
                           f"by {100 * (mu_file / rerun.mu_upper - 1):.1f} % (> {100 * tol:g} %)")
        rows.append({"name": n, "mu_file": claim, "mu_file_recomputed": recomputed, "mu_rerun": rerun.mu_upper,
                     "ratio": float(np.round(mu_file / rerun.mu_upper, 6)), "order_file": f.order,
                     "order_rerun": rerun.order, "rerun_wall_s": d.wall_s + (r.wall_s if rerun is r else 0.0),
                     "ok": not reasons, "reason": "; ".join(reasons)})
    return rows


def run(*, only: str | None = None, directory=None, tol: float = DEFAULT_TOL) -> dict:
    """Check every design of ``only`` (default all six): {"rows": [...], "stale": [names]}."""
    from obm_msgs_py.errors import UsageError
    from obm_control.design.dk import MU_NAMES
    from obm_plant.paths import config_dir
    if not 0.0 <= tol < 1.0:
        raise UsageError(f"--tol {tol:g}: must be >= 0 and < 1")
    names = flags.parse_names(only, MU_NAMES, MU_NAMES)
    directory = Path(directory) if directory else config_dir() / "controllers"
    rows = []
    for n in names:
        rows += check_one(n, directory, tol)
    return {"dir": str(directory), "tol": tol, "rows": rows, "stale": [r["name"] for r in rows if not r["ok"]]}


def format_text(res: dict) -> str:
    lines = []
    for r in res["rows"]:
        if "mu_file" not in r:
            lines.append(f"{r['name']}: STALE ({r['reason']})")
            continue
        lines.append(f"{r['name']}: mu file {r['mu_file']:.4f} (recomputed {r['mu_file_recomputed']:.4f}), "
                     f"re-run {r['mu_rerun']:.4f}, ratio {r['ratio']:.4f}: "
                     + ("current" if r["ok"] else f"STALE ({r['reason']})"))
    lines.append(f"{len(res['stale'])} stale of {len(res['rows'])}" if res["stale"] else
                 f"all {len(res['rows'])} designs current (tolerance {100 * res['tol']:g} %)")
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--only", help="comma-separated D-K designs (default: K1b1..K2b3)")
    ap.add_argument("--dir", type=Path, default=None, help="design directory (default config/controllers/)")
    ap.add_argument("--tol", type=float, default=DEFAULT_TOL,
                    help=f"relative mu tolerance (default {DEFAULT_TOL:g}, i.e. 1 %%)")
    flags.add_json(ap, "print the rows as JSON")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    res = run(only=args.only, directory=args.dir, tol=args.tol)
    print(json.dumps(res, indent=1) if args.json else format_text(res))
    return 1 if res["stale"] else 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
