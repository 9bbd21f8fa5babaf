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


def test_the_block_counts_find_the_same_bin_as_the_whole_histogram():
    """The running percentile is searched in the block counts, then in one block's bins: the bin it
    finds is the one np.searchsorted finds on the cumulative sum of all bins, for ranks that fall on
    a block's first and last bins, in an empty block's neighbour, and in the last bin."""
    from obm_plant.timing import BLOCK, HISTOGRAM_BINS, TimingStats
    edges = [BLOCK - 0.5, BLOCK + 0.0, BLOCK + 0.5, 2 * BLOCK - 0.5, 7 * BLOCK + 0.2, HISTOGRAM_BINS + 10.0, 0.0]
    rng = np.random.default_rng(11)
    for trial in range(40):
        v = rng.choice(edges, size=int(rng.integers(1, 60)))
        s = TimingStats(len(v), bin_us=1.0)
        for x in v:
            s.add(float(x))
        cdf = np.cumsum(s._hist)
        run = s.summary(exact=False)
        for name, q in (("p50", 0.5), ("p99", 0.99)):
            rank = int(np.floor(q * (len(v) - 1)))
            i = int(np.searchsorted(cdf, rank + 1))
            assert run[name] == ((i + 0.5) if i < HISTOGRAM_BINS - 1 else i), (trial, name, sorted(v))
            assert abs(run[name] - np.percentile(v, 100 * q, method="lower")) <= 0.5 or i == HISTOGRAM_BINS - 1
