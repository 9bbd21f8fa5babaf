"""``obm estimate oracle``: the gravity-aided bound's oracle in the closed loop at sea, decomposed, in the lab.

    obm estimate oracle [--case A1|…|C2] [--problem P] [--controller PID|K22] [--members N]
                        [--seed S] [--duration T] [--hull linear|true] [--decompose | --lab] [--json]

Runs ``ship_<case>_<problem>`` with the controller reading the oracle's base angle
(:mod:`obm_control.gravity_oracle`: the gravity-aided EKF with the true payload, the true linear ship
and the TRUE encounter frequency) and, for the ratio, with the base encoder; an ensemble of the
unperturbed run and ``--members`` perturbed copies. Prints ē over 40–160 s (median, min–max; mm for
position_global, deg otherwise), the base-angle error of each, and oracle / encoder. The answer to
"can any estimator of the gravity-aided structure meet ē ≤ 2× the encoder case on this cell?"; on
ships B and C (nonlinear hulls) the linear oracle is no bound: ``--hull true`` tells it the hull's
cubic stiffness too.

``--decompose`` answers instead what the oracle knows that matters, offline on the bound section's
record (the base encoder in the loop, PID): the base-angle RMSE over 40–160 s of the online
``gravity_aided``, the oracle, and the oracle with one ingredient replaced by what the online method
has or by a wrong value (:func:`obm_control.gravity_oracle.decompose`).

``--lab`` gives the bound in the ``lab`` rig profile (:func:`obm_control.gravity_oracle.lab_bound`,
PID, base encoder in the loop): the oracle told the torques that act on the links (every effect
known), the same oracle told the commanded torque (what the rig knows), and the online methods on the
same record; base-angle RMSE over 40–160 s and the whole run [deg].
"""
from __future__ import annotations

import sys

from obm_msgs_py.errors import UsageError
from obm_plant.ship_roll import CASES

from ..cli.args import run_main
from ..ship_records import PROBLEMS
from . import flags

PROG = "obm estimate oracle"
MEMBERS = 4          # the closed loop's perturbed members by default


def run(*, case: str = "A1", problem: str = "position_global", controller: str | None = None,
        members: int | None = None, seed: int = 0, duration: float | None = None, hull: str | None = None,
        decompose: bool = False, lab: bool = False) -> dict:
    """:func:`obm_control.gravity_oracle.closed_loop` of one cell (``decompose``: its
    :func:`~obm_control.gravity_oracle.decompose`; ``lab``: its :func:`~obm_control.gravity_oracle.lab_bound`).
    ``controller`` (default PID), ``members`` (default :data:`MEMBERS`) and ``hull`` (default linear)
    are the closed loop's."""
    if members is not None and members < 0:
        raise UsageError(f"--members {members}: must be >= 0")
    if duration is not None and not duration > 40.0:
        raise UsageError(f"--duration {duration}: must be > 40 s (the window is 40–160 s)")
    if decompose and lab:
        raise UsageError("--decompose and --lab: one at a time")
    if hull is not None and (decompose or lab):
        raise UsageError("--hull is the closed loop's; --decompose and --lab run the linear oracle")
    if decompose:
        if duration is not None or members is not None:
            raise UsageError("--duration and --members are the closed loop's; --decompose runs the bound's 160 s record")
        from ..gravity_oracle import decompose as _decompose
        return _decompose(case=case, problem=problem, seed=seed)
    if lab:
        if controller is not None or members is not None:
            raise UsageError("--controller and --members are the closed loop's; --lab runs the bound's record (PID)")
        from ..gravity_oracle import lab_bound
        out = lab_bound(case=case, problem=problem, seed=seed, duration=duration)
        for k in ("oracle_link_torque", "oracle_commanded_torque"):
            out[k].pop("by_sigma_tau")
        return out
    from ..gravity_oracle import closed_loop
    return closed_loop(case=case, problem=problem, law=controller or "PID",
                       members=MEMBERS if members is None else members, seed=seed, duration=duration,
                       hull=hull or "linear")


def format_text(r: dict) -> str:
    if r.get("rig_profile") == "lab":                               # --lab
        lines = [f"ship_{r['case']}_{r['problem']}, lab rig (base encoder in the loop, PID): base-angle RMSE [deg], "
                 "40–160 s / whole run"]
        for k in ("oracle_link_torque", "oracle_commanded_torque", "gravity_aided", "resonant"):
            v = r[k]
            extra = f"   (√S_τ = {v['sigma_tau'][0]:g}, {v['sigma_tau'][1]:g} N m √s)" if "sigma_tau" in v else ""
            lines.append(f"  {k:24} {v['window']:.4f} / {v['all']:.4f}{extra}")
        lines.append(f"  commanded − link torque rms [N m]: {r['torque_difference_rms_Nm']}")
        return "\n".join(lines)
    if "oracle" in r and not isinstance(r["oracle"], dict):       # --decompose
        lines = [f"ship_{r['case']}_{r['problem']} (base encoder in the loop, PID): base-angle RMSE over 40–160 s [deg]"]
        lines += [f"  {k:28} {v}" for k, v in r.items() if k not in ("case", "problem", "seed")]
        return "\n".join(lines)
    unit = "mm" if r["problem"] == "position_global" else "deg"
    lines = [f"ship_{r['case']}_{r['problem']}, {r['law']}, {r['hull']} hull, {r['n']} runs: ē over the window [{unit}], "
             "median (min–max); base-angle error median [deg]"]
    for name in ("oracle", "encoder"):
        o = r[name]
        lines.append(f"  {name:8} {o['rmse_window_median']:.4f} ({o['rmse_window_min']:.4f}–{o['rmse_window_max']:.4f})"
                     f"   base error {o['base_rmse_deg_median']:.4f}")
    lines.append(f"  oracle / encoder {r['ratio']:.2f}   ({r['wall_s']:.1f} s)")
    return "\n".join(lines)


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("--case", default="A1", choices=list(CASES), help="ship and wave case (default A1)")
    ap.add_argument("--problem", default="position_global", choices=PROBLEMS,
                    help="the arm's task (default position_global)")
    flags.add_controller(ap, help="control law (default PID)")
    ap.add_argument("--members", type=int, metavar="N",
                    help=f"perturbed ensemble members besides the unperturbed run (default {MEMBERS})")
    flags.add_seed(ap, help="seed of the ship phases, >= 0 (default 0)")
    ap.add_argument("--duration", type=float, metavar="T", help="run length [s] (default the scenario's 160 s)")
    ap.add_argument("--hull", choices=("linear", "true"),
                    help="the oracle's hull: linear (default) or true (with the cubic stiffness of ships B, C)")
    ap.add_argument("--decompose", action="store_true",
                    help="offline: which of the oracle's ingredients matters (see above)")
    ap.add_argument("--lab", action="store_true", help="the bound in the lab rig profile (see above)")
    flags.add_json(ap)
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    flags.check_controller(args.controller)
    out = run(case=args.case, problem=args.problem, controller=args.controller, members=args.members,
              seed=args.seed, duration=args.duration, hull=args.hull, decompose=args.decompose, lab=args.lab)
    flags.emit(out, args, format_text)
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
