"""obm bench --quick --json: every key the benchmarks' docstrings promise is in the output and
is a finite number (or a dict of them), or null with its reason; a renamed key fails here, not in
``make bench``. No timing value is asserted: the performance goals live in the benchmarks."""
from __future__ import annotations

import ast
import importlib.util
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]
BENCH_DIR = ROOT / "ros2_ws" / "src" / "obm_control" / "obm_control" / "bench"
BENCHES = ("headless.py", "campaign.py", "estimation.py", "hinf.py", "mu.py", "ros.py", "smc.py", "live.py",
           "transport.py")
META = {"null_reasons", "bench_quick", "bench_section_wall_s", "bench_errors"}   # obm bench's own, not figures
BULLET = re.compile(r"^\* ``([A-Za-z][A-Za-z0-9_]*)``")
MISSING = re.compile(r"^cannot run here: module '([\w.]+)' is missing")


def documented(script: str) -> dict[str, str]:
    """{key: its bullet's text} of a benchmark module's docstring (read, not imported): each line
    ``* ``key``: ...`` and the indented lines after it."""
    doc = ast.get_docstring(ast.parse((BENCH_DIR / script).read_text()))
    keys, key = {}, None
    for line in (doc or "").splitlines():
        m = BULLET.match(line)
        if m:
            key = m.group(1)
            assert key not in keys, f"{script}: key {key} documented twice"
            keys[key] = line
        elif key and line.startswith(" ") and line.strip():
            keys[key] += " " + line.strip()
        else:
            key = None
    return keys


def promised() -> dict[str, str]:
    out = {}
    for script in BENCHES:
        keys = documented(script)
        assert keys, f"{script}: its docstring lists no keys"
        assert not set(keys) & set(out), f"{script}: keys documented in another script too: {set(keys) & set(out)}"
        out.update(keys)
    return out


def _finite(v) -> bool:
    if isinstance(v, dict):
        return bool(v) and all(_finite(x) for x in v.values())
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def problems(out: dict, keys: dict[str, str]) -> list[str]:
    """What is wrong with an obm bench JSON object against the documented ``keys`` ({key: bullet})."""
    bad = []
    reasons = out.get("null_reasons", {})
    for k, text in keys.items():
        if k not in out:
            bad.append(f"{k}: promised, missing")
        elif out[k] is None:
            why = reasons.get(k)
            m = MISSING.match(why or "")
            if not why:
                bad.append(f"{k}: null without a reason")
            elif m:           # "cannot run here": only if the module really is missing here
                if importlib.util.find_spec(m.group(1).split(".")[0]) is not None:
                    bad.append(f"{k}: null ({why}), but {m.group(1)} is importable")
            elif "null" not in text:
                bad.append(f"{k}: null ({why}); its docstring does not say it can be")
        elif not _finite(out[k]):
            bad.append(f"{k}: {out[k]!r} is not a finite number (or a dict of them)")
    bad += [f"{k}: printed, not in any docstring" for k in set(out) - set(keys) - META]
    bad += [f"null_reasons names {k}, which is not null" for k in reasons if out.get(k, None) is not None]
    return bad


def test_every_bench_script_documents_its_keys():
    from obm_control.bench import suite as bench
    from obm_control.bench import common, headless, smc
    assert sorted(p.name for p in BENCH_DIR.glob("*.py") if p.name not in ("__init__.py", "common.py", "suite.py")) \
        == sorted(BENCHES)
    assert {f"{m.rpartition('.')[2]}.py" for m in bench.SECTIONS.values()} == set(BENCHES)
    keys = promised()
    assert len(keys) >= 70
    # the key whose rename broke ``make bench`` (issue 18) and its ROS sibling
    assert {"smc_1khz_realtime_tick_lateness_us", "ros_realtime_tick_lateness_us"} <= set(keys)
    # the engines' figures: whole simulate() calls in fresh processes (min, median, max)
    assert {"headless_default_realtime_factor_compiled", "headless_default_cpu_realtime_factor_compiled",
            "headless_default_realtime_factor_python", "headless_compiled_first_call_s", "headless_compiled_compile_s",
            "smc_1khz_realtime_factor_compiled", "smc_1khz_cpu_realtime_factor_compiled",
            "smc_1khz_realtime_factor_python", "smc_1khz_compiled_first_call_s"} <= set(keys)
    for k in keys:
        if k.endswith(("_compiled", "_python", "_first_call_s")):
            assert "(dict: min, median, max)" in keys[k], k
    assert common.promised_keys(headless.__doc__) == list(documented("headless.py"))
    assert set(smc.ROS_KEYS) <= set(documented("smc.py"))


def test_a_section_that_cannot_run_here_gives_nulls_with_the_reason():
    from obm_control.bench import common, ros
    assert common.missing_module("json") is None
    reason = common.missing_module("json", "obm_no_such_module")
    assert reason == "cannot run here: module 'obm_no_such_module' is missing"
    keys = documented("ros.py")
    res = common.all_null(ros.__doc__, reason)
    assert set(res) - {"null_reasons"} == set(keys) and all(res[k] is None for k in keys)
    assert problems(res, keys) == []


def test_the_check_fails_a_renamed_or_broken_key():
    keys = {"a_s": "* ``a_s``: a", "b_us": "* ``b_us``: b (dict)", "c": "* ``c``: c; null when empty"}
    good = {"a_s": 1.5, "b_us": {"p50": 1, "p99": 2.0}, "c": None, "null_reasons": {"c": "empty"},
            "bench_quick": True}
    assert problems(good, keys) == []
    renamed = {**good, "a_ms": good["a_s"]}
    del renamed["a_s"]
    assert problems(renamed, keys) == ["a_s: promised, missing", "a_ms: printed, not in any docstring"]
    assert problems({**good, "a_s": float("nan")}, keys)
    assert problems({**good, "a_s": True}, keys)
    assert problems({**good, "b_us": {"p50": None}}, keys)
    assert problems({**good, "null_reasons": {}}, keys) == ["c: null without a reason"]
    assert problems({**good, "a_s": None, "null_reasons": {"a_s": "x", "c": "empty"}}, keys)
    here = {"a_s": None, "null_reasons": {"a_s": "cannot run here: module 'json' is missing", "c": "empty"}}
    assert problems({**good, **here}, keys) == ["a_s: null (cannot run here: module 'json' is missing), "
                                                "but json is importable"]


@pytest.fixture(scope="module")
def quick_bench():
    domain = reserve("test_bench")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.run([sys.executable, "-m", "obm_control.bench.suite", "--quick", "--json"], capture_output=True,
                       text=True, env=env, cwd=ROOT, timeout=540)
    return p


def test_quick_bench_prints_every_promised_key(quick_bench):
    p = quick_bench
    assert p.returncode == 0, p.stderr[-4000:]
    out = json.loads(p.stdout)
    assert "bench_errors" not in out, out["bench_errors"]
    assert out["bench_quick"] is True
    assert problems(out, promised()) == []


def test_live_bench_bare_subscriber_control():
    """``--subscriber bare``: the control (a process that only subscribes) runs the same alternating
    realtime pair; the live server's and clients' figures are null with the control's reason, a topic
    the live server does not carry is refused in one line, and the control fails the run if it heard
    nothing (checked in the bench itself)."""
    domain = reserve("test_bench_bare")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmd = [sys.executable, "-m", "obm_control.bench.live", "--quick", "--json", "--subscriber", "bare"]
    bad = subprocess.run(cmd + ["--topics", "/obm/nope"], capture_output=True, text=True, env=env, cwd=ROOT,
                         timeout=60)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0, bad.stderr
    assert "--topics /obm/nope: not the live server's" in bad.stderr
    p = subprocess.run(cmd + ["--topics", "/obm/ground_truth,/diagnostics"], capture_output=True, text=True,
                       env=env, cwd=ROOT, timeout=240)
    assert p.returncode == 0, p.stderr[-4000:]
    out = json.loads(p.stdout)
    assert out["live_clients"] == 0 and out["live_repeats"] == 1
    nulls = {"live_server_cpu_pct", "live_server_cpu_over_rig_pct", "live_client_rate_hz", "live_client_cpu_pct",
             "live_client_samples_fraction"}
    assert {k for k, v in out.items() if v is None} == nulls
    assert all("bare-subscriber control" in out["null_reasons"][k] for k in nulls)
    assert problems(out, documented("live.py")) == []
    assert 0 < out["live_latency_p99_us_with"]["median"] < 1e6


def test_pooled_p99_overhead_against_closed_forms():
    """The live bench's pooled p99: of every run's samples together (two runs 1..1000 and 1001..2000
    pool to 1..2000, whose p99 by linear interpolation is 1 + 0.99 * 1999); a uniform 10 % slow-down
    of every sample is +10 %, with a zero-width interval when an arm's runs are alike; an arm whose runs are 1.0x and 1.2x the other's
    lies, with every bootstrap draw, between 0 and +20 %."""
    import numpy as np

    from obm_control.bench.live import pooled_p99_overhead
    a, b = np.arange(1.0, 1001.0), np.arange(1001.0, 2001.0)
    r = pooled_p99_overhead([a, b], [1.1 * a, 1.1 * b])
    assert r["without"] == pytest.approx(1.0 + 0.99 * 1999.0, rel=1e-12)
    assert r["with"] == pytest.approx(1.1 * (1.0 + 0.99 * 1999.0), rel=1e-12)
    assert r["overhead_pct"] == pytest.approx(10.0, rel=1e-9)
    r = pooled_p99_overhead([a, a], [1.1 * a, 1.1 * a])          # identical runs: every draw is the estimate
    assert r["ci90_pct"]["lo"] == pytest.approx(10.0, rel=1e-9) and r["ci90_pct"]["hi"] == pytest.approx(10.0, rel=1e-9)
    r = pooled_p99_overhead([a, a], [a, 1.2 * a])
    lo, hi = r["ci90_pct"]["lo"], r["ci90_pct"]["hi"]
    assert -1e-9 <= lo <= r["overhead_pct"] <= hi <= 20.0 + 1e-9 and lo < hi
    assert pooled_p99_overhead([a], []) is None and pooled_p99_overhead([np.zeros(0)], [a]) is None


def test_paired_interval_keeps_the_hosts_drift_out_of_the_ratio():
    """Alternations on a host whose speed drifts: run i of both arms scaled by the same s_i (0.5x..3x), the
    runs with exactly 1.07x those without. Resampling the alternations gives +7 % in every draw (the
    pooled p99 of runs all scaled by 1.07 is 1.07x); resampling each arm on its own mixes slow and fast
    runs across the arms and gives an interval far wider than the 10 % target can be read against."""
    import numpy as np

    from obm_control.bench.live import pooled_p99_overhead
    base = np.arange(1.0, 1001.0)
    scales = [0.5, 3.0, 1.0, 2.0, 0.7, 1.5, 2.5, 0.9]
    without = [s * base for s in scales]
    r = pooled_p99_overhead(without, [1.07 * w for w in without])
    assert r["overhead_pct"] == pytest.approx(7.0, rel=1e-9)
    assert r["ci90_paired_pct"]["lo"] == pytest.approx(7.0, rel=1e-9)
    assert r["ci90_paired_pct"]["hi"] == pytest.approx(7.0, rel=1e-9)
    assert r["ci90_pct"]["hi"] - r["ci90_pct"]["lo"] > 50.0
    assert "ci90_paired_pct" not in pooled_p99_overhead(without, without[:3])    # unequal arms: no pairs


def test_latency_files_pool_the_alternations_of_several_bench_processes(tmp_path):
    """``--latencies`` files of two bench processes pool to the statistic of all their runs together: the
    first process's pairs 1.07x, the second's on a host 3x slower 1.02x, 4 pairs each. Pooled, the p99
    of the runs with is exactly the interpolated p99 of the eight runs' samples together; the paired
    interval lies between the two processes' own overheads (every draw is a mix of their pairs); files
    whose arms differ in run count are refused."""
    import numpy as np

    from obm_control.bench.live import pool_files, save_latencies
    base = np.arange(1.0, 1001.0)
    fast, slow = [s * base for s in (1.0, 1.1, 0.9, 1.2)], [3.0 * s * base for s in (1.0, 1.1, 0.9, 1.2)]
    save_latencies(tmp_path / "a.npz", fast, [1.07 * w for w in fast])
    save_latencies(tmp_path / "b.npz", slow, [1.02 * w for w in slow])
    r = pool_files([tmp_path / "a.npz", tmp_path / "b.npz"])
    assert r["runs"] == 8
    together = np.concatenate([1.07 * w for w in fast] + [1.02 * w for w in slow])
    assert r["with"] == pytest.approx(np.percentile(together, 99), rel=1e-12)
    assert 2.0 - 1e-9 <= r["ci90_paired_pct"]["lo"] <= r["ci90_paired_pct"]["hi"] <= 7.0 + 1e-9
    save_latencies(tmp_path / "c.npz", fast, fast[:2])
    with pytest.raises(ValueError, match="different run counts"):
        pool_files([tmp_path / "c.npz"])
