"""obm_control.batch: forked workers (after obm_control.warmup.warm_up) give the serial results."""
from obm_control.batch import run_batch
from obm_plant.scenario import load_scenario


def test_batch_equals_serial():
    scs = [load_scenario("attitude_local_double", duration=2.0),
           load_scenario("attitude_global_single", controller="K22", duration=2.0)]
    par, ser = run_batch(scs, processes=2), run_batch(scs, processes=1)
    for a, b in zip(par, ser):
        for k in ("rmse", "peak_torque", "saturated_fraction"):
            assert a[k] == b[k], k
