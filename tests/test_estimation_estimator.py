"""The streaming estimator (obm_estimation.estimator / .config): start-up, bad input, factory."""
import numpy as np
import pytest

from obm_estimation import STATUSES, EstimatorConfig, make_estimator

DT = 0.1


def _sine(K, w=2.3, amp=0.4, sigma=0.05, seed=0):
    t = np.arange(K) * DT
    return amp * np.cos(w * t) + sigma * np.random.default_rng(seed).standard_normal(K), t


def test_push_equals_run_and_startup_is_raw_integral():
    y, t = _sine(400)
    e1, e2 = make_estimator({}, DT), make_estimator({}, DT)
    rec = e1.run(y)
    outs = [e2.push(v) for v in y]
    np.testing.assert_array_equal(rec["qb"], [o.qb for o in outs])
    np.testing.assert_array_equal(rec["selected_mask"], [o.selected_mask for o in outs])
    # start-up (before the first full window of 112 samples): trapezoidal raw integral, raw rate
    I = np.concatenate(([0.0], np.cumsum(0.5 * DT * (y[1:] + y[:-1]))))
    assert all(o.status == "startup" for o in outs[:112]) and outs[112].status != "startup"
    np.testing.assert_allclose([o.qb for o in outs[:112]], I[:112], atol=1e-12)
    np.testing.assert_allclose([o.dqb for o in outs[:112]], y[:112])
    assert outs[112].n_models == 1 and outs[112].status == "warmup"
    assert outs[300].status == "ok" and outs[300].selected and outs[300].t == pytest.approx(30.0)
    # after warm-up the angle of amp/w·sin(w t) is tracked
    q = 0.4 / 2.3 * np.sin(2.3 * t)
    assert np.sqrt(np.mean((rec["qb"][200:] - q[200:]) ** 2)) < 0.15 * 0.4 / 2.3


def test_nan_samples_are_skipped_counted_and_harmless():
    y, _ = _sine(600, seed=1)
    bad = y.copy()
    idx = [5, 150, 151, 333, 420]
    bad[idx] = [np.nan, np.inf, -np.inf, np.nan, np.nan]
    e = make_estimator({}, DT)
    outs = [e.push(v) for v in bad]
    assert outs[-1].n_skipped == 5
    assert outs[150].status == "skipped-sample"
    assert all(np.isfinite(o.qb) and np.isfinite(o.dqb) for o in outs)
    assert np.all(np.isfinite(e.bank.x)) and np.all(np.isfinite(e.bank.P))
    ref = make_estimator({}, DT).run(y)["qb"]
    assert np.max(np.abs(np.array([o.qb for o in outs])[450:] - ref[450:])) < 0.02


def test_base_at_rest_keeps_model_and_says_so():
    y, _ = _sine(800, seed=2)
    y[336:] = 0.05 * np.random.default_rng(9).standard_normal(800 - 336)     # base stops at t = 33.6 s
    e = make_estimator({}, DT)
    outs = [e.push(v) for v in y]
    # rebuilds after 112, 336, 560, 784 samples; window 448…559 is noise only
    assert outs[559].status != "kept-model" and outs[560].status == "kept-model" and outs[560].kept_model
    assert outs[560].n_models == outs[559].n_models == 2
    w_before = e.model.w.copy()
    assert outs[-1].kept_model and np.all(e.model.w == w_before)
    # a base that never moves: no model at all
    e0 = make_estimator({}, DT)
    o = [e0.push(v) for v in np.zeros(400)][-1]
    assert o.status == "no-model" and o.n_models == 0 and o.qb == 0.0


def test_broken_filter_is_dropped_and_reported():
    y, _ = _sine(400, seed=3)
    e = make_estimator({}, DT)
    for v in y[:200]:
        e.push(v)
    e.bank.P[3] = np.nan
    o = e.push(y[200])
    assert o.n_dropped == 1 and o.dropped_mask == 1 << 3 and 3 not in o.selected
    outs = [e.push(v) for v in y[201:]]
    assert all(np.isfinite(p.qb) for p in outs)
    assert outs[-1].dropped_mask == 0 and outs[-1].n_dropped == 1    # restored at the rebuild (336)
    e.bank.P[:] = np.nan
    o = e.push(0.1)
    assert o.status == "all-dropped" and o.n_dropped == 12 and np.isfinite(o.qb)


def test_factory_validation_and_defaults():
    cfg = EstimatorConfig.from_dict(None)
    assert (cfg.t_fft, cfg.dt_fft, cfg.n_modes, cfg.n_hinf) == (11.2, 22.4, 5, 10)    # Table 7.3
    with pytest.raises(ValueError, match=r"unknown key 'tfft'.*allowed keys: t_fft, dt_fft"):
        make_estimator({"tfft": 3.0}, DT)
    with pytest.raises(ValueError, match="n_modes"):
        make_estimator({"n_modes": 0}, DT)
    with pytest.raises(ValueError, match="t_fft"):
        make_estimator({"t_fft": -1.0}, DT)
    with pytest.raises(ValueError, match="samples"):
        make_estimator({"t_fft": 0.5}, DT)
    e = make_estimator({"n_hinf": 4, "n_modes": 3}, 0.01)
    assert e.n_filters == 5 and e.Nw == 1120 and e.M == 2240
    assert set(STATUSES) >= {"startup", "ok", "kept-model", "skipped-sample", "all-dropped"}


def test_storage_is_fixed_size():
    """No growing arrays: every array attribute keeps its shape over a long run."""
    e = make_estimator({}, DT)

    def shapes():
        objs = [e, e.bank, e.combiner, e.integrator]
        return {(id(o), k): v.shape for o in objs for k, v in vars(o).items() if isinstance(v, np.ndarray)}

    y, _ = _sine(3000, seed=4)
    e.push(y[0])
    s0 = shapes()
    for v in y[1:]:
        e.push(v)
    assert shapes() == s0
    e.reset()
    assert e.push(0.0).status == "startup" and e.n_skipped == 0


def test_compensation_fade_in_avoids_the_switch_on_step():
    y, _ = _sine(500, seed=5)
    y += 0.05                                    # a bias: the start-up integral drifts
    r0 = make_estimator({}, DT).run(y)
    e = make_estimator({"comp_fade_s": 3.0}, DT)
    r1 = e.run(y)
    k = e.comp_start
    step0, step1 = abs(r0["qb"][k] - r0["qb"][k - 1]), abs(r1["qb"][k] - r1["qb"][k - 1])
    assert step1 < 0.1 * step0
    n_fade = 30
    np.testing.assert_allclose(r1["qb"][k + n_fade:], r0["qb"][k + n_fade:], atol=1e-12)   # identical after
    with pytest.raises(ValueError, match="comp_fade_s"):
        make_estimator({"comp_fade_s": -1.0}, DT)
