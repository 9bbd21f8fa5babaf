"""ControllerStep.fill_gap: a realtime overrun must not kick a fixed-Ts law.

If the encoder readings are linear in time, linear interpolation reconstructs the skipped samples
exactly, so a run with a gap bridged by ``fill_gap`` must equal the run that saw every sample; the same
gap left unbridged must kick the PID derivative by about the number of periods in the gap.
"""
import numpy as np
import pytest

from obm_control.controller import ControllerStep
from obm_control.laws import make_law
from obm_plant.scenario import load_scenario
from obm_plant.actuators import torque_limits


def _step(name, nominal):
    sc = load_scenario(None)
    return ControllerStep(sc, nominal, torque_limits(nominal, 100.0), law=make_law(name, sc, nominal)), sc.Ts


def _enc(t):        # [qb, q1, q2], linear in t [rad]
    return np.array([0.01 + 0.02 * t, 0.3 - 0.4 * t, -0.2 + 0.25 * t])


@pytest.mark.parametrize("law", ["PID", "K22"])
def test_bridged_gap_equals_the_run_without_a_gap(nominal, law):
    full, Ts = _step(law, nominal)
    gapped, _ = _step(law, nominal)
    raw, _ = _step(law, nominal)
    skip = range(40, 47)                                     # 7 sample instants never taken
    ref, got, unbridged = {}, {}, {}
    for k in range(80):
        t = k * Ts
        ref[k] = full(t, _enc(t)).tau_raw
        if k in skip:
            continue
        if k == skip.stop:
            gapped.fill_gap((skip.start - 1) * Ts, _enc((skip.start - 1) * Ts), t, _enc(t), len(skip))
        got[k] = gapped(t, _enc(t)).tau_raw
        unbridged[k] = raw(t, _enc(t)).tau_raw
    for k in got:
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-9, atol=1e-12)
    kick = np.abs(unbridged[skip.stop] - ref[skip.stop]).max()
    assert kick > 1e-3 * np.abs(ref[skip.stop]).max() + 1e-9     # the unbridged law does see the jump


def test_unbridged_velocity_is_d_plus_one_times_the_true_one(nominal):
    """The kick the bridge removes: across d skipped instants the backward difference sees (d+1)·Ts
    of change in one period (closed form); bridged, it sees the true joint rates."""
    d = 9
    for bridge in (False, True):
        step, Ts = _step("PID", nominal)
        for k in range(20):
            step(k * Ts, _enc(k * Ts))
        t = (20 + d) * Ts
        if bridge:
            step.fill_gap(19 * Ts, _enc(19 * Ts), t, _enc(t), d)
        out = step(t, _enc(t))
        factor = 1 if bridge else d + 1
        np.testing.assert_allclose(out.obs.dq, factor * np.array([-0.4, 0.25]), rtol=1e-9)
