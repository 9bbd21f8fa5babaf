#!/usr/bin/env python3
"""Start the ROS 2 rig graph on a scenario, record an MCAP bag and print the run's metrics.

    scripts/run_rig.py [SCENARIO] [--mode lockstep|realtime] [--duration S] [--controller NAME]
                       [--base-source encoder|estimator] [--bag PATH] [--layout single-process|multi-process]
                       [--executor events|single|multi] [--params FILE] [--domain-id N]
                       [--sampling-period S] [--torque-limit-scale X] [--network localhost|subnet]
                       [--realtime-priority P] [--ensemble N] [--json]

The metrics are recomputed from the finished bag (as scripts/analyze_bag.py does). SIGINT/SIGTERM
stop the run and finalise the bag. ``--ensemble N`` (lockstep) then runs N perturbed copies of the
scenario (obm_control.ensemble), one graph and one bag each (``<bag>-memberNN.mcap``), and adds
rmse_median, rmse_p05, rmse_p95, rmse_min, rmse_max beside the unperturbed rmse.
"""
from __future__ import annotations

import argparse
import sys


def rig_main(argv=None) -> int:
    from obm_msgs_py.jsonable import dumps
    from obm_control.graph import EXECUTORS, LAYOUTS, MODES, GraphOptions, RigGraph
    from obm_control.node_params import check_parameter_file
    from obm_plant.paths import config_dir

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default=None, help="scenario YAML path or name (default: default)")
    ap.add_argument("--mode", choices=MODES, default="lockstep")
    ap.add_argument("--duration", type=float, metavar="S")
    ap.add_argument("--controller", help="control law: PID, K11..K23, SMC-RSSI[-robust|-example], SMC-I")
    ap.add_argument("--base-source", choices=("encoder", "estimator"), help="base angle from the encoder or the estimator")
    ap.add_argument("--bag", metavar="PATH", help="bag file (default runs/<scenario>-<mode>-<time>.mcap)")
    ap.add_argument("--layout", choices=LAYOUTS, default="single-process")
    ap.add_argument("--executor", choices=EXECUTORS, default="events")
    ap.add_argument("--params", metavar="FILE", help="node parameter file (default config/nodes/rig.yaml)")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: the environment's)")
    ap.add_argument("--sampling-period", type=float, metavar="S", help="control/measurement period Ts [s] (e.g. 0.001)")
    ap.add_argument("--torque-limit-scale", type=float, metavar="X", help="multiply the motor torque limits (study setting)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--network", choices=("localhost", "subnet"),
                    help="DDS discovery range (default: LOCALHOST unless ROS_AUTOMATIC_DISCOVERY_RANGE is set)")
    ap.add_argument("--realtime-priority", type=int, default=0, metavar="P",
                    help="realtime, opt-in: SCHED_FIFO priority P for the rig (P+1 for the plant's sampling thread; "
                         "needs CAP_SYS_NICE); default 0 = normal scheduling")
    ap.add_argument("--ensemble", type=int, metavar="N",
                    help="lockstep: also run N perturbed copies (one graph and bag each) and report the RMSE spread")
    args = ap.parse_args(argv)
    if args.ensemble is not None and (args.ensemble < 1 or args.mode != "lockstep"):
        from obm_msgs_py.errors import UsageError
        raise UsageError(f"--ensemble = {args.ensemble}: needs N >= 1 and --mode lockstep")
    params_file = args.params or config_dir() / "nodes" / "rig.yaml"
    if args.params or params_file.is_file():          # (the graph runs without the default file too)
        check_parameter_file(params_file)
    scenario, tmp = scenario_with_overrides(args.scenario, args.sampling_period, args.torque_limit_scale)
    opts = GraphOptions(scenario=scenario, mode=args.mode, duration=args.duration,
                        controller=args.controller, base_source=args.base_source,
                        bag=args.bag, layout=args.layout,
                        executor=args.executor, params_file=args.params, domain_id=args.domain_id,
                        network=args.network, realtime_priority=args.realtime_priority)
    graph = RigGraph(opts)
    try:
        m = graph.run()
        if args.ensemble:
            from obm_control.ensemble import EnsembleSpec
            from obm_control.graph.ensemble import run_graph_ensemble
            m.update(run_graph_ensemble(opts=opts, scenario=graph.scenario, spec=EnsembleSpec(n=args.ensemble),
                                        bag=graph.bag_path))
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    m.update(sampling_period=graph.scenario.Ts, torque_limit_scale=graph.scenario.torque_limit_scale)
    if args.json:
        print(dumps(m))
        return 0
    print_summary(m)
    return 0


def scenario_with_overrides(spec, Ts, torque_limit_scale):
    """(scenario spec, temporary file): a scenario file with Ts / torque_limit_scale replaced, if given."""
    if Ts is None and torque_limit_scale is None:
        return spec, None
    import tempfile
    from pathlib import Path

    import yaml

    from obm_plant.scenario import load_scenario
    sc = load_scenario(spec, Ts=Ts, torque_limit_scale=torque_limit_scale)
    fd, path = tempfile.mkstemp(prefix=f"{sc.name}-", suffix=".yaml")
    with open(fd, "w") as fh:
        yaml.safe_dump({**sc.to_dict(), "description": sc.description}, fh, sort_keys=False)
    return path, Path(path)


def print_summary(m: dict) -> None:
    lat = m["latency_us"]
    print(f"scenario    {m['scenario']}  ({m['mode']}, {m['layout']}, executor {m['executor']})")
    print(f"controller  {m['controller']}")
    if m.get("torque_limit_scale", 1.0) != 1.0:
        print(f"torque      limits scaled x{m['torque_limit_scale']:g} (study setting, not the motors)")
    print(f"RMSE        {m['rmse']:.4f} {m['rmse_unit']}  (steady state, last 4 s)")
    if "ensemble_n" in m:
        from obm_control.ensemble import format_interval
        print(f"ensemble    {format_interval(m)} {m['rmse_unit']}  (median [p05–p95] of {m['ensemble_n']} perturbed "
              f"lockstep runs; bags {m['ensemble_bags'][0]} …)")
    print(f"peak torque {m['peak_torque'][0]:.4f}, {m['peak_torque'][1]:.4f} N m;  saturated "
          f"{100 * m['saturated_fraction'][0]:.2f} %, {100 * m['saturated_fraction'][1]:.2f} %")
    rtf = m.get("real_time_factor")
    print(f"time        {m['sim_time_s']:.2f} s simulated in {m['wall_time_s']:.2f} s"
          + (f" ({rtf:.1f}x real time)" if rtf else ""))
    us = {q: "n/a" if lat.get(q) is None else f"{lat[q]:.0f}" for q in ("p50", "p99", "max")}   # whole µs
    print(f"latency     p50 {us['p50']} us, p99 {us['p99']} us, max {us['max']} us;  deadline misses "
          f"{m['deadline_misses']}, watchdog trips {m['watchdog_trips']}"
          + (f", overruns {m['overruns']}" if m.get("mode") == "realtime" else "")
          + (f";  foreign commands {m['commands_foreign']}" if m.get("commands_foreign") else ""))
    print("messages    " + ", ".join(f"{k} {v}" for k, v in m["message_counts"].items()))
    if m.get("interrupted"):
        print("note        run interrupted; the bag holds what was recorded")
    if m.get("bag_write_error"):
        lost = ", ".join(f"{k} {v}" for k, v in m.get("messages_not_in_bag", {}).items() if v)
        print(f"note        the bag stopped at a write error ({m['bag_write_error']}); the rig ran on; "
              f"received but not in the bag: {lost or 'none'}")
    print(f"bag         {m['bag']}")


if __name__ == "__main__":
    from obm_control.cli.args import run_main
    sys.exit(run_main(rig_main))
