"""Frequency weights of the H∞ mixed-sensitivity designs (spec §7.3, [4.63]–[4.68]).

All weights are SISO ``control.StateSpace`` objects; the MIMO weights are
``diag(w, w)`` (:func:`diag2`).  The performance weight ``ws`` contains a
quasi-integrator and one lightly damped (ζ = 0.01) resonance per base
frequency, i.e. the internal model of the base oscillation.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

#: quasi-integrator pole of ws [4.63] (rad/s)
WS_INTEGRATOR_POLE = 1e-5
#: high-frequency gain numerator of ws [4.63]
WS_GAIN = 0.4 * np.pi
#: damping of the resonant denominator of ws: s² + 2·ζ·ω s + ω² with 2ζ = 0.02 [4.63]
WS_RESONANCE_ZETA = 0.01

#: base frequencies per oscillation model (rad/s), spec §7.3
OSCILLATION_FREQUENCIES: dict[str, tuple[float, ...]] = {
    "single": (2.0 * np.pi,),
    "double": (np.pi, 2.0 * np.pi),
    "bretschneider": (1.1 * np.pi, 1.7 * np.pi),
}


@dataclass(frozen=True)
class WeightSpec:
    """Numerical description of ws/wu/wn, stored in design files."""

    ws_frequencies: tuple[float, ...]
    ws_gain: float = WS_GAIN
    ws_integrator_pole: float = WS_INTEGRATOR_POLE
    ws_zeta: float = WS_RESONANCE_ZETA

    def as_dict(self) -> dict:
        return {
            "ws": {
                "formula": "ws(s) = 0.4π/(s + 1e-5) · Π (s² + 2ω s + ω²)/(s² + 0.02ω s + ω²)  [4.63]",
                "gain": self.ws_gain,
                "integrator_pole": self.ws_integrator_pole,
                "zeta": self.ws_zeta,
                "frequencies_rad_s": list(self.ws_frequencies),
            },
            "wu": {"formula": "wu(s) = (1e-4 s + 1e-2)/(s + 1e3)  [4.65]",
                   "num": [1e-4, 1e-2], "den": [1.0, 1e3]},
            "wn": {"formula": "wn(s) = 20 (s + 10π)/(s + 37π)  [4.67]",
                   "num": [20.0, 200.0 * np.pi], "den": [1.0, 37.0 * np.pi]},
        }


def oscillation_frequencies(model: str) -> tuple[float, ...]:
    """Base-oscillation frequencies ω_i used in ws for ``model`` (spec §7.3)."""
    key = model.lower()
    if key not in OSCILLATION_FREQUENCIES:
        raise ValueError(f"unknown oscillation model {model!r}; expected one of "
                         f"{sorted(OSCILLATION_FREQUENCIES)}")
    return OSCILLATION_FREQUENCIES[key]


def _tf_ss(num, den) -> control.StateSpace:
    return control.ss(control.tf(num, den))


def ws(frequencies, gain: float = WS_GAIN, integrator_pole: float = WS_INTEGRATOR_POLE,
       zeta: float = WS_RESONANCE_ZETA) -> control.StateSpace:
    """Performance weight ws(s) [4.63].

    ws(s) = gain/(s + p0) · Π_i (s² + 2 ω_i s + ω_i²)/(s² + 2 ζ ω_i s + ω_i²)

    with gain = 0.4π, p0 = 1e-5 and ζ = 0.01.  Built as a series connection of
    first/second-order sections (better conditioned than one polynomial).

    Parameters
    ----------
    frequencies : sequence of float
        Base frequencies ω_i (rad/s), one resonance each.
    """
    sys = _tf_ss([gain], [1.0, integrator_pole])
    for w in frequencies:
        sys = _tf_ss([1.0, 2.0 * w, w * w], [1.0, 2.0 * zeta * w, w * w]) * sys
    return sys


def ws_for_model(model: str) -> control.StateSpace:
    """ws [4.63] with the frequencies of oscillation model ``model``."""
    return ws(oscillation_frequencies(model))


def wu() -> control.StateSpace:
    """Control-effort weight wu(s) = (1e-4 s + 1e-2)/(s + 1e3) [4.65]."""
    return _tf_ss([1e-4, 1e-2], [1.0, 1e3])


def wn() -> control.StateSpace:
    """Sensor-noise weight wn(s) = 20 (s + 10π)/(s + 37π) [4.67]."""
    return _tf_ss([20.0, 20.0 * 10.0 * np.pi], [1.0, 37.0 * np.pi])


def ws_poles(frequencies, integrator_pole: float = WS_INTEGRATOR_POLE,
             zeta: float = WS_RESONANCE_ZETA) -> np.ndarray:
    """Closed-form poles of ws [4.63]: −p0 and −ζω ± jω√(1−ζ²) per frequency."""
    poles = [complex(-integrator_pole, 0.0)]
    for w in frequencies:
        wd = w * np.sqrt(1.0 - zeta * zeta)
        poles += [complex(-zeta * w, wd), complex(-zeta * w, -wd)]
    return np.array(poles)


def diag2(w: control.StateSpace) -> control.StateSpace:
    """MIMO weight diag(w, w) [4.64], [4.66], [4.68]."""
    return control.append(w, w)
