"""``obm rig``: start the ROS 2 rig graph on a scenario, record an MCAP bag and print the run's metrics.

    obm rig [SCENARIO] [--mode lockstep|realtime] [--duration S] [--controller NAME]
            [--base-source encoder|estimator] [--payload-width MM] [--resolution DEG] [--base-resolution DEG]
            [--base-filter none|resonator]
            [--sampling-period S] [--torque-limit-scale X] [--estimator-method M] [--rig-profile ideal|lab]
            [--bag PATH] [--layout single-process|multi-process] [--executor events|single|multi] [--params FILE]
            [--domain-id N] [--network localhost|subnet] [--realtime-priority P] [--cpu-latency US|off]
            [--ensemble N]
            [--json] [--plot DIR]

The metrics are recomputed from the finished bag (as ``obm bag analyze`` does); ``--plot DIR`` draws
the bag's figures. SIGINT/SIGTERM stop the run and finalise the bag. ``--ensemble N`` (lockstep)
then runs N perturbed copies of the scenario (:mod:`obm_control.ensemble`), one graph and one bag
each (``<bag>-memberNN.mcap``), and adds rmse_median, rmse_p05, rmse_p95, rmse_min, rmse_max beside
the unperturbed rmse.
"""
from __future__ import annotations

import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm rig"


def scenario_with_overrides(spec, *, Ts=None, torque_limit_scale=None, payload_width_mm=None, resolution_deg=None,
                            estimator_method=None, rig_profile=None, base_resolution_deg=None, base_filter=None):
    """(scenario spec, temporary file): a scenario file with the given keys replaced, or ``(spec, None)``
    when none is given (the nodes read the scenario from a file)."""
    over = {"Ts": Ts, "torque_limit_scale": torque_limit_scale, "payload_width_mm": payload_width_mm,
            "resolution_deg": resolution_deg, "rig_profile": rig_profile, "base_resolution_deg": base_resolution_deg,
            "base_filter": base_filter}
    if all(v is None for v in over.values()) and estimator_method is None:
        return spec, None
    import tempfile
    from pathlib import Path

    import yaml

    from obm_plant.scenario import load_scenario
    sc = flags.with_estimator_method(load_scenario(spec, **over), estimator_method)
    fd, path = tempfile.mkstemp(prefix=f"{sc.name}-", suffix=".yaml")
    with open(fd, "w") as fh:
        yaml.safe_dump({**sc.to_dict(), "description": sc.description}, fh, sort_keys=False)
    return path, Path(path)


def run(*, scenario=None, mode: str = "lockstep", duration=None, controller=None, base_source=None,
        payload_width_mm=None, resolution_deg=None, Ts=None, torque_limit_scale=None, estimator_method=None,
        bag=None, layout: str = "single-process", executor: str = "events", params=None, domain_id=None,
        network=None, realtime_priority: int = 0, cpu_latency_us: int | None = 0, ensemble: int | None = None,
        plot=None, rig_profile=None, live: dict | None = None, base_resolution_deg=None, base_filter=None) -> dict:
    """One recorded run of the rig graph; the metrics dict recomputed from its bag (and the
    ensemble's spread, the figure paths). ``live``: also start the live server (``obm live``, its own
    process; keywords of :class:`obm_control.live.launch.LiveProcess`), the run waiting for it at start."""
    from obm_control.graph import GraphOptions, RigGraph
    from obm_control.node_params import check_parameter_file
    from obm_plant.paths import config_dir

    if ensemble is not None and (ensemble < 1 or mode != "lockstep"):
        raise UsageError(f"--ensemble {ensemble}: needs N >= 1 and --mode lockstep")
    params_file = params or config_dir() / "nodes" / "rig.yaml"
    if params or params_file.is_file():          # (the graph runs without the default file too)
        check_parameter_file(params_file)
    spec, tmp = scenario_with_overrides(scenario, Ts=Ts, torque_limit_scale=torque_limit_scale,
                                        payload_width_mm=payload_width_mm, resolution_deg=resolution_deg,
                                        estimator_method=estimator_method, rig_profile=rig_profile,
                                        base_resolution_deg=base_resolution_deg, base_filter=base_filter)
    live_proc = None
    if live is not None:
        from obm_control.live.launch import LiveProcess
        live_proc = LiveProcess(scenario=spec, domain_id=domain_id, network=network, **live)
    opts = GraphOptions(scenario=spec, mode=mode, duration=duration, controller=controller, base_source=base_source,
                        bag=bag, layout=layout, executor=executor, params_file=params, domain_id=domain_id,
                        network=network, realtime_priority=realtime_priority, cpu_latency_us=cpu_latency_us,
                        **(live_proc.graph_options(mode=mode) if live_proc else {}))
    try:
        graph = RigGraph(opts)
        m = graph.run()
        if ensemble:
            from obm_control.ensemble import EnsembleSpec
            from obm_control.graph.ensemble import run_graph_ensemble
            m.update(run_graph_ensemble(opts=opts, scenario=graph.scenario, spec=EnsembleSpec(n=ensemble),
                                        bag=graph.bag_path))
    finally:
        if live_proc is not None:
            live_proc.stop()
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    m.update(sampling_period=graph.scenario.Ts, torque_limit_scale=graph.scenario.torque_limit_scale)
    if plot:
        from obm_control.baglog import read_run
        from obm_control.plots import plot_bag
        m["plots"] = [str(p) for p in plot_bag(read_run(m["bag"]), plot)]
    return m


def format_summary(m: dict) -> str:
    """The text summary of a run's metrics (``obm rig``, ``obm bag analyze``)."""
    lat = m["latency_us"]
    lines = [f"scenario    {m['scenario']}  ({m['mode']}, {m['layout']}, executor {m['executor']})",
             f"controller  {m['controller']}"]
    if m.get("torque_limit_scale", 1.0) != 1.0:
        lines.append(f"torque      limits scaled x{m['torque_limit_scale']:g} (study setting, not the motors)")
    lines.append(f"RMSE        {m['rmse']:.4f} {m['rmse_unit']}  (steady state, last 4 s)")
    if "ensemble_n" in m:
        from obm_control.ensemble import format_interval
        lines.append(f"ensemble    {format_interval(m)} {m['rmse_unit']}  (median [p05–p95] of {m['ensemble_n']} "
                     f"perturbed lockstep runs; bags {m['ensemble_bags'][0]} …)")
    lines.append(f"peak torque {m['peak_torque'][0]:.4f}, {m['peak_torque'][1]:.4f} N m;  saturated "
                 f"{100 * m['saturated_fraction'][0]:.2f} %, {100 * m['saturated_fraction'][1]:.2f} %")
    rtf = m.get("real_time_factor")
    lines.append(f"time        {m['sim_time_s']:.2f} s simulated in {m['wall_time_s']:.2f} s"
                 + (f" ({rtf:.1f}x real time)" if rtf else ""))
    us = {q: "n/a" if lat.get(q) is None else f"{lat[q]:.0f}" for q in ("p50", "p99", "max")}   # whole µs
    lines.append(f"latency     p50 {us['p50']} us, p99 {us['p99']} us, max {us['max']} us;  deadline misses "
                 f"{m['deadline_misses']}, watchdog trips {m['watchdog_trips']}"
                 + (f", overruns {m['overruns']}" if m.get("mode") == "realtime" else "")
                 + (f";  foreign commands {m['commands_foreign']}" if m.get("commands_foreign") else ""))
    lines.append("messages    " + ", ".join(f"{k} {v}" for k, v in m["message_counts"].items()))
    if m.get("interrupted"):
        lines.append("note        run interrupted; the bag holds what was recorded")
    if m.get("bag_write_error"):
        lost = ", ".join(f"{k} {v}" for k, v in m.get("messages_not_in_bag", {}).items() if v)
        lines.append(f"note        the bag stopped at a write error ({m['bag_write_error']}); the rig ran on; "
                     f"received but not in the bag: {lost or 'none'}")
    lines.append(f"bag         {m['bag']}")
    return "\n".join(lines)


def _cpu_latency(text: str) -> int | None:
    """``--cpu-latency``: 'off' or an integer >= 0 [µs]."""
    import argparse
    if text == "off":
        return None
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer >= 0 [µs] or 'off'")
    return value


def parser():
    from obm_control.graph import EXECUTORS, LAYOUTS, MODES
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("scenario", nargs="?", default=None, help="scenario YAML path or name (default: default)")
    ap.add_argument("--mode", choices=MODES, default="lockstep",
                    help="lockstep (the plant owns simulated time) or realtime (wall-clock deadlines)")
    flags.add_scenario_overrides(ap, rig_profile=True)
    ap.add_argument("--bag", metavar="PATH", help="bag file (default runs/<scenario>-<mode>-<time>.mcap)")
    ap.add_argument("--layout", choices=LAYOUTS, default="single-process",
                    help="all nodes in this process, or one process per node")
    ap.add_argument("--executor", choices=EXECUTORS, default="events", help="rclpy executor of the nodes")
    ap.add_argument("--params", metavar="FILE", help="node parameter file (default config/nodes/rig.yaml)")
    flags.add_domain_id(ap)
    ap.add_argument("--network", choices=("localhost", "subnet"),
                    help="DDS discovery range (default: LOCALHOST unless ROS_AUTOMATIC_DISCOVERY_RANGE is set)")
    ap.add_argument("--realtime-priority", type=int, default=0, metavar="P",
                    help="realtime, opt-in: SCHED_FIFO priority P for the rig's nodes (P+1 for the plant's sampling "
                         "thread; multi-process: the node processes, not the recorder's; needs CAP_SYS_NICE); "
                         "default 0 = normal scheduling")
    ap.add_argument("--cpu-latency", type=_cpu_latency, default=0, metavar="US|off",
                    help="hold a CPU wake-up latency target of US µs while the run lasts (Linux PM QoS, "
                         "/dev/cpu_dma_latency; needs root, else a warning): 0 keeps idle CPUs polling, so that a "
                         "sample's threads wake at once; off: the system's idle states (default 0)")
    ap.add_argument("--ensemble", type=int, metavar="N",
                    help="lockstep: also run N perturbed copies (one graph and bag each) and report the RMSE spread")
    ap.add_argument("--live", action="store_true", help="also serve the live view (obm live: a Foxglove WebSocket "
                    "server and the dashboard page, its own process); the run waits for it at start")
    ap.add_argument("--live-port", type=int, default=8765, metavar="P",
                    help="--live: WebSocket port P, the dashboard page on P+1 (default 8765; 0: any free ports)")
    flags.add_json(ap)
    flags.add_plot(ap, "write the bag's PNG figures to DIR")
    return ap


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    flags.check_common(args)
    over = flags.scenario_overrides(args)
    m = run(scenario=args.scenario, mode=args.mode, duration=over["duration"], controller=args.controller,
            base_source=args.base_source, payload_width_mm=over["payload_width_mm"],
            resolution_deg=over["resolution_deg"], Ts=over["Ts"], torque_limit_scale=over["torque_limit_scale"],
            estimator_method=args.estimator_method, bag=args.bag, layout=args.layout, executor=args.executor,
            params=args.params, domain_id=args.domain_id, network=args.network,
            realtime_priority=args.realtime_priority, cpu_latency_us=args.cpu_latency, ensemble=args.ensemble,
            plot=args.plot,
            rig_profile=over.get("rig_profile"), base_resolution_deg=over["base_resolution_deg"],
            base_filter=over.get("base_filter"),
            live={"port": args.live_port, "http_port": args.live_port and args.live_port + 1} if args.live else None)
    if args.json:
        print(dumps(m))
    else:
        print(format_summary(m))
        for p in m.get("plots", []):
            print(f"figure      {p}")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
