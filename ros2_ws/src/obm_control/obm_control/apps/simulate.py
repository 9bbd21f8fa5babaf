"""``obm simulate``: run a scenario headless (no ROS) and print its metrics.

    obm simulate [SCENARIO] [--controller NAME] [--payload-width MM] [--resolution DEG] [--base-resolution DEG]
                 [--base-filter none|resonator]
                 [--duration S]
                 [--base-source encoder|estimator] [--sampling-period S] [--torque-limit-scale X]
                 [--estimator-method proposed|resonant] [--rig-profile ideal|lab] [--seed S] [--ensemble N]
                 [--json] [--plot DIR]

SCENARIO is a YAML path or a name under config/scenarios/ (default: the embedded default,
attitude_global_double). ``--rig-profile lab`` runs the lab rig (hardware effects of
config/rigs/lab.yaml, docs/lab.md; the scenario's ``rig.effects`` apply). ``--ensemble N`` also runs N perturbed copies of the scenario
(:mod:`obm_control.ensemble`: encoder zero offsets within 1e-3 quantum, initial angles within 1e-9
rad, gyro seeds; with the lab profile also the encoder edge-noise seed) and reports rmse_median, rmse_p05, rmse_p95, rmse_min, rmse_max beside the
unperturbed rmse: the quantised loop is chaotic, one run is one draw (docs/findings.md).
``--seed S`` without ``--ensemble`` runs one perturbed trial instead of the unperturbed scenario:
the same perturbation family drawn with seed S (member 0 of ``--ensemble N --seed S``,
:func:`obm_control.ensemble.trial_scenario`); its metrics carry ``seed`` and ``perturbation``.
Without ``--seed`` the run is the scenario as given. With ``--ensemble N``, S (default 0) seeds the
members and the reported ``rmse`` stays the unperturbed run's.
``torque_rms_above_20hz`` (per joint, N m): the chattering measure, the rms of the applied torque's
content above 20 Hz over the steady-state window (:func:`obm_control.metrics.torque_rms_above`).
"""
from __future__ import annotations

import sys

from obm_msgs_py.errors import UsageError

from ..cli.args import run_main
from . import flags

PROG = "obm simulate"
ENSEMBLE_KEYS = ("ensemble_n", "rmse_median", "rmse_p05", "rmse_p95", "rmse_min", "rmse_max", "ensemble",
                 "ensemble_rmse")


def run(*, scenario, ensemble: int | None = None, seed: int | None = None, plot: str | None = None) -> dict:
    """Metrics of one headless run, plus an ensemble spread and figure paths.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    ensemble : int, optional
        Also run this many perturbed copies drawn with ``seed`` (default 0) and report their spread;
        the run itself is then the unperturbed scenario.
    seed : int, optional
        Without ``ensemble``: run one perturbed trial drawn with this seed
        (:func:`obm_control.ensemble.trial_scenario`) in place of the scenario as given; the metrics
        carry ``seed`` and ``perturbation``. None (default): the scenario as given.
    plot : str, optional
        Directory for the run's figures.
    """
    from obm_control.ensemble import check_seed, trial_scenario
    from obm_control.metrics import run_summary
    from obm_control.runner import simulate
    if seed is not None:
        seed = check_seed(seed)
    sc = scenario
    trial = ensemble is None and seed is not None
    if trial:
        sc = trial_scenario(scenario, seed)
    res = simulate(scenario=sc)
    m = run_summary(sc, res)
    if trial:
        m["seed"] = seed
        m["perturbation"] = {**sc.perturbation, "gyro_seed": int(sc.gyro["seed"])}
        if sc.rig_profile == "lab":
            from obm_plant.lab import noise_seed, resolve_lab
            m["perturbation"]["edge_noise_seed"] = noise_seed(sc, resolve_lab(sc.rig))
    if sc.rig_profile != "ideal":
        m["rig_profile"] = sc.rig_profile
        m["rig_status"] = _rig_status(sc)
    if ensemble is not None:
        from obm_control.runner import simulate_any
        from obm_control.ensemble import EnsembleSpec, run as run_ensemble
        ens = run_ensemble(scenario=sc, spec=EnsembleSpec(n=ensemble, seed=0 if seed is None else seed),
                           simulate=lambda **kw: simulate_any(**kw)[0])
        m.update({k: ens[k] for k in ENSEMBLE_KEYS})
        if "ensemble_window" in ens:
            m["ensemble_window"] = ens["ensemble_window"]
    if plot:
        from obm_control.plots import plot_run
        from obm_plant.build import build_rig
        true_params, _, _, tau_max = build_rig(sc)
        m["plots"] = [str(p) for p in plot_run(res.log, sc.problem, true_params, tau_max, plot, sc.name)]
    return m


def _rig_status(sc) -> dict:
    """The lab rig's effects as resolved (values and provenance) for the JSON output."""
    from obm_plant.lab import resolve_lab
    return resolve_lab(sc.rig).as_dict()


def format_text(sc, m: dict) -> str:
    rig = "" if sc.rig_profile == "ideal" else f", rig {sc.rig_profile}"
    b = sc.base_encoder_resolution_deg
    base_enc = "" if b is None else f" (base {b:g} deg)"
    if sc.base_filter:
        base_enc += f", base reading filtered ({sc.base_filter['model']})"
    lines = [f"scenario    {sc.name}  ({sc.problem}, base {sc.oscillation['model']} from {sc.base_source}, payload "
             f"{sc.payload_width_mm:g} mm, encoder {sc.encoder_resolution_deg:g} deg{base_enc}, Ts {sc.Ts:g} s{rig})",
             f"controller  {m['controller']}"]
    if sc.torque_limit_scale != 1.0:
        lines.append(f"torque      limits scaled x{sc.torque_limit_scale:g} (study setting, not the motors)")
    trial = f"; trial seed {m['seed']}" if "seed" in m else ""
    lines.append(f"RMSE        {m['rmse']:.4f} {m['rmse_unit']}  (steady state, last 4 s{trial})")
    if "ensemble_n" in m:
        from obm_control.ensemble import format_interval
        lines.append(f"ensemble    {format_interval(m)} {m['rmse_unit']}  (median [p05–p95] of {m['ensemble_n']} "
                     f"perturbed copies; min {m['rmse_min']:.4f}, max {m['rmse_max']:.4f})"
                     if m["rmse_median"] is not None else "ensemble    a member stopped (see --json ensemble_rmse)")
    if "rmse_window" in m:
        w = m["rmse_window"]
        if w["rmse"] is None:
            lines.append(f"RMSE window none (no sample in {w['t0']:g}–{w['t1']:g} s)")
        else:
            lines.append(f"RMSE window {w['rmse']:.4f} {m['rmse_unit']}  ({w['t0']:g}–{w['t1']:g} s; base-angle "
                         f"error {w.get('base_rmse_deg', float('nan')):.3f} deg)")
            ew = m.get("ensemble_window")
            if ew is not None:
                lines.append(f"  ensemble  {ew['median']:.4f} ({ew['min']:.4f}–{ew['max']:.4f}) {m['rmse_unit']}  (median "
                             f"(min–max) of the run and its {ew['runs'] - 1} copies)")
    lines += [f"peak torque {m['peak_torque'][0]:.4f}, {m['peak_torque'][1]:.4f} N m",
              f"chatter     {m['torque_rms_above_20hz'][0]:.3e}, {m['torque_rms_above_20hz'][1]:.3e} N m  "
              "(torque rms above 20 Hz, steady state)",
              f"saturated   {100 * m['saturated_fraction'][0]:.2f} %, {100 * m['saturated_fraction'][1]:.2f} % of "
              "samples",
              f"time        {m['sim_time_s']:.2f} s simulated in {m['wall_time_s']:.3f} s "
              f"({m['real_time_factor']:.0f}x real time)"]
    lines += [f"figure      {p}" for p in m.get("plots", [])]
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("scenario", nargs="?", default=None, help="scenario YAML path or name (default: default)")
    flags.add_scenario_overrides(ap, rig_profile=True)
    ap.add_argument("--ensemble", type=int, metavar="N", help="also run N perturbed copies and report the RMSE spread")
    flags.add_seed(ap, default=None, help="alone: run one perturbed trial drawn with seed S (the ensemble's "
                   "perturbations); with --ensemble: seed of the members (default 0); 0..2**32-1")
    flags.add_json(ap)
    flags.add_plot(ap)
    return ap


def _main(argv) -> int:
    from obm_msgs_py.jsonable import dumps
    args = parser().parse_args(argv)
    flags.check_common(args)
    if args.ensemble is not None and args.ensemble < 1:
        raise UsageError(f"--ensemble {args.ensemble}: must be >= 1")
    sc = flags.load_scenario_from_args(args)
    m = run(scenario=sc, ensemble=args.ensemble, seed=args.seed, plot=args.plot)
    print(dumps(m) if args.json else format_text(sc, m))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
