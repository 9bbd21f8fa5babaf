#!/usr/bin/env python3
"""Run a scenario headless and print its metrics.

    scripts/simulate.py [SCENARIO] [--controller NAME] [--payload-width MM] [--resolution DEG]
                        [--duration S] [--base-source encoder|estimator] [--sampling-period S]
                        [--torque-limit-scale X] [--estimator-method proposed|resonant] [--json] [--plot DIR]
                        [--ensemble N [--ensemble-seed S]]

--ensemble N also runs N perturbed copies of the scenario (obm_control.ensemble: encoder zero offsets
within 1e-3 quantum, initial angles within 1e-9 rad, gyro seeds) and reports rmse_median, rmse_p05,
rmse_p95, rmse_min, rmse_max beside the unperturbed rmse: the quantised loop is chaotic, one run is
one draw (docs/findings.md).

SCENARIO is a YAML path or a name under config/scenarios/ (default: the embedded default,
attitude_global_double).
"""
from __future__ import annotations

import argparse
import sys


def simulate_main(argv=None) -> int:
    from obm_msgs_py.jsonable import dumps
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default=None, help="scenario YAML path or name (default: default)")
    ap.add_argument("--controller", help="control law: PID, K11..K23, SMC-RSSI[-robust|-example], SMC-I")
    ap.add_argument("--payload-width", type=float, metavar="MM", help="payload width 0..10 mm")
    ap.add_argument("--resolution", type=float, metavar="DEG", help="encoder resolution [deg]")
    ap.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    ap.add_argument("--base-source", choices=("encoder", "estimator"), help="base angle from the encoder or the gyro estimator")
    ap.add_argument("--sampling-period", type=float, metavar="S", help="control/measurement period Ts [s] (e.g. 0.001)")
    ap.add_argument("--torque-limit-scale", type=float, metavar="X", help="multiply the motor torque limits (study setting)")
    ap.add_argument("--estimator-method", choices=("proposed", "resonant"),
                    help="base estimator method (keeps the scenario's estimator block if it names the same method)")
    ap.add_argument("--ensemble", type=int, metavar="N", help="also run N perturbed copies and report the RMSE spread")
    ap.add_argument("--ensemble-seed", type=int, default=0, metavar="S", help="seed of the ensemble's draws (0)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--plot", metavar="DIR", help="write PNG figures to DIR")
    args = ap.parse_args(argv)
    if args.ensemble is not None and args.ensemble < 1:
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--ensemble = {args.ensemble} must be >= 1")
    sc = load_scenario(args.scenario, controller=args.controller, payload_width_mm=args.payload_width,
                       resolution_deg=args.resolution, duration=args.duration, base_source=args.base_source,
                       Ts=args.sampling_period, torque_limit_scale=args.torque_limit_scale)
    if args.estimator_method is not None and args.estimator_method != sc.estimator.get("method", "proposed"):
        sc = sc.replace(estimator={"method": args.estimator_method})
    res = simulate(scenario=sc)
    m = dict(res.metrics, sampling_period=sc.Ts, torque_limit_scale=sc.torque_limit_scale)
    if args.ensemble is not None:
        from obm_control.runner import simulate_any
        from obm_control.ensemble import EnsembleSpec, run as run_ensemble
        spec = EnsembleSpec(n=args.ensemble, seed=args.ensemble_seed)
        ens = run_ensemble(scenario=sc, spec=spec, simulate=lambda **kw: simulate_any(**kw)[0])
        m.update({k: ens[k] for k in ("ensemble_n", "rmse_median", "rmse_p05", "rmse_p95", "rmse_min", "rmse_max",
                                      "ensemble", "ensemble_rmse")})
    if args.plot:
        from obm_control.plots import plot_run
        from obm_plant.build import build_rig
        true_params, _, _, tau_max = build_rig(sc)
        m["plots"] = [str(p) for p in plot_run(res.log, sc.problem, true_params, tau_max, args.plot, sc.name)]
    if args.json:
        print(dumps(m))
    else:
        print(f"scenario    {sc.name}  ({sc.problem}, base {sc.oscillation['model']} from {sc.base_source}, payload "
              f"{sc.payload_width_mm:g} mm, encoder {sc.encoder_resolution_deg:g} deg, Ts {sc.Ts:g} s)")
        print(f"controller  {m['controller']}")
        if sc.torque_limit_scale != 1.0:
            print(f"torque      limits scaled x{sc.torque_limit_scale:g} (study setting, not the motors)")
        print(f"RMSE        {m['rmse']:.4f} {m['rmse_unit']}  (steady state, last 4 s)")
        if "ensemble_n" in m:
            from obm_control.ensemble import format_interval
            print(f"ensemble    {format_interval(m)} {m['rmse_unit']}  (median [p05–p95] of {m['ensemble_n']} "
                  f"perturbed copies; min {m['rmse_min']:.4f}, max {m['rmse_max']:.4f})"
                  if m["rmse_median"] is not None else f"ensemble    a member stopped (see --json ensemble_rmse)")
        if "rmse_window" in m:
            w = m["rmse_window"]
            if w["rmse"] is None:
                print(f"RMSE window none (no sample in {w['t0']:g}–{w['t1']:g} s)")
            else:
                print(f"RMSE window {w['rmse']:.4f} {m['rmse_unit']}  ({w['t0']:g}–{w['t1']:g} s; base-angle error "
                      f"{w.get('base_rmse_deg', float('nan')):.3f} deg)")
        print(f"peak torque {m['peak_torque'][0]:.4f}, {m['peak_torque'][1]:.4f} N m")
        print(f"saturated   {100 * m['saturated_fraction'][0]:.2f} %, {100 * m['saturated_fraction'][1]:.2f} % of samples")
        print(f"time        {m['sim_time_s']:.2f} s simulated in {m['wall_time_s']:.3f} s "
              f"({m['real_time_factor']:.0f}x real time)")
        for p in m.get("plots", []):
            print(f"figure      {p}")
    return 0


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(simulate_main))
