"""ControllerStep's bumpless switch (obm_control.controller): the decaying torque offset against its
closed form, and a switch into the explicit SMC-RSSI at 1 kHz, whose state cannot reproduce the torque
it takes over (docs/smc.md, reset / swap)."""
import math

import numpy as np
import pytest

from obm_control.controller import TRANSFER_S, ControllerStep
from obm_plant.actuators import torque_limits
from obm_plant.scenario import load_scenario


class _Constant:
    """A law whose output is a constant torque; reset ignores τ0 (as a sliding-mode law must)."""

    def __init__(self, tau):
        self.name, self.tau, self.resets = "constant", np.asarray(tau, float), []

    def reset(self, obs, tau0=None):
        self.resets.append(None if tau0 is None else np.array(tau0))

    def step(self, obs):
        return self.tau.copy()


def test_switch_offset_glides_out_with_the_transfer_time_constant(nominal):
    """From a law holding τ0 = (0.1, −0.01) to one that outputs c = (−0.05, 0.02) N m: the n-th torque
    after the switch is c + λⁿ (τ0 − c), λ = exp(−Ts / TRANSFER_S), to rounding; from the first n at
    which λⁿ |τ0 − c| is within 1e-12 of the limits on both joints the output is c exactly. A non-bumpless switch (the node's own reset
    of the same law) has no offset, and neither has the run's first sample."""
    sc = load_scenario(None)
    step = ControllerStep(sc, nominal, torque_limits(nominal, 100.0), law=_Constant([0.1, -0.01]))
    enc = np.array([0.0, 0.3, -0.2])
    first = step(0.0, enc)
    np.testing.assert_array_equal(first.tau, [0.1, -0.01])            # start: no offset
    new = _Constant([-0.05, 0.02])
    step.switch(new)
    lam = math.exp(-sc.Ts / TRANSFER_S)
    out = np.array([step((n + 1) * sc.Ts, enc).tau for n in range(600)])
    n = np.arange(600)[:, None]
    expect = new.tau + lam ** n * (np.array([0.1, -0.01]) - new.tau)
    delta = np.abs(np.array([0.1, -0.01]) - new.tau)
    n_drop = next(k for k in range(1, 600) if np.all(lam ** k * delta <= 1e-12 * step.tau_max))
    assert 100 < n_drop < 600
    np.testing.assert_allclose(out[:n_drop], expect[:n_drop], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out[0], [0.1, -0.01])
    assert np.all(out[n_drop:] == new.tau)                               # glided out
    np.testing.assert_array_equal(new.resets[0], [0.1, -0.01])
    step.switch(new, bumpless=False)
    np.testing.assert_array_equal(step(7.0, enc).tau, new.tau)
    step.switch(_Constant([0.2, 0.0]))                                  # a glide under way ...
    step(7.01, enc)
    step.switch(new, bumpless=False)                                    # ... dropped by a fresh reset
    np.testing.assert_array_equal(step(7.02, enc).tau, new.tau)


@pytest.mark.slow
def test_hinf_to_explicit_smc_at_1khz_is_bumpless(nominal, tmp_path):
    """attitude_global_double at Ts = 1 ms with 0.0018° encoders: K22 (designed at 1 ms) for 6 s, then
    SMC-RSSI. The torque step at the switch is zero (the offset takes over τ0; before, 0.026 N m
    here and 0.055–0.062 N m in the graph, 10–24 % of the limits), and over the 100 samples after it
    no step is larger than the law's own largest between 7 and 8 s (times 1.5)."""
    from obm_control.apps import design
    from obm_control.laws import make_law
    from obm_control.laws.hinf import HinfLaw
    from obm_control.loop import log_from_record, new_record, prepare_run, run_samples
    design.run(only="K22", out=tmp_path, Ts=0.001)
    sc = load_scenario("attitude_global_double", controller="PID").replace(Ts=0.001, duration=8.0,
                                                                         encoder_resolution_deg=0.0018)
    run = prepare_run(sc, nominal, HinfLaw(tmp_path / "K22.json", nominal, Ts=0.001))
    rec = new_record(sc.n_steps)
    run.plant.warmup()
    k1 = 6000
    run_samples(run, rec, 0, k1)
    run.ctrl.switch(make_law("SMC-RSSI", sc.replace(controller={"name": "SMC-RSSI"}), nominal))
    run_samples(run, rec, k1, sc.n_steps + 1)
    d = np.abs(np.diff(log_from_record(rec)["tau"], axis=0))
    assert np.all(d[k1 - 1] < 1e-12), d[k1 - 1]
    own = d[k1 + 1000:k1 + 2000].max(axis=0)
    assert np.all(own > 0.01 * np.asarray(nominal.tau_max))           # the law does move
    assert np.all(d[k1:k1 + 100].max(axis=0) <= 1.5 * own), (d[k1:k1 + 100].max(axis=0), own)
