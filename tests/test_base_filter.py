"""The controller's filter of the base encoder reading (``obm_control.base_filter``, scenario key
``base_filter``): its frequency and error on a quantised sinusoid against the quantiser's closed form, its
guard on motions the one-resonator model does not fit, the scenario key, and what it does to the 10 ms
implicit SMC on the global problems (docs/smc.md)."""
import math

import numpy as np
import pytest

from obm_control.base_filter import BaseFilter
from obm_control.controller import ControllerStep
from obm_control.ensemble import EnsembleSpec, member_scenarios
from obm_control.runner import EngineError, simulate
from obm_plant.base_motion import make_base_motion
from obm_plant.params import load_rig_params
from obm_plant.scenario import ScenarioError, load_scenario

RES, TS = math.radians(0.18), 0.01


def _filtered(qb, res=RES):
    f = BaseFilter(TS, res)
    y = res * np.round(qb / res) if res > 0.0 else np.asarray(qb, dtype=float)
    return y, np.array([f(v) for v in y]), f


def _band_rms(x, lo, hi):
    """rms of ``x`` in the band [lo, hi] Hz (one-sided periodogram, Parseval)."""
    X = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(len(x), TS)
    m = (f >= lo) & (f <= hi)
    return math.sqrt(2.0 * np.sum(np.abs(X[m]) ** 2)) / len(x)


def test_on_a_quantised_sinusoid_it_finds_the_frequency_and_removes_the_white_quantisation_error():
    """10° at 1 Hz read at 0.18° every 10 ms (3.5 counts a sample: the error is white, res²/12 spread evenly
    over 0–50 Hz, checked against that closed form): after 8 s the tracked frequency is 2π within 0.5 % and
    the filter is engaged; its error above 10 Hz is below a third of the reading's, the backward difference
    of its output (the references' q̇b) errs by less than a quarter as much, and in 3–10 Hz it is no worse."""
    t = np.arange(0.0, 20.0, TS)
    qb = math.radians(10.0) * np.sin(2.0 * math.pi * t + 0.3)
    y, out, f = _filtered(qb)
    assert f.omega == pytest.approx(2.0 * math.pi, rel=5e-3)
    assert f.engaged
    late = t >= 8.0
    for lo, hi in ((3.0, 10.0), (10.0, 50.0)):
        closed_form = math.sqrt(RES ** 2 / 12.0 * (hi - lo) / 50.0)
        assert _band_rms((y - qb)[late], lo, hi) == pytest.approx(closed_form, rel=0.25)
    assert _band_rms((out - qb)[late], 10.0, 50.0) < _band_rms((y - qb)[late], 10.0, 50.0) / 3.0
    assert _band_rms((out - qb)[late], 3.0, 10.0) < _band_rms((y - qb)[late], 3.0, 10.0)
    rate_err = lambda s: np.sqrt(np.mean((np.diff(s - qb) / TS)[late[1:]] ** 2))     # noqa: E731
    assert rate_err(out) < rate_err(y) / 4.0


@pytest.mark.parametrize("model", ["double", "bretschneider"])
def test_a_motion_the_model_does_not_fit_gets_the_reading_as_it_is(model):
    """The scenarios' double and Bretschneider bases over their 20 s: the normalised innovation's mean
    leaves the consistent level at the onset and the guard hands back the raw reading; from 8 s on every
    sample is the reading. (Over 60 s some Bretschneider seeds pass for one sinusoid for a while and the
    guard engages; docs/smc.md.)"""
    bm = make_base_motion(model, onset=4.0, seed=0)
    t = np.arange(0.0, 20.0, TS)
    qb = np.array([bm.profile(tt)[0] for tt in t])
    y, out, f = _filtered(qb)
    late = t >= 8.0
    np.testing.assert_array_equal(out[late], y[late])
    assert not f.engaged and f.nis_mean > f.nis_on


def test_a_broadband_sea_that_passes_the_innovation_test_for_a_while_is_caught_by_the_frequencys_spread():
    """Bretschneider bases of ten seeds over 60 s: in five of them the innovation's mean falls under the
    engage level for seconds (a narrow band looks like a line), and with that test alone the filter would
    engage; the tracked frequency wanders there, so the guard stays off and every sample after 8 s is the
    reading."""
    import obm_control.base_filter as bf
    t = np.arange(0.0, 60.0, TS)
    fooled = 0
    for seed in range(10):
        bm = make_base_motion("bretschneider", onset=4.0, seed=seed)
        qb = np.array([bm.profile(tt)[0] for tt in t])
        f = BaseFilter(TS, RES)
        y = RES * np.round(qb / RES)
        out, nis = [], []
        for v in y:
            out.append(f(v))
            nis.append(f.nis_mean)
        late = t >= 8.0
        np.testing.assert_array_equal(np.array(out)[late], y[late])
        fooled += bool(np.any(np.array(nis)[late] < bf.NIS_ON))
    assert fooled >= 4


def test_an_exact_reading_and_the_base_at_rest_pass_through():
    t = np.arange(0.0, 5.0, TS)
    qb = math.radians(10.0) * np.sin(2.0 * math.pi * t)
    _, out, _ = _filtered(qb, res=0.0)
    np.testing.assert_array_equal(out, qb)
    still = np.full(300, math.radians(1.0))
    y, out, _ = _filtered(still)
    np.testing.assert_allclose(out, y, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="nis_on"):
        BaseFilter(TS, RES, nis_on=10.0, nis_off=5.0)


def test_the_scenario_key_is_read_recorded_refused_by_the_compiled_engine_and_off_by_default():
    base = load_scenario("attitude_global_single")
    assert base.base_filter == {} and "base_filter" not in base.to_dict()
    assert ControllerStep(base, load_rig_params(), (1.0, 1.0)).base_filter is None
    d = base.to_dict()
    d["base_filter"] = {"model": "resonator"}
    sc = load_scenario(d)
    assert sc.base_filter == {"model": "resonator"}
    assert load_scenario(sc.to_dict()).to_dict() == sc.to_dict()
    assert isinstance(ControllerStep(sc, load_rig_params(), (1.0, 1.0)).base_filter, BaseFilter)
    with pytest.raises(EngineError, match="base_filter"):
        simulate(scenario=sc.replace(duration=0.05), engine="compiled")
    d["base_filter"] = {"model": "kalman"}
    with pytest.raises(ScenarioError):
        load_scenario(d)


def test_the_filter_takes_the_base_quantum_out_of_the_implicit_laws_global_references():
    """attitude_global single, SMC-RSSI-implicit at 10 ms, 5× limits (docs/smc.md): the base reading is a
    third of the law's error (exact base 0.169° against 0.247°). Ensemble medians of 16: the filtered reading
    cuts the error by at least 10 % (measured: 20 %); attitude_local, whose references do not read the base,
    moves by < 5 %."""
    def median(name, bf):
        sc = load_scenario(name, controller="SMC-RSSI-implicit", torque_limit_scale=5.0)
        if bf:
            sc = sc.replace(base_filter={"model": "resonator"})
        return float(np.median([simulate(scenario=m).metrics["rmse"]
                                for m in member_scenarios(sc, EnsembleSpec(n=16))]))
    raw, filt = median("attitude_global_single", False), median("attitude_global_single", True)
    assert filt < 0.9 * raw
    local_raw, local_filt = median("attitude_local_single", False), median("attitude_local_single", True)
    assert local_filt == pytest.approx(local_raw, rel=0.05)


def test_the_run_verbs_take_base_filter_and_the_rig_writes_it_into_the_nodes_scenario(tmp_path):
    import argparse

    import yaml

    from obm_control.apps import flags
    from obm_control.apps.rig import scenario_with_overrides
    from obm_control.apps.simulate import format_text, run
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?")
    flags.add_scenario_overrides(ap, rig_profile=True)
    sc = flags.load_scenario_from_args(ap.parse_args(["attitude_global_single", "--base-filter", "resonator"]))
    assert sc.base_filter == {"model": "resonator"}
    assert "base reading filtered (resonator)" in format_text(sc, run(scenario=sc.replace(duration=0.5)))
    filtered = tmp_path / "filtered.yaml"
    filtered.write_text(yaml.safe_dump(sc.to_dict()))
    off = flags.load_scenario_from_args(ap.parse_args([str(filtered), "--base-filter", "none"]))
    assert off.base_filter == {} and "base_filter" not in off.to_dict()
    assert flags.load_scenario_from_args(ap.parse_args([str(filtered)])).base_filter == {"model": "resonator"}
    with pytest.raises(SystemExit):
        ap.parse_args(["--base-filter", "kalman"])
    path, tmp = scenario_with_overrides("attitude_global_single", base_filter="resonator")
    try:
        assert yaml.safe_load(open(path))["base_filter"] == {"model": "resonator"}
    finally:
        tmp.unlink()

