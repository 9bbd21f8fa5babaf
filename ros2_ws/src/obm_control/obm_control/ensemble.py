"""Ensembles: N physically indistinguishable copies of a scenario, and the spread of their metrics.

The quantised closed loop is sensitive to perturbations far below anything the rig can resolve
(``docs/findings.md``, "The quantised loop is chaotic"): K22's RMSE on attitude_global_double moves
by ±10 % between a payload of 5 mm and 4.999999 mm. A single run is one draw; an ensemble reports
the distribution. Member i (i = 0 … N−1) of an ensemble perturbs the scenario by

* the encoders' zero offsets (q1, q2 and the base encoder): uniform in ±``encoder_offset_quanta``
  quanta of the encoder resolution, added to the angle before quantisation (§5; a real encoder's
  zero is known to within one quantum, the default draws far inside it);
* the initial joint angles q1(0), q2(0): uniform in ±``q0_rad`` rad;
* the gyro's noise seed (matters with ``base_source: estimator``),

drawn from ``numpy.random.default_rng([seed, i])``, so member i is the same on every machine. With
the lab rig profile the encoder edge-noise seed is drawn from the gyro seed
(:func:`obm_plant.lab.noise_seed`), so it differs between members too. The unperturbed run (the
scenario as given) is reported beside the ensemble as ``rmse``.

A *trial* with seed S (:func:`trial_scenario`, ``obm simulate --seed S``) is one draw of the same
family: member 0 of the ensemble with seed S, so ``--seed S`` alone runs the first member of
``--ensemble N --seed S``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from obm_msgs_py.errors import UserError

DEFAULT_N = 16
#: keys of :func:`summarise` (and of ensemble rows in campaign stores)
SUMMARY_KEYS = ("ensemble_n", "rmse_median", "rmse_p05", "rmse_p95", "rmse_min", "rmse_max")


class EnsembleError(UserError, ValueError):
    """An ensemble that cannot be formed (the message names the option)."""


@dataclass(frozen=True)
class EnsembleSpec:
    """How the members of an ensemble are drawn.

    Attributes
    ----------
    n : int
        Number of perturbed members (the unperturbed run is extra).
    seed : int
        Seed of the draws; member i uses ``default_rng([seed, i])``.
    encoder_offset_quanta : float
        Half-width of the encoder zero offsets, in quanta of the scenario's encoder resolution
        (with ideal encoders, resolution 0, in units of 1e-6 rad).
    q0_rad : float
        Half-width of the initial joint-angle perturbation [rad].
    """

    n: int = DEFAULT_N
    seed: int = 0
    encoder_offset_quanta: float = 1e-3
    q0_rad: float = 1e-9

    def __post_init__(self):
        if not (isinstance(self.n, int) and 1 <= self.n <= 100000):
            raise EnsembleError(f"ensemble size {self.n!r} must be an integer 1..100000")
        if not (0.0 <= self.encoder_offset_quanta <= 0.5):
            raise EnsembleError(f"encoder offset {self.encoder_offset_quanta!r} quanta must be in [0, 0.5]")
        check_seed(self.seed)
        if not (0.0 <= self.q0_rad <= 0.01):
            raise EnsembleError(f"initial-state perturbation {self.q0_rad!r} rad must be in [0, 0.01]")

    def as_dict(self) -> dict:
        return {"n": self.n, "seed": self.seed, "encoder_offset_quanta": self.encoder_offset_quanta,
                "q0_rad": self.q0_rad}


def member_perturbation(spec: EnsembleSpec, i: int, encoder_res: float,
                        base_encoder_res: float | None = None) -> tuple[dict, int]:
    """(perturbation block, gyro seed) of member ``i`` for joint encoders of resolution ``encoder_res`` [rad]
    and a base encoder of ``base_encoder_res`` (default: the same); each offset is in its encoder's quanta."""
    rng = np.random.default_rng([spec.seed, i])
    u = rng.uniform(-1.0, 1.0, 5)
    rb = encoder_res if base_encoder_res is None else base_encoder_res
    a = spec.encoder_offset_quanta * (encoder_res if encoder_res > 0.0 else 1e-6)
    ab = spec.encoder_offset_quanta * (rb if rb > 0.0 else 1e-6)
    block = {"encoder_offset_rad": [float(a * u[1]), float(a * u[2])], "base_encoder_offset_rad": float(ab * u[0]),
             "q0_rad": [float(spec.q0_rad * u[3]), float(spec.q0_rad * u[4])]}
    return block, int(rng.integers(0, 2**32 - 1))


def check_seed(seed) -> int:
    """``seed`` as an int in 0 … 2**32 − 1 (numpy's seed range), else :class:`EnsembleError`."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= 2**32 - 1:
        raise EnsembleError(f"seed {seed!r} must be an integer between 0 and {2**32 - 1}")
    return int(seed)


def trial_scenario(scenario, seed: int, spec: EnsembleSpec | None = None):
    """One perturbed trial of ``scenario`` drawn with ``seed``: member 0 of the ensemble with that seed
    (encoder zero offsets, initial angles, gyro seed and, in the lab profile, the edge-noise seed
    derived from it). ``spec`` sets the perturbation sizes (default :class:`EnsembleSpec`'s); its
    ``n`` and ``seed`` are ignored."""
    spec = spec or EnsembleSpec()
    one = EnsembleSpec(n=1, seed=check_seed(seed), encoder_offset_quanta=spec.encoder_offset_quanta,
                       q0_rad=spec.q0_rad)
    return member_scenarios(scenario, one)[0]


def member_scenarios(scenario, spec: EnsembleSpec) -> list:
    """The N perturbed copies of ``scenario`` (its own perturbation block is replaced)."""
    out = []
    for i in range(spec.n):
        block, gseed = member_perturbation(spec, i, scenario.encoder_res, scenario.base_encoder_res)
        out.append(scenario.replace(perturbation=block, gyro={**scenario.gyro, "seed": gseed},
                                    name=scenario.name))
    return out


def summarise(values) -> dict:
    """``ensemble_n``, ``rmse_median``, ``rmse_p05``, ``rmse_p95``, ``rmse_min``, ``rmse_max`` of the
    members' RMSEs (non-finite values — a member that stopped — make every statistic None)."""
    v = np.asarray([np.nan if x is None else x for x in values], dtype=float)
    if v.size == 0 or not np.all(np.isfinite(v)):
        return {"ensemble_n": int(v.size), **{k: None for k in SUMMARY_KEYS[1:]}}
    p05, p50, p95 = np.percentile(v, [5, 50, 95])
    return {"ensemble_n": int(v.size), "rmse_median": float(p50), "rmse_p05": float(p05), "rmse_p95": float(p95),
            "rmse_min": float(v.min()), "rmse_max": float(v.max())}


def separated(a: dict, b: dict) -> int:
    """−1 if a's [p05, p95] lies below b's, +1 above, 0 when the intervals overlap ("indistinguishable")."""
    if a["rmse_p95"] < b["rmse_p05"]:
        return -1
    if a["rmse_p05"] > b["rmse_p95"]:
        return 1
    return 0


def run(*, scenario, spec: EnsembleSpec | None = None, nominal=None, law=None, simulate=None) -> dict:
    """Run the unperturbed scenario and its ensemble; the unperturbed metrics plus :func:`summarise`.

    Parameters
    ----------
    scenario : Scenario
        The scenario as given (its run is ``rmse``).
    spec : EnsembleSpec, optional
        The members (default :class:`EnsembleSpec`).
    simulate : callable, optional
        ``simulate(scenario=, nominal=, law=) -> SimResult``; default :func:`obm_control.runner.simulate`
        (the compiled engine where it covers the law, else the per-sample loop).

    Returns
    -------
    dict
        The unperturbed run's metrics, the summary keys, ``ensemble`` (the spec),
        ``ensemble_rmse`` (every member's RMSE, in member order) and, when the scenario has an RMSE
        window, ``ensemble_window`` (:func:`window_summary` of the unperturbed run and the members).
    """
    spec = spec or EnsembleSpec()
    if simulate is None:
        from .runner import simulate
    base = simulate(scenario=scenario, nominal=nominal, law=law)
    runs = [simulate(scenario=m, nominal=nominal, law=law).metrics for m in member_scenarios(scenario, spec)]
    rmses = [_rmse(m) for m in runs]
    out = dict(base.metrics, **summarise(rmses), ensemble=spec.as_dict(), ensemble_rmse=rmses)
    w = window_summary([base.metrics] + runs)
    if w is not None:
        out["ensemble_window"] = w
    return out


def window_summary(metrics: list):
    """The window RMSE (``rmse_window``: ē over the scenario's window, e.g. 40–160 s at sea) of several
    runs: ``runs``, ``median``, ``min``, ``max``, every run's ``rmse`` and, where the runs report it,
    ``base_rmse_deg_median`` (the base angle the controller used); None when a run has no window value."""
    ws = [m.get("rmse_window") or {} for m in metrics]
    v = [w.get("rmse") for w in ws]
    if not v or any(x is None or not math.isfinite(x) for x in v):
        return None
    out = {"runs": len(v), "median": float(np.median(v)), "min": float(min(v)), "max": float(max(v)),
           "rmse": [float(x) for x in v]}
    b = [w.get("base_rmse_deg") for w in ws]
    if all(x is not None for x in b):
        out["base_rmse_deg_median"] = float(np.median(b))
    return out


def _rmse(metrics: dict):
    """The run's ``rmse`` (ē of the last 4 s, §6), None when not finite."""
    v = metrics["rmse"]
    return None if v is None or not math.isfinite(v) else float(v)


def format_interval(s: dict, digits: int = 4) -> str:
    """'median [p05–p95]' of a summary, ``digits`` significant digits."""
    if s.get("rmse_median") is None:
        return "—"
    f = f"{{:.{digits}g}}"
    return f"{f.format(s['rmse_median'])} [{f.format(s['rmse_p05'])}–{f.format(s['rmse_p95'])}]"
