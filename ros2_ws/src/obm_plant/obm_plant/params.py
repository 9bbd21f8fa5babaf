"""Rig parameters and payload variation (OBM_SPEC §1.1, §3).

``RigParams`` holds the physical parameters of Table 3.1, the torque limits of Table 3.2, the encoder
resolution and the sampling period. ``with_payload`` applies the payload change of [3.3]–[3.6]: only
Link 2's mass changes (m2 from Table 3.4, interpolated linearly between integer widths), its centre
of mass moves by [3.3], and J2 is chosen so that M2 = m2 a2² + J2 changes by [3.4]
(ρ = (r1² + r2²)/2 from the §3 Note). [3.5] and [3.6] then follow identically.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from .paths import config_dir
from obm_msgs_py.errors import UserError

PHYSICAL_KEYS = ("J1", "J2", "m1", "m2", "a1", "a2", "l1", "l2", "D1", "D2", "Lx", "Ly", "g")


class ParamError(UserError, ValueError):
    """Invalid rig parameter or payload request (the message names the key and allowed values)."""


@dataclass(frozen=True)
class RigParams:
    """Physical parameters of the OBM rig (SI units).

    Attributes
    ----------
    J1, J2 : float
        Link inertias about their centres of mass [kg m²].
    m1, m2 : float
        Link masses [kg] (m2 includes the payload).
    a1, a2 : float
        Joint-to-centre-of-mass distances [m].
    l1, l2 : float
        Link 1 length, elbow-to-payload-centre distance [m].
    D1, D2 : float
        Viscous joint damping [N m s].
    Lx, Ly : float
        Manipulator root in base coordinates [m].
    g : float
        Gravity [m/s²].
    tau_max : tuple of float
        Torque limits |τ1|, |τ2| [N m] (Table 3.2).
    encoder_res : float
        Encoder resolution [rad].
    Ts : float
        Control/measurement sampling period [s].
    payload_width_mm : float
        Payload width label 0…10 mm (5 nominal).
    rho : float
        (r1² + r2²)/2 of the ring payload [m²] (§3 Note).
    """

    J1: float
    J2: float
    m1: float
    m2: float
    a1: float
    a2: float
    l1: float
    l2: float
    D1: float
    D2: float
    Lx: float
    Ly: float
    g: float
    tau_max: tuple = (0.2625, 0.0269)
    encoder_res: float = float(np.deg2rad(0.18))
    Ts: float = 0.01
    payload_width_mm: float = 5.0
    rho: float = 1.274e-4

    # [3.1]–[3.2]
    @property
    def M1(self) -> float:
        return self.m1 * self.a1**2 + self.m2 * (self.a2**2 + self.l1**2) + self.J1 + self.J2

    @property
    def M2(self) -> float:
        return self.m2 * self.a2**2 + self.J2

    @property
    def R(self) -> float:
        return self.m2 * self.a2 * self.l1

    def packed(self) -> np.ndarray:
        """Physical parameters as a float64 vector in ``PHYSICAL_KEYS`` order (for compiled kernels)."""
        return np.array([getattr(self, k) for k in PHYSICAL_KEYS], dtype=np.float64)

    def replace(self, **changes) -> "RigParams":
        return dataclasses.replace(self, **changes)


def _read_yaml(path: Path) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except OSError as exc:
        raise ParamError(f"rig parameter file {path} cannot be read: {exc.strerror}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ParamError(f"rig parameter file {path} is not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ParamError(f"{path}: expected a mapping at top level")
    return data


@lru_cache(maxsize=8)
def _rig_file(path: str) -> dict:
    return _read_yaml(Path(path))


def rig_config(path: str | Path | None = None) -> dict:
    """The parsed ``config/rig.yaml`` (or another rig file)."""
    return _rig_file(str(path or config_dir() / "rig.yaml"))


def load_rig_params(path: str | Path | None = None) -> RigParams:
    """Nominal parameters (payload width 5 mm) from ``config/rig.yaml``."""
    cfg = rig_config(path)
    try:
        nominal = cfg["nominal"]
        kwargs = {k: float(nominal[k]) for k in PHYSICAL_KEYS}
        tau_max = tuple(float(x) for x in cfg["actuators"]["tau_max"])
        res = float(np.deg2rad(cfg["sensors"]["encoder_resolution_deg"]))
        Ts = float(cfg["sampling"]["Ts"])
        width = float(cfg["nominal_payload_width_mm"])
        rho = float(cfg["payload"]["rho"])
    except KeyError as exc:
        raise ParamError(f"rig parameter file is missing key {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ParamError(f"rig parameter file has a malformed value ({exc})") from None
    return RigParams(**kwargs, tau_max=tau_max, encoder_res=res, Ts=Ts, payload_width_mm=width, rho=rho)


def payload_mass(width_mm: float, path: str | Path | None = None) -> float:
    """Link-2 mass m2 [kg] for a payload width [mm] (Table 3.4, linear between integer widths)."""
    table = rig_config(path)["payload"]
    widths = np.asarray(table["width_mm"], dtype=float)
    if not np.isfinite(width_mm) or width_mm < widths[0] or width_mm > widths[-1]:
        raise ParamError(
            f"payload_width_mm = {width_mm!r} is outside the allowed range {widths[0]:g}–{widths[-1]:g} mm")
    return float(np.interp(width_mm, widths, np.asarray(table["m2"], dtype=float)))


def with_payload(nominal: RigParams, width_mm: float, path: str | Path | None = None) -> RigParams:
    """Parameters with the payload of the given width, from the nominal ones ([3.3]–[3.6]).

    Parameters
    ----------
    nominal : RigParams
        Nominal parameters (payload width ``nominal.payload_width_mm``).
    width_mm : float
        Payload width 0…10 mm.
    """
    m2 = payload_mass(width_mm, path)
    dm2 = m2 - nominal.m2
    a2 = nominal.a2 + dm2 * (nominal.l2 - nominal.a2) / (nominal.m2 + dm2)        # [3.3]
    M2 = nominal.M2 + dm2 * (nominal.rho + nominal.l2**2)                            # [3.4]
    J2 = M2 - m2 * a2**2
    return nominal.replace(m2=m2, a2=a2, J2=J2, payload_width_mm=float(width_mm))
