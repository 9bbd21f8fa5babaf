"""The base motion a scenario names: ``oscillation.model`` to a motion object (OBM_SPEC §4).

Every motion offers ``profile(t, left=False) -> (qb, dqb, ddqb)``; the sinusoidal and
Bretschneider profiles are in :mod:`obm_plant.oscillation`, the chapter-7 ship roll in
:mod:`obm_plant.ship_roll`.
"""
from __future__ import annotations

import numpy as np

from .oscillation import BRET_TIME_SCALE, SinusoidMotion, bretschneider_components
from .ship_roll import make_ship_roll

OSCILLATION_MODELS = ("none", "single", "double", "bretschneider", "ship_roll")


def make_base_motion(model: str, *, onset: float = 0.0, seed: int = 0, **kw):
    """Base motion by model name (one of ``OSCILLATION_MODELS``).

    ``single``: 10° at 2π rad/s; ``double``: 5° at π and 5° at 2π rad/s; ``bretschneider``: [2.8]–[2.11]
    with the seeded phases; ``ship_roll``: the chapter-7 ship model (keywords ``case`` 'A1'…'C2' and
    the options of :func:`obm_plant.ship_roll.make_ship_roll`); ``none``: base at rest.
    """
    d = np.deg2rad
    if model == "none":
        return SinusoidMotion(np.zeros(0), np.zeros(0), np.zeros(0), onset)
    if model == "single":
        return SinusoidMotion(np.array([d(10.0)]), np.array([2 * np.pi]), np.zeros(1), onset)
    if model == "double":
        return SinusoidMotion(np.array([d(5.0), d(5.0)]), np.array([np.pi, 2 * np.pi]), np.zeros(2), onset)
    if model == "bretschneider":
        A, w, phi = bretschneider_components(seed)
        return SinusoidMotion(A, BRET_TIME_SCALE * w, phi, onset)
    if model == "ship_roll":
        return make_ship_roll(onset=onset, seed=seed, **kw)
    raise ValueError(f"oscillation.model = {model!r} is unknown; allowed: {', '.join(OSCILLATION_MODELS)}")
