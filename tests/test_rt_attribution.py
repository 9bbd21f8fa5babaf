"""obm rt attribution: an overrun is the host's when the bare-loop probe stalled at the same moment;
obm host jitter: the probe's own accounting."""
import numpy as np

from obm_control.apps import host_jitter, rt_attribution

TS = 0.01


def test_overruns_overlapping_a_probe_stall_are_the_hosts():
    # plant wake-ups: (time [s], lateness [us]); 25 ms late -> 2 skipped instants, 12 ms -> 1, 4 ms -> 0
    trace = np.array([[10.000, 200.0], [10.025, 25_000.0], [20.012, 12_000.0], [30.004, 4_000.0],
                      [40.031, 31_000.0]])
    probe = [[10.020, 18_000.0],      # stalled 10.002..10.020: overlaps the rig's 10.000..10.025
             [20.500, 9_000.0],       # a stall, but not while the rig was late at 20.000..20.012
             [40.010, 3_000.0]]       # overlaps 40.000..40.031 but below HOST_STALL: not counted
    a = rt_attribution.attribute(trace, probe, TS)
    assert a == {"overruns_in_trace": 2 + 1 + 3, "overruns_host": 2, "overruns_rig": 1 + 3}


def test_no_probe_stalls_means_every_overrun_is_the_rigs():
    trace = np.array([[1.0, 15_000.0], [2.0, 35_000.0]])
    assert rt_attribution.attribute(trace, [], TS) == {"overruns_in_trace": 4, "overruns_host": 0, "overruns_rig": 4}


def test_probe_counts_agree_with_its_list():
    r = host_jitter.probe(0.3, period=TS)
    assert r["wakeups"] == 30 and r["lateness_us"]["max"] >= r["lateness_us"]["p99"] >= r["lateness_us"]["p50"] >= 0
    assert r["stalls"] == sum(1 for _, x in r["late"] if x >= TS * 1e6)
    assert all(x > host_jitter.LATE * 1e6 for _, x in r["late"])


def test_at_1khz_a_wake_up_late_by_more_than_a_period_skipped_samples():
    """The attribution takes the run's own Ts: at 1 kHz a wake-up 1.7 ms late skipped one instant
    and 2.5 ms late two (with Ts = 10 ms neither would count: what the rig's 1 kHz runs were once
    attributed with)."""
    trace = np.array([[1.0, 1_700.0], [2.0, 2_500.0], [3.0, 400.0]])
    assert rt_attribution.attribute(trace, [], 0.001) == {"overruns_in_trace": 3, "overruns_host": 0, "overruns_rig": 3}
    assert rt_attribution.attribute(trace, [], TS)["overruns_in_trace"] == 0



def test_at_1khz_a_stall_of_two_periods_is_the_hosts_and_the_probe_ticks_at_the_rigs_period():
    """With ``stall`` = Ts = 1 ms a probe wake-up 2 ms late during the rig's late interval is the host's
    (below the 100 Hz threshold of 5 ms it would not be); the probe's period comes from the rig's
    ``--sampling-period`` (default 10 ms)."""
    trace = np.array([[5.0030, 2_500.0]])             # late 5.0005..5.0030: 2 instants skipped
    probe = [[5.0025, 2_000.0]]                        # the bare loop stalled 5.0005..5.0025
    assert rt_attribution.attribute(trace, probe, 0.001, stall=0.001)["overruns_host"] == 2
    assert rt_attribution.attribute(trace, probe, 0.001)["overruns_host"] == 0
    assert rt_attribution._sampling_period(["--controller", "PID", "--sampling-period", "0.001"]) == 0.001
    assert rt_attribution._sampling_period(["--sampling-period=0.002"]) == 0.002
    assert rt_attribution._sampling_period(["--layout", "multi-process"]) == 0.01


def test_the_probe_period_is_the_scenario_the_rig_runs(tmp_path):
    """The probe ticks at the Ts the rig's arguments give it: the flag, else the scenario file's."""
    import yaml

    from obm_control.apps.rt_attribution import _sampling_period
    from obm_plant.scenario import load_scenario
    assert _sampling_period([]) == load_scenario(None).Ts == 0.01
    assert _sampling_period(["--sampling-period", "0.001", "--controller", "SMC-RSSI"]) == 0.001
    path = tmp_path / "fast.yaml"
    path.write_text(yaml.safe_dump({**load_scenario(None).to_dict(), "Ts": 0.002}))
    assert _sampling_period([str(path), "--layout", "multi-process"]) == 0.002


def test_the_probes_of_every_cpu_are_merged_and_a_stall_of_either_is_the_hosts():
    """One probe per CPU (``host_jitter --cpu``): a stall that only the probe of the other CPU saw
    makes the overlapping overrun the host's; the merged list is in time order, the stalls summed."""
    cpu0 = {"cpu": 0, "late": [[3.5, 1_500.0]], "stalls": 0, "sched_fifo": True,
            "lateness_us": {"p50": 30.0, "p99": 90.0, "max": 1_500.0}}
    cpu1 = {"cpu": 1, "late": [[1.0205, 20_000.0], [2.0, 1_200.0]], "stalls": 1, "sched_fifo": True,
            "lateness_us": {"p50": 31.0, "p99": 95.0, "max": 20_000.0}}
    p = rt_attribution.merge_probes([cpu0, cpu1])
    assert [t for t, _ in p["late"]] == [1.0205, 2.0, 3.5]
    assert p["stalls"] == 1 and p["stalls_per_cpu"] == {"0": 0, "1": 1} and p["lateness_us"]["max"] == 20_000.0
    trace = np.array([[1.025, 25_000.0]])             # late 1.000..1.025: 2 instants
    assert rt_attribution.attribute(trace, cpu0["late"], TS)["overruns_host"] == 0
    assert rt_attribution.attribute(trace, p["late"], TS)["overruns_host"] == 2
    assert not rt_attribution.merge_probes([cpu0, {**cpu1, "sched_fifo": False}])["sched_fifo"]


def test_the_probe_stays_on_the_cpu_it_is_given():
    import json
    import os
    import subprocess
    import sys

    import pytest

    from obm_msgs_py.errors import UsageError
    cpu = max(os.sched_getaffinity(0))
    out = subprocess.run([sys.executable, "-c", "import json, os; from obm_control.apps import host_jitter; "
                          f"r = host_jitter.run(duration=0.05, period=0.01, cpu={cpu}); "
                          "print(json.dumps([r['cpu'], sorted(os.sched_getaffinity(0))]))"],
                         capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == [cpu, [cpu]]
    with pytest.raises(UsageError, match="--cpu 4096: allowed: "):
        host_jitter.run(duration=0.05, period=0.01, cpu=4096)
