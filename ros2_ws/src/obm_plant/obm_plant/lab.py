"""The ``lab`` rig profile (issue 20): the ideal rig [2.1] plus the hardware effects of
:mod:`obm_plant.effects`, with values from a rig file (``config/rigs/lab.yaml``) and the scenario's
``rig.effects`` overrides.

Within a control interval [t_k, t_{k+1}) the lab plant integrates n_sub sub-steps of h = Ts/n_sub
(the rig file's ``substeps``, at least the scenario's). In sub-step i:

1. the amplifier's input is τ_{k−1} while i < round(d n_sub) (delay, :mod:`.effects.delay`), else τ_k;
2. the amplifier: κ τ_c, limited to τ_cont while folded back, through the current-loop lag; the
   I²t accumulator integrates the mean torque (:mod:`.effects.motor`);
3. the friction torque of each joint from its LuGre bristle state at the sub-step's velocity
   (the motor side of joint 2 when compliance is on, :mod:`.effects.friction`);
4. one RK4 step of [2.1] with τ_j = τ_m,j − F_j held (joint 2 through the shaft torque τ_s of
   :mod:`.effects.compliance` when it is on, with the motor's θ_m, θ̇_m in the RK4 state).

The encoders (§5) read q1 and q2 (θ_m with compliance and ``encoder: motor``), jittered by the
edge noise (:mod:`.effects.encoder_noise`) before quantisation.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np

from obm_msgs_py.errors import UserError
from obm_msgs_py.validation import FileFormatError, load_structured_text, read_text

from .dynamics import k_forward
from .effects.delay import delay_substeps
from .effects.encoder_noise import EdgeNoise
from .effects.friction import k_lugre_update
from .effects.motor import k_current_loop, k_i2t_update, lag_time_constant
from .paths import config_dir
from .plant import Plant
from .sensors import quantize

EFFECTS = ("friction", "motor", "delay", "encoder_noise", "compliance")
#: the value keys of each effect (besides ``enabled``) in a rig file
EFFECT_KEYS = {
    "friction": ("coulomb_Nm", "breakaway_Nm", "stribeck_rad_s", "bristle_stiffness_Nm_rad",
                 "bristle_damping_Nms_rad", "viscous_Nms_rad"),
    "motor": ("bandwidth_hz", "torque_constant_ratio", "i2t", "continuous_Nm", "peak_Nm", "t_peak_s"),
    "delay": ("fraction",),
    "encoder_noise": ("sigma_quanta", "seed"),
    "compliance": ("stiffness_Nm_rad", "damping_Nms_rad", "motor_inertia_kgm2", "encoder"),
}
PROVENANCES = ("Table 3.1", "Table 3.2", "datasheet", "calibration")
# indices of the packed parameter vector of k_lab_interval
(F_ON, FC, FS, VS, S0, S1, S2) = (0, 1, 3, 5, 7, 9, 11)
(M_ON, TM, KT, I2T_ON, TC, TP, TPK) = (13, 14, 16, 18, 19, 21, 23)
(C_ON, CK, CC, CJ, ENC_MOTOR) = (24, 25, 26, 27, 28)
N_LP = 29
# the lab state vector S
(SZ, STM, SACC, SFOLD, STH, SOM, SPREV, SLINK) = (0, 2, 4, 6, 8, 9, 10, 12)
N_S = 14


class RigProfileError(UserError, ValueError):
    """A malformed rig file or rig block (the message names the key and the allowed values)."""


@dataclass(frozen=True)
class LabConfig:
    """The resolved lab profile: per effect ``enabled`` and its values (SI, the rig file's keys)."""

    substeps: int
    effects: dict                                  # name -> {"enabled": bool, key: value, ...}
    provenance: dict = field(default_factory=dict)  # name -> {key: provenance}
    source: str = ""

    def on(self, name: str) -> bool:
        return bool(self.effects[name]["enabled"])

    def value(self, name: str, key: str):
        return self.effects[name][key]

    def as_dict(self) -> dict:
        return {"substeps": self.substeps, "effects": {k: dict(v) for k, v in self.effects.items()},
                "provenance": self.provenance, "source": self.source}


_RIG_FILES: dict = {}     # parsed rig files by (path, mtime, size)


def default_rig_file() -> Path:
    return config_dir() / "rigs" / "lab.yaml"


def read_rig_file(path: str | Path | None = None) -> dict:
    """The parsed rig file (``path`` absolute, relative to config/, or a name under config/rigs/)."""
    if path is None:
        p = default_rig_file()
    else:
        p = Path(path)
        if not p.is_file():
            for cand in (config_dir() / p, config_dir() / "rigs" / p, config_dir() / "rigs" / f"{p}.yaml"):
                if cand.is_file():
                    p = cand
                    break
    try:
        st = p.stat()
        key = (str(p if p.is_absolute() else p.resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        key = None
    if key is not None and key in _RIG_FILES:          # campaigns and ensembles read it once per process
        return copy.deepcopy(_RIG_FILES[key])
    try:
        data = load_structured_text(read_text(p, "rig file"), f"rig file {p}")
    except FileFormatError as exc:
        raise RigProfileError(str(exc)) from None
    if not isinstance(data, dict) or data.get("obm_rig_profile") != "lab" or not isinstance(data.get("effects"), dict):
        raise RigProfileError(f"rig file {p}: not an obm rig profile (needs 'obm_rig_profile: lab' and 'effects:')")
    data["_path"] = str(p)
    if key is not None:
        _RIG_FILES[key] = copy.deepcopy(data)
    return data


def _check_effect(name: str, block: dict, where: str) -> dict:
    if name not in EFFECTS:
        raise RigProfileError(f"{where}: effect {name!r} is unknown; allowed: {', '.join(EFFECTS)}")
    out = {}
    for k, v in block.items():
        if k not in ("enabled", "provenance") + EFFECT_KEYS[name]:
            raise RigProfileError(f"{where}.{name}.{k}: unknown key; allowed: enabled, "
                                  f"{', '.join(EFFECT_KEYS[name])}")
        if k != "provenance":
            out[k] = v
    return out


def resolve_lab(rig_block: dict) -> LabConfig:
    """The :class:`LabConfig` of a scenario's (validated) ``rig`` block of profile ``lab``."""
    data = read_rig_file(rig_block.get("file"))
    where = f"rig file {data['_path']}"
    effects, prov = {}, {}
    for name in EFFECTS:
        block = data["effects"].get(name, {"enabled": False})
        vals = _check_effect(name, dict(block), f"{where}: effects")
        missing = [k for k in EFFECT_KEYS[name] if k not in vals and k != "seed"]
        if missing:
            raise RigProfileError(f"{where}: effects.{name} lacks {', '.join(missing)}")
        vals.setdefault("enabled", False)
        if name == "encoder_noise":
            vals.setdefault("seed", None)
        p = dict(block.get("provenance", {}) or {})
        for k, v in p.items():
            if v not in PROVENANCES:
                raise RigProfileError(f"{where}: effects.{name}.provenance.{k} = {v!r}; allowed: "
                                      f"{', '.join(PROVENANCES)}")
        effects[name], prov[name] = vals, p
    for name, over in (rig_block.get("effects") or {}).items():
        if over is None:
            continue
        if isinstance(over, bool):
            effects[name]["enabled"] = over
            continue
        over = _check_effect(name, dict(over), "scenario rig.effects")
        effects[name].update(over)
        if "enabled" not in over:            # a mapping of values switches the effect on
            effects[name]["enabled"] = True
        for k in over:
            if k != "enabled":
                prov[name][k] = "calibration" if prov[name].get(k) == "calibration" else "scenario"
    sub = int(data.get("substeps", 10))
    if sub < 1:
        raise RigProfileError(f"{where}: substeps = {sub!r} must be a positive integer")
    return LabConfig(substeps=sub, effects=effects, provenance=prov, source=data["_path"])


def pack(cfg: LabConfig) -> np.ndarray:
    """The parameter vector of :func:`k_lab_interval` (SI) from a :class:`LabConfig`."""
    lp = np.zeros(N_LP)
    f = cfg.effects["friction"]
    if f["enabled"]:
        lp[F_ON] = 1.0
        for i, k in ((FC, "coulomb_Nm"), (FS, "breakaway_Nm"), (VS, "stribeck_rad_s"), (S0, "bristle_stiffness_Nm_rad"),
                     (S1, "bristle_damping_Nms_rad"), (S2, "viscous_Nms_rad")):
            lp[i:i + 2] = f[k]
        if np.any(lp[FS:FS + 2] < lp[FC:FC + 2]):
            raise RigProfileError("rig effects.friction: breakaway_Nm must be >= coulomb_Nm")
    m = cfg.effects["motor"]
    if m["enabled"]:
        lp[M_ON] = 1.0
        lp[TM:TM + 2] = [lag_time_constant(b) for b in m["bandwidth_hz"]]
        lp[KT:KT + 2] = m["torque_constant_ratio"]
        lp[I2T_ON] = 1.0 if m["i2t"] else 0.0
        lp[TC:TC + 2] = m["continuous_Nm"]
        lp[TP:TP + 2] = m["peak_Nm"]
        lp[TPK] = m["t_peak_s"]
    else:
        lp[KT:KT + 2] = 1.0
    c = cfg.effects["compliance"]
    if c["enabled"]:
        lp[C_ON] = 1.0
        lp[CK], lp[CC], lp[CJ] = c["stiffness_Nm_rad"], c["damping_Nms_rad"], c["motor_inertia_kgm2"]
        lp[ENC_MOTOR] = 1.0 if c["encoder"] == "motor" else 0.0
    return lp


@nb.njit(cache=True)
def k_lab_interval(p, x, S, lp, nd, u1, u2, qb, dqb, ddqb, h, nsub):
    """Advance the lab plant over one control interval (module docstring, steps 1–4).

    ``x`` = [q1, q2, q̇1, q̇2] (returned new), ``S`` the lab state (bristles z, motor torques, I²t
    accumulators and foldback flags, θ_m, θ̇_m, the previous command), updated in place; ``lp`` the
    packed parameters (:func:`pack`); ``nd`` the delay in sub-steps; (u1, u2) the command τ_k [N m];
    ``qb``, ``dqb``, ``ddqb`` the base at the RK4 stage times (2 n_sub + 1). After the call
    S[SLINK], S[SLINK + 1] hold the torques that acted on the links over the interval (mean over the
    sub-steps, RK4-weighted for the shaft torque): τ_1 − F_1 and, with compliance, the shaft torque τ_s
    (else τ_2 − F_2) — what the rigid-arm model [2.1] needs to hold exactly (the estimation bound).
    """
    q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
    th, om = S[STH], S[STH + 1]
    comp = lp[C_ON] != 0.0
    ck, cc, cj = lp[CK], lp[CC], lp[CJ]
    l1 = l2 = 0.0                       # the torques on the links, summed over the sub-steps (S[SLINK])
    for i in range(nsub):
        if i < nd:
            c1, c2 = S[SPREV], S[SPREV + 1]
        else:
            c1, c2 = u1, u2
        t1, t2 = lp[KT] * c1, lp[KT + 1] * c2
        if lp[M_ON] != 0.0:
            if lp[I2T_ON] != 0.0:
                if S[SFOLD] != 0.0:
                    t1 = min(max(t1, -lp[TC]), lp[TC])
                if S[SFOLD + 1] != 0.0:
                    t2 = min(max(t2, -lp[TC + 1]), lp[TC + 1])
            S[STM], a1 = k_current_loop(S[STM], t1, h, lp[TM])
            S[STM + 1], a2 = k_current_loop(S[STM + 1], t2, h, lp[TM + 1])
            if lp[I2T_ON] != 0.0:
                S[SACC], f1 = k_i2t_update(S[SACC], a1, h, lp[TC], lp[TP], lp[TPK])
                S[SACC + 1], f2 = k_i2t_update(S[SACC + 1], a2, h, lp[TC + 1], lp[TP + 1], lp[TPK])
                S[SFOLD], S[SFOLD + 1] = 1.0 if f1 else 0.0, 1.0 if f2 else 0.0
        else:
            a1, a2 = t1, t2
        if lp[F_ON] != 0.0:
            S[SZ], F1 = k_lugre_update(S[SZ], v1, h, lp[FC], lp[FS], lp[VS], lp[S0], lp[S1], lp[S2])
            w2 = om if comp else v2
            S[SZ + 1], F2 = k_lugre_update(S[SZ + 1], w2, h, lp[FC + 1], lp[FS + 1], lp[VS + 1], lp[S0 + 1],
                                           lp[S1 + 1], lp[S2 + 1])
        else:
            F1, F2 = 0.0, 0.0
        T1, T2 = a1 - F1, a2 - F2
        l1 += T1
        j = 2 * i
        hh = 0.5 * h
        if comp:
            # RK4 on (q1, q2, v1, v2, th, om): tau2 = shaft torque, motor J_m om' = T2 - tau_s
            ts = ck * (th - q2) + cc * (om - v2)
            l2 += ts / 6.0
            k1a1, k1a2 = k_forward(p, q1, q2, v1, v2, qb[j], dqb[j], ddqb[j], T1, ts)
            k1w = (T2 - ts) / cj
            q1b, q2b, v1b, v2b, thb, omb = q1 + hh * v1, q2 + hh * v2, v1 + hh * k1a1, v2 + hh * k1a2, th + hh * om, \
                om + hh * k1w
            ts = ck * (thb - q2b) + cc * (omb - v2b)
            l2 += ts / 3.0
            k2a1, k2a2 = k_forward(p, q1b, q2b, v1b, v2b, qb[j + 1], dqb[j + 1], ddqb[j + 1], T1, ts)
            k2w = (T2 - ts) / cj
            q1c, q2c, v1c, v2c, thc, omc = q1 + hh * v1b, q2 + hh * v2b, v1 + hh * k2a1, v2 + hh * k2a2, \
                th + hh * omb, om + hh * k2w
            ts = ck * (thc - q2c) + cc * (omc - v2c)
            l2 += ts / 3.0
            k3a1, k3a2 = k_forward(p, q1c, q2c, v1c, v2c, qb[j + 1], dqb[j + 1], ddqb[j + 1], T1, ts)
            k3w = (T2 - ts) / cj
            q1d, q2d, v1d, v2d, thd, omd = q1 + h * v1c, q2 + h * v2c, v1 + h * k3a1, v2 + h * k3a2, \
                th + h * omc, om + h * k3w
            ts = ck * (thd - q2d) + cc * (omd - v2d)
            l2 += ts / 6.0
            k4a1, k4a2 = k_forward(p, q1d, q2d, v1d, v2d, qb[j + 2], dqb[j + 2], ddqb[j + 2], T1, ts)
            k4w = (T2 - ts) / cj
            s = h / 6.0
            q1 += s * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
            q2 += s * (v2 + 2.0 * v2b + 2.0 * v2c + v2d)
            th += s * (om + 2.0 * omb + 2.0 * omc + omd)
            v1 += s * (k1a1 + 2.0 * k2a1 + 2.0 * k3a1 + k4a1)
            v2 += s * (k1a2 + 2.0 * k2a2 + 2.0 * k3a2 + k4a2)
            om += s * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
        else:
            l2 += T2
            k1a1, k1a2 = k_forward(p, q1, q2, v1, v2, qb[j], dqb[j], ddqb[j], T1, T2)
            q1b, q2b, v1b, v2b = q1 + hh * v1, q2 + hh * v2, v1 + hh * k1a1, v2 + hh * k1a2
            k2a1, k2a2 = k_forward(p, q1b, q2b, v1b, v2b, qb[j + 1], dqb[j + 1], ddqb[j + 1], T1, T2)
            q1c, q2c, v1c, v2c = q1 + hh * v1b, q2 + hh * v2b, v1 + hh * k2a1, v2 + hh * k2a2
            k3a1, k3a2 = k_forward(p, q1c, q2c, v1c, v2c, qb[j + 1], dqb[j + 1], ddqb[j + 1], T1, T2)
            q1d, q2d, v1d, v2d = q1 + h * v1c, q2 + h * v2c, v1 + h * k3a1, v2 + h * k3a2
            k4a1, k4a2 = k_forward(p, q1d, q2d, v1d, v2d, qb[j + 2], dqb[j + 2], ddqb[j + 2], T1, T2)
            s = h / 6.0
            q1 += s * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
            q2 += s * (v2 + 2.0 * v2b + 2.0 * v2c + v2d)
            v1 += s * (k1a1 + 2.0 * k2a1 + 2.0 * k3a1 + k4a1)
            v2 += s * (k1a2 + 2.0 * k2a2 + 2.0 * k3a2 + k4a2)
    S[SPREV], S[SPREV + 1] = u1, u2
    S[STH], S[STH + 1] = th, om
    S[SLINK], S[SLINK + 1] = l1 / nsub, l2 / nsub
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = q1, q2, v1, v2
    return out


def noise_seed(scenario, cfg: LabConfig) -> int:
    """The edge-noise seed: the rig block's, else drawn from the gyro seed (ensemble members differ)."""
    s = cfg.effects["encoder_noise"].get("seed")
    if s is not None:
        return int(s)
    return int(np.random.default_rng([int(scenario.gyro.get("seed", 1)), 20]).integers(0, 2**32 - 1))


class LabPlant(Plant):
    """:class:`~obm_plant.plant.Plant` with the lab effects (module docstring).

    Parameters
    ----------
    cfg : LabConfig
        The resolved profile (:func:`resolve_lab`).
    noise_seed : int
        Seed of the encoder edge noise.
    Other parameters as :class:`~obm_plant.plant.Plant` (``substeps`` is raised to ``cfg.substeps``).
    """

    def __init__(self, params, base_motion, cfg: LabConfig, *, noise_seed: int = 0, substeps: int = 2, **kw):
        super().__init__(params, base_motion, substeps=max(int(substeps), cfg.substeps), **kw)
        self.cfg = cfg
        self.lp = pack(cfg)
        self.nd = delay_substeps(float(cfg.value("delay", "fraction")), self.nsub) if cfg.on("delay") else 0
        self.S = np.zeros(N_S)
        self.S[STH] = self.x[1]
        en = cfg.effects["encoder_noise"]
        self.edge = EdgeNoise(float(en["sigma_quanta"]), noise_seed) if en["enabled"] and en["sigma_quanta"] > 0 \
            else None

    @property
    def motor_encoder(self) -> bool:
        return self.lp[C_ON] != 0.0 and self.lp[ENC_MOTOR] != 0.0

    def advance(self, tau, dt: float, stages=None, nsub: int | None = None) -> None:
        from .integrator import base_stages
        from .plant import NonFiniteStateError
        nsub = self.nsub if nsub is None else nsub
        qb, dqb, ddqb = base_stages(self.base_motion, self.t, dt, nsub) if stages is None else stages
        x = k_lab_interval(self.p, self.x, self.S, self.lp, self.nd, float(tau[0]), float(tau[1]), qb, dqb, ddqb,
                           dt / nsub, nsub)
        if not math.isfinite(float(x.sum()) + float(self.S.sum())):
            raise NonFiniteStateError(f"plant state became non-finite at t = {self.t + dt:.4f} s: {x}")
        self.x = x
        self.t += dt

    def measure(self, qb: float | None = None) -> np.ndarray:
        """Encoder readings [qb, q1, q2] [rad]: q2 is θ_m with a motor-side encoder; edge noise jitters."""
        if qb is None:
            qb = self.base()[0]
        q1 = float(self.x[0])
        q2 = float(self.S[STH]) if self.motor_encoder else float(self.x[1])
        ob, o1, o2 = self.encoder_offset
        qb, q1, q2 = float(qb) + ob, q1 + o1, q2 + o2
        res, rb = self.encoder_res, self.base_encoder_res
        if self.edge is not None:
            wb, w1, w2 = self.edge.next()
            s = self.edge.sigma * res
            qb, q1, q2 = qb + self.edge.sigma * rb * wb, q1 + s * w1, q2 + s * w2
        return np.array((quantize(qb, rb), quantize(q1, res), quantize(q2, res)))

    def status(self) -> dict:
        """The amplifier's state (for /diagnostics): I²t fill [0..1] and foldback per joint, motor torques."""
        lp, S = self.lp, self.S
        fill = []
        for j in range(2):
            cap = (lp[TP + j] ** 2 - lp[TC + j] ** 2) * lp[TPK]
            fill.append(float(S[SACC + j] / cap) if cap > 0 else 0.0)
        return {"i2t_fill": fill, "foldback": [bool(S[SFOLD]), bool(S[SFOLD + 1])],
                "motor_torque_Nm": [float(S[STM]), float(S[STM + 1])], "delay_fraction_of_Ts": self.nd / self.nsub}

    def warmup(self) -> None:
        z = np.zeros(2 * self.nsub + 1)
        k_lab_interval(self.p, self.x.copy(), self.S.copy(), self.lp, self.nd, 0.0, 0.0, z, z, z, 1e-3, self.nsub)
