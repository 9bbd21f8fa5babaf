#!/usr/bin/env python3
"""Chapter-6 sliding-mode studies, one command each (OBM_SPEC §9; docs/smc.md).

    scripts/smc_study.py --table 6.3 [--json] [--plot DIR] [--processes N]
    scripts/smc_study.py --compare-smci [--json] [--plot DIR]
    scripts/smc_study.py --resolution [--json] [--plot DIR]

--table 6.3: 3 problems x 3 base motions x {SMC-RSSI 0.18 deg with 5x torque limits, SMC-RSSI 0.0018 deg,
K2j 0.18 deg, K2j 0.0018 deg}; SMC at 1 kHz, H-infinity at 100 Hz. JSON: {"cells": [{"problem",
"oscillation", "column", "rmse", "rmse_unit", "sampling_period", "resolution_deg", "torque_limit_scale"}]}.
--compare-smci: SMC-I (nominal set's maximal gains as constants) against SMC-RSSI: RMSE, peak torque,
torque rms above 20 Hz (chattering), time responses (--plot).
--resolution: K12, K22, SMC-RSSI at 0.18 and 0.0018 deg encoders on the three problems (double base
motion), and SMC-RSSI at Ts = 1, 2, 5, 10 ms. The study functions live in obm_control.smc_study.
"""
from __future__ import annotations

import argparse
import sys
import time

from obm_control.smc_study import (compare_smci, format_rows, format_table_6_3, plot_compare,  # noqa: F401
                                   plot_resolution, plot_table_6_3, resolution_study, table_6_3)


def study_main(argv=None) -> int:
    from obm_msgs_py.errors import UsageError
    from obm_msgs_py.jsonable import dumps

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--table", metavar="N", help="6.3")
    g.add_argument("--compare-smci", action="store_true", help="SMC-I against SMC-RSSI")
    g.add_argument("--resolution", action="store_true", help="encoder-resolution and sampling-period study")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--plot", metavar="DIR", help="write PNG figures to DIR")
    ap.add_argument("--processes", type=int, metavar="N", help="worker processes (default: one per core)")
    ap.add_argument("--ensemble", type=int, default=0, metavar="N",
                    help="--table 6.3: also N perturbed copies per cell (rmse_median, rmse_p05, rmse_p95, ...)")
    args = ap.parse_args(argv)
    if args.ensemble < 0:
        raise UsageError(f"--ensemble {args.ensemble} must be >= 0")
    if args.table is not None and args.table != "6.3":
        raise UsageError(f"--table {args.table!r} is unknown; allowed: 6.3")
    if args.processes is not None and args.processes < 1:
        raise UsageError(f"--processes {args.processes} must be >= 1")
    t0 = time.perf_counter()
    if args.table:
        res = table_6_3(args.processes, ensemble=args.ensemble)
        text = format_table_6_3(res)
        plots = plot_table_6_3(res, args.plot) if args.plot else []
    elif args.compare_smci:
        res = compare_smci(processes=args.processes)
        g = res["smci_gains"]
        text = (format_rows(res["rows"], ("rmse_transient",)) + f"\nSMC-I gains (constants): joint 1 a = {g[0]['a']:g}, b = {g[0]['b']:g}; "
                f"joint 2 a = {g[1]['a']:g}, b = {g[1]['b']:g}. hf rms: torque rms above {res['hf_cutoff_hz']:g} Hz "
                "(16-20 s) [N m]; rmse_transient: RMSE over "
                f"{res['transient_window_s'][0]:g}-{res['transient_window_s'][1]:g} s (after the step).")
        plots = plot_compare(res, args.plot) if args.plot else []
        if not args.json:
            res.pop("logs")
    else:
        res = resolution_study(processes=args.processes)
        text = ("encoder resolution (double base motion):\n" + format_rows(res["resolution"])
                + f"\n\nsampling period (SMC-RSSI, attitude_global double; admissible Ts < "
                  f"{1e3 * res['sampling_period_limit']:.3f} ms):\n" + format_rows(res["sampling"], ("admissible",)))
        plots = plot_resolution(res, args.plot) if args.plot else []
    wall = time.perf_counter() - t0
    if plots:
        res["plots"] = plots
    if args.json:
        print(dumps(res))
        return 0
    print(text)
    print(f"wall time {wall:.1f} s")
    for p in plots:
        print(f"figure  {p}")
    return 0


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(study_main))
