"""``obm smc study``: the chapter-6 sliding-mode studies, one command each (OBM_SPEC §9; docs/smc.md).

    obm smc study --table 6.3 [--json] [--plot DIR] [--workers N] [--ensemble N]
    obm smc study --compare-smci [--json] [--plot DIR] [--workers N]
    obm smc study --resolution [--json] [--plot DIR] [--workers N]
    obm smc study --implicit [--json] [--workers N] [--ensemble N] [--base-encoder-ratio R]
                  [--base-filter none|implicit|both]
    obm smc study --implicit-sweep [--json] [--plot DIR] [--workers N] [--ensemble N]

--table 6.3: 3 problems x 3 base motions x {SMC-RSSI 0.18 deg with 5x torque limits, SMC-RSSI 0.0018 deg,
K2j 0.18 deg, K2j 0.0018 deg}; SMC at 1 kHz, H-infinity at 100 Hz. JSON: {"cells": [{"problem",
"oscillation", "column", "rmse", "rmse_unit", "sampling_period", "resolution_deg", "torque_limit_scale"}]}.
--compare-smci: SMC-I (nominal set's maximal gains as constants) against SMC-RSSI: RMSE, peak torque,
torque rms above 20 Hz (chattering), time responses (--plot).
--resolution: K12, K22, SMC-RSSI at 0.18 and 0.0018 deg encoders on the three problems (double base
motion), and SMC-RSSI at Ts = 1, 2, 5, 10 ms.
--implicit: the nine Table 6.3 cells x {0.18 deg 5x, 0.18 deg 1x, 0.0018 deg}: SMC-RSSI at 1 ms against
SMC-RSSI-implicit at 10 ms (ensemble medians, default N = 16; rmse_ratio, chatter_ratio per cell);
--base-encoder-ratio R: the base encoder's quantum R times the joints' (scenario key
sensors.base_encoder_resolution_deg); --base-filter: which law's runs read the base through the resonator
filter (scenario key base_filter, obm_control.base_filter; default none).
--implicit-sweep: both laws at Ts = 1, 2, 5, 10, 20 ms (attitude_global double), RMSE and chatter, log-log
slopes. The study functions live in :mod:`obm_control.smc_study`.
"""
from __future__ import annotations

import sys
import time

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm smc study"
TABLES = ("6.3",)


def run(*, study: str, workers: int | None = None, ensemble: int = 0, plot=None,
        base_ratio: float | None = None, base_filter: str = "none") -> dict:
    """One study, ``study`` = "table_6_3", "compare_smci", "resolution", "implicit" or "implicit_sweep": its
    result dict, with ``text`` (the printed table), ``plots`` (figure paths) and ``wall_s``.
    ``base_ratio`` (``implicit`` only): the base encoder's quantum over the joint encoders' in every cell
    (0: an exact base reading; None: the same encoder); ``base_filter`` (``implicit`` only): which law's runs
    read the base through :mod:`obm_control.base_filter` (none, implicit, both)."""
    from obm_control import smc_study as s
    if ensemble < 0:
        raise UsageError(f"--ensemble {ensemble}: must be >= 0")
    if base_ratio is not None:
        if study != "implicit":
            raise UsageError("--base-encoder-ratio applies to --implicit only")
        if not 0.0 <= base_ratio <= 100.0:
            raise UsageError(f"--base-encoder-ratio {base_ratio!r}: must be in [0, 100]")
    if base_filter not in s.BASE_FILTER_CHOICES:
        raise UsageError(f"--base-filter {base_filter!r}: allowed: {', '.join(s.BASE_FILTER_CHOICES)}")
    if base_filter != "none" and study != "implicit":
        raise UsageError("--base-filter applies to --implicit only")
    t0 = time.perf_counter()
    if study == "table_6_3":
        res = s.table_6_3(workers, ensemble=ensemble)
        text = s.format_table_6_3(res)
        plots = s.plot_table_6_3(res, plot) if plot else []
    elif study == "compare_smci":
        res = s.compare_smci(processes=workers)
        g = res["smci_gains"]
        text = (s.format_rows(res["rows"], ("rmse_transient",))
                + f"\nSMC-I gains (constants): joint 1 a = {g[0]['a']:g}, b = {g[0]['b']:g}; "
                f"joint 2 a = {g[1]['a']:g}, b = {g[1]['b']:g}. hf rms: torque rms above {res['hf_cutoff_hz']:g} Hz "
                "(16-20 s) [N m]; rmse_transient: RMSE over "
                f"{res['transient_window_s'][0]:g}-{res['transient_window_s'][1]:g} s (after the step).")
        plots = s.plot_compare(res, plot) if plot else []
    elif study == "resolution":
        res = s.resolution_study(processes=workers)
        text = ("encoder resolution (double base motion):\n" + s.format_rows(res["resolution"])
                + f"\n\nsampling period (SMC-RSSI, attitude_global double; admissible Ts < "
                  f"{1e3 * res['sampling_period_limit']:.3f} ms):\n" + s.format_rows(res["sampling"], ("admissible",)))
        plots = s.plot_resolution(res, plot) if plot else []
    elif study == "implicit":
        res = s.implicit_table(workers, ensemble=ensemble, base_ratio=base_ratio, base_filter=base_filter)
        text = s.format_implicit_table(res)
        plots = []
    elif study == "implicit_sweep":
        res = s.implicit_sweep(workers, ensemble=ensemble)
        text = s.format_implicit_sweep(res)
        plots = s.plot_implicit_sweep(res, plot) if plot else []
    else:
        raise UsageError(f"study {study!r} is unknown; allowed: table_6_3, compare_smci, resolution, implicit, "
                         "implicit_sweep")
    if plots:
        res["plots"] = plots
    return {"result": res, "text": text, "wall_s": time.perf_counter() - t0}


def parser():
    ap = flags.parser_for(PROG, __doc__)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--table", metavar="N", help="a table of chapter 6: 6.3")
    g.add_argument("--compare-smci", action="store_true", help="SMC-I against SMC-RSSI")
    g.add_argument("--resolution", action="store_true", help="encoder-resolution and sampling-period study")
    g.add_argument("--implicit", action="store_true", help="SMC-RSSI-implicit at 10 ms against SMC-RSSI at 1 ms")
    g.add_argument("--implicit-sweep", action="store_true", help="both SMC-RSSI laws against the sampling period")
    flags.add_json(ap)
    flags.add_plot(ap)
    flags.add_workers(ap)
    ap.add_argument("--ensemble", type=int, default=None, metavar="N",
                    help="--table 6.3: also N perturbed copies per cell (rmse_median, rmse_p05, rmse_p95, ...); "
                         "--implicit, --implicit-sweep: N copies (default 16)")
    ap.add_argument("--base-encoder-ratio", type=float, default=None, metavar="R",
                    help="--implicit: the base encoder's quantum = R x the joint encoders' in every cell "
                         "(0: an exact base reading; default: the same encoder)")
    ap.add_argument("--base-filter", default="none", metavar="WHICH",
                    help="--implicit: the runs of which law read the base encoder through the resonator filter "
                         "(scenario key base_filter): none (default), implicit, both")
    return ap


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    flags.check_common(args)
    if args.table is not None and args.table not in TABLES:
        raise UsageError(f"--table {args.table!r} is unknown; allowed: {', '.join(TABLES)}")
    study = ("table_6_3" if args.table else "compare_smci" if args.compare_smci else "implicit" if args.implicit
             else "implicit_sweep" if args.implicit_sweep else "resolution")
    ensemble = args.ensemble if args.ensemble is not None else (16 if study.startswith("implicit") else 0)
    out = run(study=study, workers=args.workers, ensemble=ensemble, plot=args.plot,
              base_ratio=args.base_encoder_ratio, base_filter=args.base_filter)
    res = out["result"]
    if args.json:
        print(dumps(res))
        return 0
    res.pop("logs", None)
    print(out["text"])
    print(f"wall time {out['wall_s']:.1f} s")
    for p in res.get("plots", []):
        print(f"figure  {p}")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
