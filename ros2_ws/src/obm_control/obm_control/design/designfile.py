"""Controller design files: write, read and validate (ARCHITECTURE "Designs are data").

A design file is JSON (``config/controllers/K22.json``) holding the continuous and the
discrete state space of the per-joint error-feedback controller (ū = K e, e = r − q; used
as diag(K, K) [4.89]), its sampling period and discretisation, the weights, γ, order,
poles, zeros and the creation parameters.  The loader is shared by the H∞ law and the
ROS controller node (runtime swaps): any problem raises :class:`DesignFileError` with a
message naming the file and the offending key.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from obm_msgs_py.errors import UserError

FORMAT = "obm-hinf-design"
VERSION = 1
SIGN_CONVENTION = "u_bar = K e with e = r - q (error feedback), per joint, applied as diag(K, K) [4.89]"


class DesignFileError(UserError, ValueError):
    """Missing, unreadable, corrupt or inconsistent controller design file."""


@dataclass(frozen=True)
class ControllerDesign:
    """A loaded design (per-joint SISO controller)."""

    name: str
    path: str
    Ts: float
    discretisation: str
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    F: tuple
    gamma: float
    data: dict

    @property
    def order(self) -> int:
        return int(self.Ad.shape[0])

    @property
    def mimo(self) -> bool:
        """True for a 2×2 controller (μ-synthesis K1b1…K2b3red), False for a per-joint SISO one."""
        return self.Dd.shape == (2, 2)


def _roots(z) -> list:
    return [[float(np.real(x)), float(np.imag(x))] for x in z]


def _ss_dict(sys) -> dict:
    return {k: np.asarray(getattr(sys, k), float).tolist() for k in ("A", "B", "C", "D")}


def design_to_dict(design, parameters: dict | None = None, checks: dict | None = None) -> dict:
    """Serialisable dictionary of a :class:`~.synthesis.HinfDesign` (no timestamps: reproducible)."""
    import control
    import slycot
    d = {
        "format": FORMAT,
        "version": VERSION,
        "name": design.name,
        "kind": "hinf_gamma_iteration",
        "configuration": design.config,
        "oscillation_model": design.model,
        "sign_convention": SIGN_CONVENTION,
        "gamma": design.gamma,
        "gamma_opt": design.gamma_opt,
        "gamma_bound": design.gamma_bound,
        "gamma_full_order": design.gamma_full,
        "order": design.order,
        "poles": _roots(design.poles()),
        "zeros": _roots(design.zeros()),
        "removed_poles": _roots(design.removed_poles),
        "F": list(design.F),
        "Ts": design.Ts,
        "discretisation": design.discretisation,
        "continuous": _ss_dict(design.K),
        "discrete": {**_ss_dict(design.Kd), "dt": float(design.Kd.dt)},
        "weights": design.weights,
        "parameters": {"margin": design.margin, "w_fast_rad_s": design.w_fast, "gtol": design.gtol,
                       "synthesis": "slycot sb10ad: job 1 (gamma bisection), job 4 (central controller)",
                       **(parameters or {})},
        "checks": checks or {},
        "software": {"control": control.__version__, "slycot": slycot.__version__,
                     "numpy": np.__version__},
    }
    return d


def write_design(design, path, parameters: dict | None = None, checks: dict | None = None) -> Path:
    """Write ``design`` to ``path`` (JSON, floats at full precision)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = design_to_dict(design, parameters, checks)
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


def _matrix(data: dict, block: str, key: str, shape: tuple, where: str) -> np.ndarray:
    try:
        raw = data[block][key]
    except (KeyError, TypeError):
        raise DesignFileError(f"{where}: missing key '{block}.{key}'") from None
    try:
        M = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise DesignFileError(f"{where}: '{block}.{key}' is not a numeric matrix") from None
    if shape[0] == 0 or shape[1] == 0:
        M = M.reshape(shape) if M.size == 0 else M
    if M.shape != shape:
        raise DesignFileError(f"{where}: '{block}.{key}' has shape {M.shape}, expected {shape}")
    if not np.all(np.isfinite(M)):
        raise DesignFileError(f"{where}: '{block}.{key}' contains non-finite values")
    return M


def load_design(path, expected_Ts: float | None = None) -> ControllerDesign:
    """Read and validate a design file.

    Checks: file exists and is JSON with the right ``format``/``version``; matrices are
    finite with consistent dimensions (A n×n, B n×1, C 1×n, D 1×1, or with ``"mimo": true``
    B n×2, C 2×n, D 2×2; equal order of the
    continuous and discrete forms); ``discrete.dt`` equals ``Ts`` > 0 (and
    ``expected_Ts`` if given); the discrete controller has no pole outside the unit circle.
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise DesignFileError(f"{where}: design file not found (run scripts/design_controllers.py)")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DesignFileError(f"{where}: not a readable JSON design file ({reason})") from None
    return design_from_dict(data, where, expected_Ts)


def design_from_dict(data, where: str = "<design>", expected_Ts: float | None = None) -> ControllerDesign:
    """Validate a design dictionary (the parsed file, or :func:`design_to_dict` output) and load it."""
    from obm_msgs_py.validation import validate

    from obm_msgs_py.jsonable import to_jsonable
    from .file_schema import DesignFile
    validate(DesignFile, to_jsonable(data), f"design file {where}", DesignFileError)
    try:
        Ts = float(data["Ts"])
        dt = float(data["discrete"]["dt"])
        gamma = float(data["gamma"])
        F = tuple(float(x) for x in data["F"])
    except (KeyError, TypeError, ValueError):
        raise DesignFileError(f"{where}: 'Ts', 'discrete.dt', 'gamma' and 'F' must be numbers") from None
    if not (math.isfinite(Ts) and Ts > 0.0) or abs(dt - Ts) > 1e-12 * Ts:
        raise DesignFileError(f"{where}: sampling period Ts = {Ts!r} must be > 0 and equal discrete.dt = {dt!r}")
    if expected_Ts is not None and abs(Ts - expected_Ts) > 1e-12 * expected_Ts:
        raise DesignFileError(f"{where}: designed for Ts = {Ts} s but the loop runs at Ts = {expected_Ts} s")
    if len(F) != 2:
        raise DesignFileError(f"{where}: 'F' must be [F1, F2]")
    try:
        n = len(data["discrete"]["A"])
    except TypeError:
        raise DesignFileError(f"{where}: 'discrete.A' is not a matrix") from None
    mats = {}
    k = 2 if data.get("mimo") else 1          # μ-synthesis designs: one 2×2 controller (ū = K e)
    for block in ("continuous", "discrete"):
        for key, shape in (("A", (n, n)), ("B", (n, k)), ("C", (k, n)), ("D", (k, k))):
            mats[block[0] + key] = _matrix(data, block, key, shape, where)
    rho = max(np.abs(np.linalg.eigvals(mats["dA"])), default=0.0)
    if rho > 1.0:
        raise DesignFileError(f"{where}: discrete controller is unstable (spectral radius {rho:.6g})")
    return ControllerDesign(name=str(data["name"]), path=where, Ts=Ts, discretisation=str(data["discretisation"]),
                            Ac=mats["cA"], Bc=mats["cB"], Cc=mats["cC"], Dc=mats["cD"],
                            Ad=mats["dA"], Bd=mats["dB"], Cd=mats["dC"], Dd=mats["dD"],
                            F=F, gamma=gamma, data=data)
