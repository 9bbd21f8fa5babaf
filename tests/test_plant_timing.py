"""obm_plant.timing: the plant's timing statistics."""
import numpy as np


def test_the_running_summary_is_the_histograms_and_the_final_one_exact():
    """obm_plant.timing.TimingStats: with 1 µs bins the running p50 / p99 lie within half a bin of
    np.percentile's lower value (a heavy-tailed sample with values beyond the histogram's last bin),
    the max and n are exact, and the exact summary is np.percentile's."""
    from obm_plant.timing import HISTOGRAM_BINS, TimingStats
    rng = np.random.default_rng(3)
    v = np.concatenate([rng.lognormal(5.0, 0.6, 5000), [HISTOGRAM_BINS + 5000.0, 0.0]])
    rng.shuffle(v)
    s = TimingStats(len(v), bin_us=1.0)
    for x in v:
        s.add(float(x))
    run, exact = s.summary(exact=False), s.summary()
    for name, q in (("p50", 50), ("p99", 99)):
        assert abs(run[name] - np.percentile(v, q, method="lower")) <= 0.5
        assert exact[name] == np.percentile(v, q)
    assert run["max"] == exact["max"] == v.max() and run["n"] == exact["n"] == len(v)
    top = TimingStats(10, bin_us=1.0)
    for _ in range(10):
        top.add(HISTOGRAM_BINS * 3.0)
    assert top.summary(exact=False)["p99"] == HISTOGRAM_BINS - 1      # the last bin reads as its lower edge
