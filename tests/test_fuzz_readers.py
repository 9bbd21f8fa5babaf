"""Every reader of a user file against truncated and bit-flipped inputs (hypothesis): the result is
either one clean error (the reader's own exception class, one line) or a correct result (a
validated object; for bags, only messages that are in the original file, with their bytes)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from obm_control.design.designfile import ControllerDesign, DesignFileError, load_design
from obm_control.node_params import check_parameter_file
from obm_msgs_py.bag import BagFileError, BagReader
from obm_msgs_py.nodeutil import ParameterFileError
from obm_plant.scenario import Scenario, ScenarioError, load_scenario
from rosdomain import reserve

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@st.composite
def damaged(draw, data: bytes):
    """A truncated copy, or a copy with 1..8 flipped bits, of ``data``."""
    if draw(st.booleans()):
        return data[:draw(st.integers(0, len(data) - 1))]
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 8))):
        out[draw(st.integers(0, len(out) - 1))] ^= 1 << draw(st.integers(0, 7))
    return bytes(out)


def _one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text and "\n" not in text and "Traceback" not in text, text


SCENARIO = (ROOT / "config/scenarios/default.yaml").read_bytes()
PARAMS = (ROOT / "config/nodes/rig.yaml").read_bytes()
DESIGN = (ROOT / "config/controllers/K11.json").read_bytes()


@SETTINGS
@given(damaged(SCENARIO))
def test_scenario_reader(tmp_path, blob):
    f = tmp_path / "s.yaml"
    f.write_bytes(blob)
    try:
        sc = load_scenario(f)
    except ScenarioError as exc:
        _one_line(exc)
    else:
        assert isinstance(sc, Scenario) and sc.Ts <= sc.duration and 0 <= sc.payload_width_mm <= 10


@SETTINGS
@given(damaged(PARAMS))
def test_parameter_file_reader(tmp_path, blob):
    f = tmp_path / "p.yaml"
    f.write_bytes(blob)
    try:
        data = check_parameter_file(f)
    except ParameterFileError as exc:
        _one_line(exc)
    else:
        assert isinstance(data, dict)


@SETTINGS
@given(damaged(DESIGN))
def test_design_file_reader(tmp_path, blob):
    f = tmp_path / "K11.json"
    f.write_bytes(blob)
    try:
        d = load_design(f)
    except DesignFileError as exc:
        _one_line(exc)
    else:
        assert isinstance(d, ControllerDesign) and d.Ad.shape == (d.order, d.order)


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    from obm_control.graph import run_graph
    path = tmp_path_factory.mktemp("fuzz") / "run.mcap"
    run_graph(duration=1.0, bag=str(path), domain_id=reserve("test_fuzz_readers"), command_timeout=5.0)
    with BagReader(path) as r:
        original = {(m.topic, m.log_time_ns, m.data) for m in r.messages(decode=False)}
    return path.read_bytes(), original


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_bag_reader_and_run_log(tmp_path, run_bag, data):
    from obm_control.baglog import read_run
    blob, original = run_bag
    f = tmp_path / "b.mcap"
    f.write_bytes(data.draw(damaged(blob)))
    try:
        with BagReader(f) as r:
            got = [(m.topic, m.log_time_ns, m.data) for m in r.messages()]
        assert set(got) <= original                      # nothing invented, bytes as written
        run = read_run(f)
    except ValueError as exc:                            # BagFileError, BagError, ScenarioError, ParamError
        _one_line(exc)
    else:
        assert len(run["log"]["t"]) <= 101


def test_bag_reader_messages_for_non_bags(tmp_path):
    cases = {"missing.mcap": None, "empty.mcap": b"", "text.mcap": b"hello\n",
             "v1.mcap": b"\x89MCAP1\r\n" + bytes(40), "magic_only.mcap": b"\x89MCAP0\r\n"}
    messages = {}
    for name, blob in cases.items():
        if blob is not None:
            (tmp_path / name).write_bytes(blob)
        with pytest.raises(BagFileError) as err:
            BagReader(tmp_path / name)
        _one_line(err.value)
        messages[name] = str(err.value).replace(str(tmp_path) + "/", "")
    assert messages == {
        "missing.mcap": "bag missing.mcap does not exist",
        "empty.mcap": "bag empty.mcap is empty",
        "text.mcap": 'text.mcap is not an MCAP file (it starts with "hello\\n", not the MCAP magic)',
        "v1.mcap": "bag v1.mcap: MCAP format version '1' is not supported (allowed: 0)",
        "magic_only.mcap": "bag magic_only.mcap is not an MCAP file (no MCAP header) (EndOfFile)",
    }
