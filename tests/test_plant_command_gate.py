"""obm_plant.command_gate.CommandGate against an independent statement of its rule: a command is
rejected when it is not two numbers (wrong length) or not finite, otherwise clipped to ±tau_max
(np.clip) and counted as saturated when any torque was beyond its limit."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from obm_plant.command_gate import CommandGate

TAU_MAX = np.array([0.8, 0.3])
finite = st.floats(-5, 5, allow_nan=False)
torque = st.one_of(finite, st.sampled_from([math.inf, -math.inf, math.nan, 0.8, -0.3, -0.0]))
efforts = st.one_of(st.lists(torque, min_size=0, max_size=4), st.tuples(torque, torque),
                    st.tuples(torque, torque).map(np.array), st.just(None), st.just([[0.1, 0.2]]),
                    st.just("ab"))


@settings(max_examples=400, deadline=None)
@given(st.lists(efforts, min_size=1, max_size=12))
def test_the_gate_follows_its_rule(commands):
    gate = CommandGate(TAU_MAX)
    expect = {"commands_accepted": 0, "commands_rejected_nonfinite": 0, "commands_rejected_length": 0,
              "commands_saturated": 0}
    for effort in commands:
        got = gate.check(effort)
        try:
            a = np.asarray(effort, dtype=float)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (2,):
            expect["commands_rejected_length"] += 1
            assert got is None
        elif not np.all(np.isfinite(a)):
            expect["commands_rejected_nonfinite"] += 1
            assert got is None
        else:
            expect["commands_accepted"] += 1
            expect["commands_saturated"] += bool(np.any(np.abs(a) > TAU_MAX))
            assert isinstance(got, np.ndarray) and got.shape == (2,)
            assert np.array_equal(got, np.clip(a, -TAU_MAX, TAU_MAX))
        assert gate.counters() == expect
