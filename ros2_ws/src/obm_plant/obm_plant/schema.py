"""Schema of a scenario file (OBM_SPEC §4–§10), on :mod:`obm_msgs_py.validation`: the structure
of EVERY block, including the controller block (the law names and each law's options) and the
estimator block's checks against the sampling period.

Every block is a :class:`~obm_msgs_py.validation.StrictModel`: unknown keys are rejected at every
level and each error is one line with the full key path and the allowed values.
``config/scenarios/default.yaml`` documents every key (a test checks the two agree). The one loader
of scenario files is :func:`obm_plant.scenario.load_scenario`; ``obm_control.laws`` builds a law
from the validated options of its block (a test checks that :data:`LAW_NAMES` are the names the law
registry knows, and that the estimator keys and defaults are obm_estimation's).

Extending the schema
--------------------
A new scenario key is a new field on the model of its block below (``ScenarioFile`` for a top-level
key, ``EstimatorBlock`` for estimator tuning (and its method's entry in ``ESTIMATOR_KEYS``),
``PIDController`` / ``HinfController`` / ``SMCController`` for a law's option, ``GyroBlock``, …, or a
new member of ``Oscillation`` for a new base-motion model), with its type, range and a default that
keeps today's behaviour; then document it in ``config/scenarios/default.yaml`` (commented out with
``#~`` if it is optional) and, if the rest of the code needs it, map it onto a
:class:`obm_plant.scenario.Scenario` field in ``obm_plant.scenario``. A new law is a name in one
of the ``*_NAMES`` tuples (or a new member of ``ControllerBlock``) and its factory in
``obm_control.laws``.
"""
from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator
from pydantic_core import InitErrorDetails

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
    #: the base encoder's quantum [deg] where it differs from the joints' (None: encoder_resolution_deg)
    base_encoder_resolution_deg: float | None = Field(None, ge=0.0, le=90.0)
    gyro: GyroBlock = GyroBlock()


# ----------------------------------------------------------------------------- controller (§8, §9)
#: the law names a scenario may give (the registry of obm_control.laws registers exactly these)
PID_NAMES = ("PID",)
MU_NAMES = tuple(f"K{c}b{j}{r}" for r in ("", "red") for c in "12" for j in "123")   # μ-synthesis (§7.5)
HINF_NAMES = ("K11", "K12", "K13", "K21", "K22", "K23") + MU_NAMES     # design files in config/controllers/
SMC_NAMES = ("SMC-RSSI", "SMC-RSSI-robust", "SMC-RSSI-example", "SMC-I",   # sliding mode (§9)
             "SMC-RSSI-implicit", "SMC-RSSI-implicit-robust", "SMC-RSSI-implicit-example")  # discrete-time (docs/smc.md)
LAW_NAMES = PID_NAMES + HINF_NAMES + SMC_NAMES
SMC_PARAMETER_SETS = ("nominal", "robust", "example")                    # config/controllers/SMC-RSSI-<set>.yaml

Gain = Pair                                           # per joint [joint 1, joint 2]


class PIDGains(StrictModel):
    FP: Gain | None = None
    FD: Gain | None = None
    FI: Gain | None = None


class PIDController(StrictModel):
    """PID [5.1]: the gains (absent ones keep the defaults of :mod:`obm_control.laws.pid`)."""

    name: Literal[PID_NAMES]                                               # type: ignore[valid-type]
    gains: PIDGains | None = None


class HinfController(StrictModel):
    """An H∞ or μ-synthesis law; ``design`` names another design file (absolute, or under config/)."""

    name: Literal[HINF_NAMES]                                              # type: ignore[valid-type]
    design: str | None = None


class SMCController(StrictModel):
    """A sliding-mode law; ``parameters`` overrides the parameter set its name implies."""

    name: Literal[SMC_NAMES]                                               # type: ignore[valid-type]
    boundary_layer: Annotated[float, Field(ge=0.0, le=1e6)] = 0.0   # boundary-layer width φ (0 = sign)
    parameters: Annotated[str, Field(min_length=1)] | None = None  # a set name or an obm-smc-parameters file

    @field_validator("parameters")
    @classmethod
    def _set_or_file(cls, v):
        if v is not None and v not in SMC_PARAMETER_SETS and not v.endswith((".yaml", ".yml")):
            raise ValueError(f"{v!r} is unknown; allowed: {', '.join(SMC_PARAMETER_SETS)} or the path of an "
                             "obm-smc-parameters YAML file (.yaml, .yml)")
        return v


#: the controller block: ``name`` selects the law, and with it the options the block may hold
ControllerBlock = Annotated[Union[PIDController, HinfController, SMCController], Field(discriminator="name")]


# ----------------------------------------------------------------------------- estimator (§10)
ESTIMATOR_METHODS = ("proposed", "resonant", "gravity_aided")
#: the keys of each method besides ``method`` (obm_estimation.config.EstimatorConfig, .resonant.ResonantConfig)
ESTIMATOR_KEYS = {
    "proposed": ("t_fft", "dt_fft", "n_modes", "n_hinf", "detect_pfa", "comp_fade_s"),
    "resonant": ("omega_lo", "omega_hi", "n_res", "zeta", "t_psd", "t_avg", "t_update", "t_lik", "bias_bw_ratio",
                 "t_first"),
    "gravity_aided": ("sigma_tau1", "sigma_tau2", "base_model", "omega_c", "zeta_c", "omega_track_s", "sigma_ddqb",
                      "sigma_jerk", "omega_0", "zeta_0", "omega_f", "zeta_f", "sigma_f", "sigma_f_track_s", "cubic", "bank_sigma_jerk", "payload", "sigma_m2", "sigma_m2_rate", "m2_bias", "gyro_sigma", "noise_inflation",
                      "sigma_qb0", "friction", "sigma_friction0", "sigma_friction_rate", "friction_v",
                      "guard_nis", "guard_window_s", "guard_recover_s", "output_tau_s"),
}
Window = Annotated[float, Field(gt=0.0, le=1e5)]


def _not_used(key: str, method: str, value) -> ValidationError:
    """The error of a key the chosen method has no use for, at its own key path."""
    allowed = ", ".join(("method",) + ESTIMATOR_KEYS[method])
    return ValidationError.from_exception_data("EstimatorBlock", [InitErrorDetails(
        type="value_error", loc=(key,), input=value,
        ctx={"error": f"not used by method {method}; allowed with it: {allowed}"})])


class EstimatorBlock(StrictModel):
    """The ``estimator:`` block (Table 7.3); one place for every estimator key (see
    :mod:`obm_estimation.config` for meaning). ``method`` names the estimator of obm_estimation;
    each method accepts its own keys (:data:`ESTIMATOR_KEYS`)."""

    method: Literal[ESTIMATOR_METHODS] = "proposed"                        # type: ignore[valid-type]
    t_fft: Annotated[float, Field(gt=0.0, le=1e5)] = 11.2
    dt_fft: Annotated[float, Field(gt=0.0, le=1e5)] = 22.4
    n_modes: Annotated[int, Field(ge=1, le=1000)] = 5
    n_hinf: Annotated[int, Field(ge=1, le=61)] = 10
    detect_pfa: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.05
    comp_fade_s: Annotated[float, Field(ge=0.0, le=1e5)] = 0.0
    # method: resonant (obm_estimation.resonant.ResonantConfig)
    omega_lo: Annotated[float, Field(gt=0.0, le=1e4)] = 1.0
    omega_hi: Annotated[float, Field(gt=0.0, le=1e4)] = 15.0
    n_res: Annotated[int, Field(ge=2, le=64)] = 16
    zeta: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    t_psd: Window | Annotated[list[Window], Field(min_length=1, max_length=4)] = [6.4, 12.8]
    t_avg: Window | Annotated[list[Window], Field(min_length=1, max_length=4)] = [1.0, 4.0]
    t_update: Annotated[float, Field(gt=0.0, le=1e5)] = 1.0
    t_lik: Annotated[float, Field(gt=0.0, le=1e5)] = 5.0
    bias_bw_ratio: Annotated[float, Field(gt=0.0, le=1e3)] = 0.05
    t_first: Annotated[float, Field(gt=0.0, le=1e5)] = 3.0
    # method: gravity_aided (obm_estimation.gravity_aided.GravityAidedConfig)
    sigma_tau1: Annotated[float, Field(gt=0.0, le=10.0)] = 2e-6
    sigma_tau2: Annotated[float, Field(gt=0.0, le=10.0)] = 2e-7
    base_model: Literal["band", "jerk", "roll"] = "band"
    omega_c: Annotated[float, Field(gt=0.0, le=1e4)] = 3.0
    zeta_c: Annotated[float, Field(gt=0.0, le=10.0)] = 0.15
    omega_track_s: Annotated[float, Field(ge=0.0, le=1e5)] = 5.0
    sigma_ddqb: Annotated[float, Field(gt=0.0, le=1e4)] = 0.7
    sigma_jerk: Annotated[float, Field(gt=0.0, le=1e6)] = 1.0
    omega_0: Annotated[float, Field(gt=0.0, le=1e4)] = 2.236
    zeta_0: Annotated[float, Field(gt=0.0, le=10.0)] = 0.11
    omega_f: Annotated[float, Field(gt=0.0, le=1e4)] | Annotated[list[Annotated[float, Field(gt=0.0, le=1e4)]], Field(min_length=1, max_length=8)] = 3.0
    zeta_f: Annotated[float, Field(gt=0.0, le=10.0)] = 0.7
    sigma_f: Annotated[float, Field(gt=0.0, le=1e4)] = 1.0
    sigma_f_track_s: Annotated[float, Field(ge=0.0, le=1e5)] = 0.0
    cubic: Annotated[float, Field(ge=-1e6, le=1e6)] = 0.0
    bank_sigma_jerk: Annotated[float, Field(ge=0.0, le=1e6)] = 100.0
    payload: Literal["estimate", "consider", "fixed"] = "estimate"
    sigma_m2: Annotated[float, Field(gt=0.0, le=10.0)] = 6e-3
    sigma_m2_rate: Annotated[float, Field(gt=0.0, le=10.0)] = 1e-6
    m2_bias: Annotated[float, Field(ge=-1.0, le=1.0)] = 0.0
    gyro_sigma: Annotated[float, Field(ge=0.0, le=1e3)] = 0.0
    noise_inflation: Annotated[float, Field(gt=0.0, le=100.0)] = 2.0
    sigma_qb0: Annotated[float, Field(gt=0.0, le=10.0)] = 0.2
    friction: Literal["none", "coulomb"] = "none"
    sigma_friction0: Annotated[float, Field(gt=0.0, le=10.0)] = 2e-3
    sigma_friction_rate: Annotated[float, Field(gt=0.0, le=10.0)] = 1e-5
    friction_v: Annotated[float, Field(gt=0.0, le=100.0)] = 0.01
    guard_nis: Annotated[float, Field(ge=0.0, le=1e6)] = 10.0
    guard_window_s: Annotated[float, Field(gt=0.0, le=1e5)] = 0.2
    guard_recover_s: Annotated[float, Field(gt=0.0, le=1e5)] = 1.0
    output_tau_s: Annotated[float, Field(ge=0.0, le=1e5)] = 0.0

    @model_validator(mode="after")
    def _method_keys(self):
        used = ("method",) + ESTIMATOR_KEYS[self.method]
        for key in (k for k in type(self).model_fields if k in self.model_fields_set and k not in used):
            raise _not_used(key, self.method, getattr(self, key))
        if self.method == "resonant" and not self.omega_hi > self.omega_lo:
            raise ValueError(f"estimator.omega_hi = {self.omega_hi:g} rad/s must be > "
                             f"omega_lo = {self.omega_lo:g} rad/s")
        return self

    def check_sampling(self, Ts: float) -> None:
        """The block against the gyro period Ts [s]: the FFT window must hold 2n + 1 samples
        (proposed, §10), the resonator band must start below 0.45 π/Ts (resonant). ValueError otherwise."""
        if self.method == "proposed":
            Nw, need = int(round(self.t_fft / Ts)), 2 * self.n_modes + 1
            if Nw < need:
                raise ValueError(f"estimator.t_fft = {self.t_fft:g} s gives {Nw} samples at Ts = {Ts:g} s; "
                                 f"{need} are needed for n_modes = {self.n_modes}")
        elif self.method == "resonant":
            hi = min(self.omega_hi, 0.45 * math.pi / Ts)
            if not hi > self.omega_lo:
                raise ValueError(f"estimator.omega_lo = {self.omega_lo:g} rad/s is above 0.45 π/Ts = {hi:.3g} rad/s")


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



# ----------------------------------------------------------------------------- rig profile (issue 20)
RIG_PROFILES = ("ideal", "lab")
PosPair = Annotated[list[Annotated[float, Field(ge=0.0, le=1e6)]], Field(min_length=2, max_length=2)]


class FrictionEffect(StrictModel):
    """LuGre joint friction (:mod:`obm_plant.effects.friction`); absent keys: the rig file's."""

    enabled: bool | None = None
    coulomb_Nm: PosPair | None = None
    breakaway_Nm: PosPair | None = None
    stribeck_rad_s: PosPair | None = None
    bristle_stiffness_Nm_rad: PosPair | None = None
    bristle_damping_Nms_rad: PosPair | None = None
    viscous_Nms_rad: PosPair | None = None


class MotorEffect(StrictModel):
    """Current-loop lag, torque-constant error, I²t foldback (:mod:`obm_plant.effects.motor`)."""

    enabled: bool | None = None
    bandwidth_hz: PosPair | None = None
    torque_constant_ratio: Annotated[list[Annotated[float, Field(gt=0.0, le=10.0)]],
                                     Field(min_length=2, max_length=2)] | None = None
    i2t: bool | None = None
    continuous_Nm: PosPair | None = None
    peak_Nm: PosPair | None = None
    t_peak_s: Annotated[float, Field(gt=0.0, le=1e6)] | None = None


class DelayEffect(StrictModel):
    """The loop's input/output delay (:mod:`obm_plant.effects.delay`)."""

    enabled: bool | None = None
    fraction: Annotated[float, Field(ge=0.0, le=1.0)] | None = None       # of Ts


class EncoderNoiseEffect(StrictModel):
    """Encoder edge noise (:mod:`obm_plant.effects.encoder_noise`)."""

    enabled: bool | None = None
    sigma_quanta: Annotated[float, Field(ge=0.0, le=10.0)] | None = None
    seed: Seed | None = None                 # default: drawn from the gyro seed (ensembles vary it)


class ComplianceEffect(StrictModel):
    """Link-2 two-mass joint (:mod:`obm_plant.effects.compliance`)."""

    enabled: bool | None = None
    stiffness_Nm_rad: Annotated[float, Field(gt=0.0, le=1e6)] | None = None
    damping_Nms_rad: Annotated[float, Field(ge=0.0, le=1e6)] | None = None
    motor_inertia_kgm2: Annotated[float, Field(gt=0.0, le=1.0)] | None = None
    encoder: Literal["motor", "link"] | None = None


class EffectsBlock(StrictModel):
    """``rig.effects``: per effect ``true``/``false`` (switch) or a mapping of values overriding the rig file."""

    friction: bool | FrictionEffect | None = None
    motor: bool | MotorEffect | None = None
    delay: bool | DelayEffect | None = None
    encoder_noise: bool | EncoderNoiseEffect | None = None
    compliance: bool | ComplianceEffect | None = None


class RigBlock(StrictModel):
    """``rig:``: ``profile: ideal`` (today's rig, the default) or ``lab`` (the hardware effects of
    ``file``, default ``config/rigs/lab.yaml``, with ``effects`` overriding it)."""

    profile: Literal[RIG_PROFILES] = "ideal"                               # type: ignore[valid-type]
    file: Annotated[str, Field(min_length=1)] | None = None
    effects: EffectsBlock | None = None

    @model_validator(mode="after")
    def _lab_only(self):
        if self.profile == "ideal" and (self.effects is not None or self.file is not None):
            raise ValueError("'effects' and 'file' apply to profile 'lab' only; allowed with 'ideal': profile")
        return self

# ----------------------------------------------------------------------------- reference (identification)
class MultisineReference(StrictModel):
    """``reference: {kind: multisine}`` (issue 20, item 4; :mod:`obm_control.references`): joint goals
    o_j (1 − e^{−t/T}) + w(t) Σ_i a_j sin(2π f_i t + φ_ij), n_tones log-spaced tones in
    [f_min_hz, f_max_hz], random phases from ``seed``, faded in by w(t) = 1 − e^{−t/ramp_s}.
    Attitude problems only (the goal is then the joint angles (attitude_local) or the global ones)."""

    kind: Literal["multisine"]
    offset_deg: Pair = [30.0, 60.0]
    amplitude_deg: Annotated[list[Annotated[float, Field(ge=0.0, le=45.0)]], Field(min_length=2, max_length=2)] \
        = [1.0, 1.0]
    f_min_hz: Annotated[float, Field(gt=0.0, le=500.0)] = 0.2
    f_max_hz: Annotated[float, Field(gt=0.0, le=500.0)] = 5.0
    n_tones: Annotated[int, Field(ge=1, le=64)] = 8
    seed: Seed = 0
    ramp_s: Annotated[float, Field(gt=0.0, le=1e3)] = 1.0

    @model_validator(mode="after")
    def _band(self):
        if self.f_max_hz < self.f_min_hz:
            raise ValueError(f"f_max_hz = {self.f_max_hz:g} must be >= f_min_hz = {self.f_min_hz:g}")
        return self


class BaseFilterBlock(StrictModel):
    """The controller's filter of the base encoder reading (:mod:`obm_control.base_filter`)."""

    model: Literal["resonator"]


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
    controller: ControllerBlock = PIDController(name="PID")
    base_source: BaseSource = "encoder"
    estimator: EstimatorBlock = EstimatorBlock()
    integrator: IntegratorBlock = IntegratorBlock()
    perturbation: PerturbationBlock = PerturbationBlock()
    torque_limit_scale: Annotated[float, Field(gt=0.0, le=1e3)] = 1.0
    rmse_window: Pair | None = None            # [t0, t1] s of the steady-state RMSE, 0 ≤ t0 < t1
    rig: RigBlock = RigBlock()                 # rig profile: ideal (default) | lab (issue 20)
    reference: MultisineReference | None = None   # default: the problem's filtered steps (§6)
    base_filter: BaseFilterBlock | None = None    # default: the base encoder reading as it is

    @model_validator(mode="before")
    @classmethod
    def _controller_shorthand(cls, data):
        if isinstance(data, dict) and isinstance(data.get("controller"), str):   # controller: K22
            data = {**data, "controller": {"name": data["controller"]}}
        return data

    @field_validator("estimator")
    @classmethod
    def _estimator_at_Ts(cls, v, info: ValidationInfo):
        if "Ts" in info.data:                        # Ts itself valid (it is validated before)
            v.check_sampling(info.data["Ts"])
        return v

    @field_validator("rmse_window")
    @classmethod
    def _window(cls, v):
        if v is not None and not 0.0 <= v[0] < v[1]:
            raise ValueError(f"must be [t0, t1] with 0 ≤ t0 < t1 s, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _periods(self):
        if self.reference is not None and self.problem == "position_global":
            raise ValueError("'reference: {kind: multisine}' applies to attitude_local and attitude_global only")
        if self.reference is not None and self.reference.f_max_hz >= 0.5 / self.Ts:
            raise ValueError(f"reference.f_max_hz = {self.reference.f_max_hz:g} must be below the Nyquist "
                             f"frequency 1/(2 Ts) = {0.5 / self.Ts:g} Hz")
        if self.Ts > self.duration:
            raise ValueError(f"'Ts' = {self.Ts:g} s must not exceed 'duration' = {self.duration:g} s")
        return self
