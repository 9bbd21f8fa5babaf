"""obm_plant.faults: the injected faults happen where and as often as configured, and are counted."""
import numpy as np

from obm_plant.faults import FaultConfig, FaultInjector


def test_windows_and_counts():
    f = FaultInjector(FaultConfig(gyro_dropout=(1.0, 1.5), gyro_nan=(2.0, 2.1), encoder_stuck=(3.0, 3.2),
                                  torque_spike=(4.0, 4.05), spike_torque=50.0))
    ts = np.arange(0, 501) * 0.01
    gyro = [f.gyro(t, 0.1) for t in ts]
    assert sum(g is None for g in gyro) == 50 and gyro[99] == 0.1 and gyro[100] is None and gyro[150] == 0.1
    assert sum(g is not None and np.isnan(g) for g in gyro) == 10
    enc = [f.encoder(t, np.array([t, 2 * t, 0.0])) for t in ts]
    assert np.all(enc[305] == [3.0, 6.0, 0.0]) and np.all(enc[320] == [3.2, 6.4, 0.0])   # held, then live again
    spikes = [f.effort(t, [0.01, -0.02]) for t in ts]
    assert sum(np.all(np.asarray(s) == 50.0) for s in spikes) == 5
    assert f.counts == {"commands_dropped": 0, "commands_duplicated": 0, "commands_delayed": 0, "torque_spikes": 5,
                        "gyro_dropped": 50, "gyro_nan": 10, "encoder_stuck_samples": 20}


def test_random_command_faults_follow_their_fractions():
    f = FaultInjector(FaultConfig(command_drop=0.1, command_duplicate=0.2, seed=4))
    actions = [f.command() for _ in range(20000)]
    drop, dup = actions.count("drop") / 2e4, actions.count("duplicate") / 2e4
    assert abs(drop - 0.1) < 0.01 and abs(dup - 0.9 * 0.2) < 0.01          # duplicate drawn after drop
    assert f.counts["commands_dropped"] == actions.count("drop")
    assert FaultInjector(FaultConfig(command_drop=0.1, seed=4)).command() == FaultInjector(
        FaultConfig(command_drop=0.1, seed=4)).command()                      # seeded: reproducible
    assert not FaultConfig().active and FaultConfig(gyro_nan=(1.0, 2.0)).active
