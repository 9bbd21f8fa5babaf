"""The one flag vocabulary of the ``obm`` verbs: each shared option is declared here once, with the
same spelling, meaning, units and help text wherever it applies.

=====================  ===================================================================
``--controller``       control law (PID, K11..K23, K1b1red.., SMC-RSSI[-robust|-example], SMC-I, SMC-RSSI-implicit..)
``--payload-width``    payload width [mm], 0..10
``--resolution``       encoder resolution [deg]
``--base-resolution``  the base encoder's own resolution [deg] (default: ``--resolution``'s)
``--base-filter``      the controller's filter of the base encoder reading: none or resonator
``--duration``         run length [s]
``--base-source``      base angle from the encoder or the gyro estimator
``--sampling-period``  control/measurement period Ts [s]
``--torque-limit-scale`` multiplier of the motor torque limits (a study setting)
``--estimator-method`` base estimator method (obm_estimation.METHODS)
``--rig-profile``      rig profile: ideal (today's rig) or lab (hardware effects, config/rigs/lab.yaml)
``--workers``          worker processes, >= 1 (default: one per core)
``--seed``             first random seed, >= 0
``--domain-id``        ROS_DOMAIN_ID of the graph, 0..232 (default: the environment's)
``--json``             print one JSON object
``--plot DIR``         write PNG figures to DIR
=====================  ===================================================================

Values are checked where they are parsed, against the same bounds as the scenario schema
(:mod:`obm_plant.schema`), so an error names the flag as typed: ``--payload-width -3: must be between
0 and 10 mm``.
"""
from __future__ import annotations

import argparse
import os

import numpy as np

from obm_msgs_py.errors import UsageError

CONTROLLER_HELP = ("control law: PID, K11..K23, K1b1red..K2b3red, SMC-RSSI[-robust|-example], SMC-I, "
                   "SMC-RSSI-implicit[-robust|-example]")
DOMAIN_ID_MAX = 232            # the largest ROS 2 domain id on Linux (UDP port range)

#: scenario override flags: (flag, dest, scenario schema field, unit); the bounds come from the schema
_SCENARIO_FLAGS = (
    ("--payload-width", "payload_width", ("ScenarioFile", "payload_width_mm"), "mm"),
    ("--resolution", "resolution", ("SensorsBlock", "encoder_resolution_deg"), "deg"),
    ("--base-resolution", "base_resolution", ("SensorsBlock", "base_encoder_resolution_deg"), "deg"),
    ("--duration", "duration", ("ScenarioFile", "duration"), "s"),
    ("--sampling-period", "sampling_period", ("ScenarioFile", "Ts"), "s"),
    ("--torque-limit-scale", "torque_limit_scale", ("ScenarioFile", "torque_limit_scale"), ""),
)


def _bounds(model: str, field: str) -> dict:
    """{"ge"|"gt": lo, "le"|"lt": hi} of a field of the scenario schema."""
    from obm_plant import schema
    out = {}
    for m in getattr(schema, model).model_fields[field].metadata:
        for k in ("ge", "gt", "le", "lt"):
            if getattr(m, k, None) is not None:
                out[k] = getattr(m, k)
    return out


def range_text(b: dict, unit: str = "") -> str:
    """'between 0 and 10 mm', '> 0 and <= 1e+06 s' from schema bounds."""
    u = f" {unit}" if unit else ""
    if "ge" in b and "le" in b:
        return f"between {b['ge']:g} and {b['le']:g}{u}"
    parts = [f"{'>=' if 'ge' in b else '>'} {b.get('ge', b.get('gt')):g}"] if ("ge" in b or "gt" in b) else []
    parts += [f"{'<=' if 'le' in b else '<'} {b.get('le', b.get('lt')):g}"] if ("le" in b or "lt" in b) else []
    return " and ".join(parts) + u


def check_bounds(flag: str, value: float, b: dict, unit: str = "") -> float:
    """``value`` if it lies in the bounds ``b``, else :class:`UsageError` naming ``flag`` as typed."""
    ok = (("ge" not in b or value >= b["ge"]) and ("gt" not in b or value > b["gt"])
          and ("le" not in b or value <= b["le"]) and ("lt" not in b or value < b["lt"]))
    if not (ok and np.isfinite(value)):
        raise UsageError(f"{flag} {value:g}: must be {range_text(b, unit)}")
    return value


def parser_for(prog: str, doc: str | None, **kw):
    """The verb's argument parser: ``prog`` (``obm <verb>``), the description from the module
    docstring's first paragraph, the registry row's examples as the epilog."""
    from obm_control.cli.args import ArgumentParser
    from obm_control.cli.registry import examples_text
    first = (doc or "").strip().split("\n\n")[0]
    description = first.split("``: ", 1)[-1] if first.startswith("``") else first
    return ArgumentParser(prog=prog, description=description, epilog=examples_text(prog),
                          formatter_class=argparse.RawDescriptionHelpFormatter, **kw)


# ---------------------------------------------------------------------------------- common flags
def add_json(p: argparse.ArgumentParser, help: str = "print one JSON object") -> None:
    p.add_argument("--json", action="store_true", help=help)


def add_plot(p: argparse.ArgumentParser, help: str = "write PNG figures to DIR") -> None:
    p.add_argument("--plot", metavar="DIR", help=help)


def add_workers(p: argparse.ArgumentParser, help: str = "worker processes (default: one per core)") -> None:
    p.add_argument("--workers", type=int, metavar="N", help=help)


def add_seed(p: argparse.ArgumentParser, default: int = 0, help: str | None = None) -> None:
    p.add_argument("--seed", type=int, default=default, metavar="S",
                   help=help or f"random seed, >= 0 (default {default})")


def add_domain_id(p: argparse.ArgumentParser, default_env: bool = False) -> None:
    """``--domain-id N``; with ``default_env`` the default is ROS_DOMAIN_ID (else 0) at parse time."""
    p.add_argument("--domain-id", type=int, metavar="N",
                   default=int(os.environ.get("ROS_DOMAIN_ID", "0")) if default_env else None,
                   help=f"ROS_DOMAIN_ID of the graph, 0..{DOMAIN_ID_MAX} (default: the environment's)")


def add_controller(p: argparse.ArgumentParser, default: str | None = None, help: str = CONTROLLER_HELP) -> None:
    p.add_argument("--controller", default=default, metavar="NAME", help=help)


def add_base_source(p: argparse.ArgumentParser) -> None:
    p.add_argument("--base-source", choices=("encoder", "estimator"),
                   help="base angle from the encoder or the gyro estimator")


def add_estimator_method(p: argparse.ArgumentParser) -> None:
    from obm_estimation import METHODS
    p.add_argument("--estimator-method", choices=METHODS,
                   help="base estimator method (keeps the scenario's estimator block if it names the same method)")


def add_rig_profile(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rig-profile", choices=("ideal", "lab"),
                   help="rig profile: ideal (today's rig) or lab (hardware effects of config/rigs/lab.yaml); "
                        "default: the scenario's rig block (ideal)")


def add_scenario_overrides(p: argparse.ArgumentParser, *, duration: bool = True, rig_profile: bool = False) -> None:
    """The scenario flags every run verb takes: controller, payload width, resolution, duration, base
    source, sampling period, torque-limit scale, estimator method (and, where the verb's plant
    supports it, ``--rig-profile``)."""
    add_controller(p)
    p.add_argument("--payload-width", type=float, metavar="MM", help="payload width [mm], 0..10")
    p.add_argument("--resolution", type=float, metavar="DEG", help="encoder resolution [deg] (the rig's: 0.18)")
    p.add_argument("--base-resolution", type=float, metavar="DEG",
                   help="the base encoder's own resolution [deg] (default: the joints'; 0: an exact reading)")
    p.add_argument("--base-filter", choices=("none", "resonator"),
                   help="the controller's filter of the base encoder reading (scenario key base_filter; "
                        "resonator: one tracked sinusoid with a consistency guard, docs/smc.md); default: the scenario's")
    if duration:
        p.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    add_base_source(p)
    p.add_argument("--sampling-period", type=float, metavar="S", help="control/measurement period Ts [s] (e.g. 0.001)")
    p.add_argument("--torque-limit-scale", type=float, metavar="X",
                   help="multiply the motor torque limits (study setting)")
    add_estimator_method(p)
    if rig_profile:
        add_rig_profile(p)


# ---------------------------------------------------------------------------------- checks
def check_workers(args) -> None:
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be >= 1")


def check_seed(args) -> None:
    if getattr(args, "seed", None) is not None and not 0 <= args.seed <= 2**32 - 1:
        raise UsageError(f"--seed {args.seed}: must be between 0 and {2**32 - 1}")


def check_domain_id(args) -> None:
    d = getattr(args, "domain_id", None)
    if d is not None and not 0 <= d <= DOMAIN_ID_MAX:
        raise UsageError(f"--domain-id {d}: must be between 0 and {DOMAIN_ID_MAX}")


def check_controller(name: str | None) -> None:
    """An unknown ``--controller`` named as typed, with the allowed laws."""
    if name is None:
        return
    from obm_control.laws import law_names
    names = law_names()
    if not any(name == n or (n.endswith("*") and name.startswith(n[:-1])) for n in names):
        raise UsageError(f"--controller {name}: unknown; allowed: {', '.join(names)}")


def check_common(args) -> None:
    """Range checks of every shared flag present on ``args``."""
    check_workers(args)
    check_seed(args)
    check_domain_id(args)


def scenario_overrides(args) -> dict:
    """The ``load_scenario`` keyword overrides of the scenario flags present on ``args``, each checked
    against the schema's bounds (the error names the flag)."""
    check_controller(getattr(args, "controller", None))
    checked = {}
    for flag, dest, (model, field), unit in _SCENARIO_FLAGS:
        v = getattr(args, dest, None)
        if v is not None:
            checked[dest] = check_bounds(flag, v, _bounds(model, field), unit)
    return {"controller": getattr(args, "controller", None), "payload_width_mm": checked.get("payload_width"),
            "resolution_deg": checked.get("resolution"), "duration": checked.get("duration"),
            "base_resolution_deg": checked.get("base_resolution"),
            **({"base_filter": args.base_filter} if getattr(args, "base_filter", None) is not None else {}),
            "base_source": getattr(args, "base_source", None), "Ts": checked.get("sampling_period"),
            "torque_limit_scale": checked.get("torque_limit_scale"),
            **({"rig_profile": args.rig_profile} if getattr(args, "rig_profile", None) is not None else {})}


def with_estimator_method(sc, method: str | None):
    """The scenario with ``estimator: {method}`` unless it already names that method."""
    if method is not None and method != sc.estimator.get("method", "proposed"):
        sc = sc.replace(estimator={"method": method})
    return sc


def load_scenario_from_args(args):
    """The scenario of ``args.scenario`` with every scenario flag of ``args`` applied."""
    from obm_plant.scenario import load_scenario
    sc = load_scenario(getattr(args, "scenario", None), **scenario_overrides(args))
    return with_estimator_method(sc, getattr(args, "estimator_method", None))


def parse_range(text: str, flag: str = "range") -> list[float]:
    """``'20:90:5'`` -> [20, 25, ..., 90] (inclusive; STEP 1 by default); a bad range is a
    :class:`UsageError` naming ``flag``."""
    try:
        lo, hi, *step = (float(x) for x in text.split(":"))
        if len(step) > 1:
            raise ValueError
    except ValueError:
        raise UsageError(f"{flag} {text}: must be LO:HI[:STEP]") from None
    step = step[0] if step else 1.0
    if not step > 0 or hi < lo:
        raise UsageError(f"{flag} {text}: need LO <= HI and STEP > 0")
    return [float(x) for x in np.arange(lo, hi + 0.5 * step, step)]


def parse_names(text: str | None, allowed, default, flag: str = "--only") -> list[str]:
    """Comma- or space-separated names, each one of ``allowed`` (``default`` when ``text`` is empty)."""
    if not text:
        return list(default)
    names = [n.strip() for n in text.replace(" ", ",").split(",") if n.strip()]
    bad = [n for n in names if n not in allowed]
    if bad:
        raise UsageError(f"{flag} {','.join(bad)}: unknown controller(s); allowed: {', '.join(allowed)}")
    return names


# ---------------------------------------------------------------------------------- output
def emit(result: dict, args, format_text) -> None:
    """A study's result: the JSON file ``--out`` (if given) and, on stdout, JSON (``--json``) or text."""
    from pathlib import Path

    from obm_msgs_py.jsonable import dumps
    if getattr(args, "out", None):
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(dumps(result))
    print(dumps(result) if args.json else format_text(result))
