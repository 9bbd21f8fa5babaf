"""Headless closed-loop runner: plant + sensors + (estimator) + ControllerStep, sample by sample.

``simulate`` is the one entry point of a headless run. Its per-sample loop (:func:`run_samples`) is
the reference implementation; the ROS graph in lockstep reproduces it. Order within sample k
(t_k = k·Ts): sensors read the plant (encoders, gyro), the estimator takes the gyro sample (if
``base_source: estimator``), the controller computes τ_k, the plant integrates to t_{k+1} holding
τ_k. The log has n_steps + 1 samples (t = 0 … duration inclusive).

Engines (``simulate(engine=...)``): ``"python"`` runs every sample through :func:`run_samples`;
``"compiled"`` runs sample 0 that way and the rest in one Numba kernel (:mod:`obm_control.fast`), with
the same log and metrics bit for bit; ``"auto"`` (the default) takes the compiled engine whenever it
covers the law and falls back to the per-sample loop otherwise.
"""
from __future__ import annotations

import time

from obm_plant.params import RigParams, load_rig_params

from .loop import (ENGINES, LOG_FIELDS, EngineError, SimResult, SimulationError, log_from_record,  # noqa: F401
                   new_log, new_record, prepare_run, run_result, run_samples)


def simulate(*, scenario, nominal: RigParams | None = None, law=None, engine: str = "auto") -> SimResult:
    """Run a scenario headless.

    Parameters
    ----------
    scenario : Scenario
        Validated scenario (``obm_plant.scenario.load_scenario``).
    nominal : RigParams, optional
        Nominal parameters (default ``config/rig.yaml``); the plant gets the scenario's payload.
    law : object, optional
        Control-law instance overriding ``scenario.controller``.
    engine : {"auto", "compiled", "python"}
        ``"python"``: every sample through :func:`run_samples`. ``"compiled"``: the compiled engine
        (:func:`obm_control.fast.simulate_fast`); :class:`EngineError` for a law it does not cover.
        ``"auto"``: compiled where covered, else per-sample. Both engines give the same log and
        metrics (wall times aside); a run the kernel stops (a non-finite state or torque) is rerun
        per sample, which raises :class:`SimulationError` with the sample's message.
        ``SimResult.engine`` says which engine produced the result. With the compiled engine ``law``
        is advanced by the first sample only. Both rig profiles (``ideal``, ``lab``) are covered by
        both engines.
    """
    if engine not in ENGINES:
        raise EngineError(f"engine {engine!r} is unknown; allowed: {', '.join(ENGINES)}")
    nominal = nominal or load_rig_params()
    if engine != "python":
        from .fast import simulate_fast
        res = simulate_fast(scenario=scenario, nominal=nominal, law=law, require=engine == "compiled")
        if res is not None:
            return res
    run = prepare_run(scenario, nominal, law)
    rec = new_record(scenario.n_steps)
    run.plant.warmup()
    wall0 = time.perf_counter()
    run_samples(run, rec, 0, scenario.n_steps + 1)
    log = log_from_record(rec)
    return run_result(run, log, time.perf_counter() - wall0, "python")


def ensemble_rmse_fast(*, scenario, members, nominal: RigParams | None = None, law=None):
    """ē of each perturbed copy in ``members`` (scenarios that differ from ``scenario`` only in their
    ``perturbation`` block and gyro seed, :func:`obm_control.ensemble.member_scenarios`), or None when
    the compiled engine does not cover the law.

    One law for all members (``law``, else the scenario's), one base motion (shared stages); each member
    is one :func:`simulate` (a member the kernel stops is rerun per sample, one that
    stops there is None).
    """
    from .fast import compiled_law
    from .laws import make_law
    nominal = nominal or load_rig_params()
    law = law if law is not None else make_law(scenario.controller["name"], scenario, nominal)
    if compiled_law(law) is None:
        return None
    out = []
    for m in members:
        try:
            out.append(simulate(scenario=m, nominal=nominal, law=law).metrics["rmse"])
        except SimulationError:
            out.append(None)
    return out


def simulate_any(*, scenario, nominal: RigParams | None = None, law=None):
    """(SimResult, path) of :func:`simulate`: path 'batch' when the compiled engine ran
    it, 'per-sample' otherwise (the campaign rows' ``driver``)."""
    res = simulate(scenario=scenario, nominal=nominal, law=law)
    return res, "batch" if res.engine == "compiled" else "per-sample"


def warm_up_compiled(scenario, nominal: RigParams | None = None) -> None:
    """Load :func:`k_run` (and the kernels it calls) with a three-sample run of ``scenario``'s law."""
    sc = scenario.replace(duration=3 * scenario.Ts, base_source="encoder")
    simulate(scenario=sc, nominal=nominal)
