"""The rig of a scenario: true parameters, plant, rate gyro and torque limits (shared by the headless
runner and plant_node, so both integrate the same plant)."""
from __future__ import annotations

import math

from .actuators import torque_limits
from .base_motion import make_base_motion
from .params import RigParams, load_rig_params, with_payload
from .plant import Plant
from .sensors import RateGyro


def build_rig(scenario, nominal: RigParams | None = None, base_motion=None):
    """True parameters, plant, gyro and torque limits of a scenario (shared by runner and plant_node).

    Returns ``(true_params, plant, gyro, tau_max)``; the plant carries the scenario's payload, base
    motion, encoder resolution and zero offsets, initial state, integrator substeps and torque limits
    (motor limits × scale). A scenario of rig profile ``lab`` gets a :class:`obm_plant.lab.LabPlant`
    (the hardware effects of its rig file); ``ideal`` (the default) today's :class:`Plant`. ``base_motion``: this scenario's base motion when already built (runs
    that share the oscillation block, onset and duration share it; a ship roll takes ~0.2 s to build).
    """
    nominal = nominal or load_rig_params()
    true_params = with_payload(nominal, scenario.payload_width_mm)
    base = make_scenario_base_motion(scenario) if base_motion is None else base_motion
    if getattr(scenario, "rig_profile", "ideal") == "lab":
        from .lab import LabPlant, noise_seed, resolve_lab
        cfg = resolve_lab(scenario.rig)
        plant = LabPlant(true_params, base, cfg, noise_seed=noise_seed(scenario, cfg), substeps=scenario.substeps,
                         encoder_res=scenario.encoder_res, q0=scenario.q0, encoder_offset=scenario.encoder_offsets,
                         base_encoder_res=scenario.base_encoder_res)
    else:
        plant = Plant(true_params, base, substeps=scenario.substeps, encoder_res=scenario.encoder_res,
                      q0=scenario.q0, encoder_offset=scenario.encoder_offsets,
                      base_encoder_res=scenario.base_encoder_res)
    g = scenario.gyro
    gyro = RateGyro(scenario.gyro_sigma, seed=int(g.get("seed", 1)), bias=math.radians(g.get("bias_deg_s", 0.0)),
                    drift=math.radians(g.get("drift_deg_s_sqrt_s", 0.0)))
    tau_max = torque_limits(nominal, scenario.torque_limit_scale)
    plant.tau_max = tau_max
    return true_params, plant, gyro, tau_max


def make_scenario_base_motion(scenario):
    """The base motion of a scenario's ``oscillation`` block, onset and duration."""
    osc = dict(scenario.oscillation)
    model = osc.pop("model")
    osc.pop("onset", None)
    if model == "ship_roll":      # the ship roll is precomputed over the run (plus a margin for realtime)
        osc.setdefault("duration", max(scenario.duration - scenario.onset, 0.0) + 1.0)
    return make_base_motion(model, onset=scenario.onset, **osc)
