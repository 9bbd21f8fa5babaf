"""Schema of a scenario file (OBM_SPEC §4–§6, §10), on :mod:`obm_msgs_py.validation`.

Every block is a :class:`~obm_msgs_py.validation.StrictModel`: unknown keys are rejected at every
level and each error is one line with the full key path and the allowed values.
``config/scenarios/default.yaml`` documents every key (a test checks the two agree).

Extending the schema
--------------------
A new scenario key is a new field on the model of its block below (``ScenarioFile`` for a top-level
key, ``EstimatorBlock`` for estimator tuning, ``ControllerBlock``, ``GyroBlock``, …, or a new
member of ``Oscillation`` for a new base-motion model), with its type, range and a default that
keeps today's behaviour; then document it in ``config/scenarios/default.yaml`` (commented out with
``#~`` if it is optional) and, if the rest of the code needs it, map it onto a
:class:`obm_plant.scenario.Scenario` field in ``obm_plant.scenario.parse_scenario``.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, field_validator, model_validator

from obm_msgs_py.validation import StrictModel

from .ship_roll import CASES

PROBLEMS = ("attitude_local", "attitude_global", "position_global")
BASE_SOURCES = ("encoder", "estimator")

Problem = Literal["attitude_local", "attitude_global", "position_global"]
BaseSource = Literal["encoder", "estimator"]
Seed = Annotated[int, Field(ge=0, le=2**32 - 1)]
Onset = Annotated[float, Field(ge=0.0, le=1e6)]
Pair = Annotated[list[float], Field(min_length=2, max_length=2)]      # YAML [a, b]


# ----------------------------------------------------------------------------- oscillation (§4)
class _OscillationCommon(StrictModel):
    model: str                         # the discriminator; each member narrows it to its Literal
    seed: Seed = 0                     # phases of the Bretschneider components (bretschneider, ship_roll)
    onset: Onset | None = None         # s; default per problem (DEFAULT_ONSET)


class OscNone(_OscillationCommon):
    model: Literal["none"]


class OscSingle(_OscillationCommon):
    model: Literal["single"]


class OscDouble(_OscillationCommon):
    model: Literal["double"]


class OscBretschneider(_OscillationCommon):
    model: Literal["bretschneider"]


class OscShipRoll(_OscillationCommon):
    """Chapter-7 ship roll ([7.28]–[7.29]); the options of :func:`obm_plant.ship_roll.make_ship_roll`."""

    model: Literal["ship_roll"]
    case: Literal[CASES] = "A1"                                            # type: ignore[valid-type]
    freq_profile: Annotated[list[Pair], Field(min_length=1)] | None = None   # [[t s, multiplier > 0], ...]
    grid_dt: Annotated[float, Field(gt=0.0, le=0.1)] = 0.005

    @field_validator("freq_profile")
    @classmethod
    def _increasing(cls, v):
        if v is not None and any(b[0] <= a[0] for a, b in zip(v, v[1:])):
            raise ValueError("the times of the [t, multiplier] pairs must be strictly increasing")
        if v is not None and any(m <= 0.0 for _, m in v):
            raise ValueError("the multipliers of the [t, multiplier] pairs must be > 0")
        return v


Oscillation = Annotated[Union[OscNone, OscSingle, OscDouble, OscBretschneider, OscShipRoll],
                        Field(discriminator="model")]


# ----------------------------------------------------------------------------- sensors (§5)
class GyroBlock(StrictModel):
    sigma_deg_s: Annotated[float, Field(ge=0.0, le=1e6)] = 8.0          # white-noise σ [deg/s]
    bias_deg_s: Annotated[float, Field(ge=-1e6, le=1e6)] = 0.0          # constant bias [deg/s]
    drift_deg_s_sqrt_s: Annotated[float, Field(ge=0.0, le=1e6)] = 0.0   # random-walk drift
    seed: Seed = 1


class SensorsBlock(StrictModel):
    encoder_resolution_deg: Annotated[float, Field(ge=0.0, le=90.0)] = 0.18
    gyro: GyroBlock = GyroBlock()


# ----------------------------------------------------------------------------- controller (§8, §9)
Gain = Pair                                           # per joint [joint 1, joint 2]


class PIDGains(StrictModel):
    FP: Gain | None = None
    FD: Gain | None = None
    FI: Gain | None = None


class ControllerBlock(StrictModel):
    """The law's name and its options; each law still rejects the options it does not use."""

    name: Annotated[str, Field(min_length=1)]
    gains: PIDGains | None = None                        # PID [5.1]
    design: str | None = None                            # H∞: another design file
    boundary_layer: Annotated[float, Field(ge=0.0, le=1e6)] = 0.0   # SMC boundary-layer width (0 = sign)
    parameters: Annotated[str, Field(min_length=1)] | None = None  # SMC: parameter-set name or file


# ----------------------------------------------------------------------------- estimator (§10)
class EstimatorBlock(StrictModel):
    """The ``estimator:`` block (Table 7.3); one place for every estimator key (see
    :mod:`obm_estimation.config` for meaning). ``method`` names an estimator of obm_estimation;
    unknown names are rejected by ``make_estimator``."""

    method: Annotated[str, Field(min_length=1)] = "proposed"
    t_fft: Annotated[float, Field(gt=0.0, le=1e5)] = 11.2
    dt_fft: Annotated[float, Field(gt=0.0, le=1e5)] = 22.4
    n_modes: Annotated[int, Field(ge=1, le=1000)] = 5
    n_hinf: Annotated[int, Field(ge=1, le=61)] = 10
    detect_pfa: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.05
    comp_fade_s: Annotated[float, Field(ge=0.0, le=1e5)] = 0.0
    # method: resonant (obm_estimation.resonant.ResonantConfig checks the ranges and the combination)
    omega_lo: Annotated[float, Field(gt=0.0, le=1e4)] = 1.0
    omega_hi: Annotated[float, Field(gt=0.0, le=1e4)] = 15.0
    n_res: Annotated[int, Field(ge=2, le=64)] = 16
    zeta: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    t_psd: Annotated[float, Field(gt=0.0, le=1e5)] | Annotated[list[Annotated[float, Field(gt=0.0, le=1e5)]], Field(min_length=1, max_length=4)] = [6.4, 12.8]
    t_avg: Annotated[float, Field(gt=0.0, le=1e5)] | Annotated[list[Annotated[float, Field(gt=0.0, le=1e5)]], Field(min_length=1, max_length=4)] = [1.0, 4.0]
    t_update: Annotated[float, Field(gt=0.0, le=1e5)] = 1.0
    t_lik: Annotated[float, Field(gt=0.0, le=1e5)] = 5.0
    bias_bw_ratio: Annotated[float, Field(gt=0.0, le=1e3)] = 0.05
    t_first: Annotated[float, Field(gt=0.0, le=1e5)] = 3.0


# ----------------------------------------------------------------------------- perturbation (ensembles)
SmallAngle = Annotated[float, Field(ge=-0.1, le=0.1)]                 # rad


class PerturbationBlock(StrictModel):
    """Physical perturbations of one run (``obm_control.ensemble`` draws them per ensemble member):
    the encoders' zero offsets (added to the angle before quantisation, §5) and the initial state."""

    encoder_offset_rad: Annotated[list[SmallAngle], Field(min_length=2, max_length=2)] = [0.0, 0.0]   # q1, q2
    base_encoder_offset_rad: SmallAngle = 0.0
    q0_rad: Annotated[list[SmallAngle], Field(min_length=2, max_length=2)] = [0.0, 0.0]               # q1(0), q2(0)


class IntegratorBlock(StrictModel):
    substeps: Annotated[int, Field(ge=1, le=10000)] = 2                # RK4 steps per Ts


# ----------------------------------------------------------------------------- the file
class ScenarioFile(StrictModel):
    """A scenario file. Add top-level keys here (see the module docstring)."""

    name: str | None = None
    description: str = ""
    problem: Problem
    duration: Annotated[float, Field(gt=0.0, le=1e6)] = 20.0
    Ts: Annotated[float, Field(ge=0.001, le=1.0)] = 0.01
    payload_width_mm: Annotated[float, Field(ge=0.0, le=10.0)] = 5.0
    oscillation: Oscillation = OscDouble(model="double")
    sensors: SensorsBlock = SensorsBlock()
    controller: ControllerBlock = ControllerBlock(name="PID")
    base_source: BaseSource = "encoder"
    estimator: EstimatorBlock = EstimatorBlock()
    integrator: IntegratorBlock = IntegratorBlock()
    perturbation: PerturbationBlock = PerturbationBlock()
    torque_limit_scale: Annotated[float, Field(gt=0.0, le=1e3)] = 1.0
    rmse_window: Pair | None = None            # [t0, t1] s of the steady-state RMSE, 0 ≤ t0 < t1

    @model_validator(mode="before")
    @classmethod
    def _controller_shorthand(cls, data):
        if isinstance(data, dict) and isinstance(data.get("controller"), str):   # controller: K22
            data = {**data, "controller": {"name": data["controller"]}}
        return data

    @field_validator("rmse_window")
    @classmethod
    def _window(cls, v):
        if v is not None and not 0.0 <= v[0] < v[1]:
            raise ValueError(f"must be [t0, t1] with 0 ≤ t0 < t1 s, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _periods(self):
        if self.Ts > self.duration:
            raise ValueError(f"'Ts' = {self.Ts:g} s must not exceed 'duration' = {self.duration:g} s")
        return self
