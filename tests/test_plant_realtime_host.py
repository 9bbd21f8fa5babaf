"""The realtime rig's host settings (obm_plant.realtime): the CPU wake-up latency request (Linux PM QoS,
/dev/cpu_dma_latency) and the sampling thread's timer slack, checked against what the kernel reports
(the device's aggregate target, /proc's fd links and timerslack_ns), not against the code's own state."""
import ctypes
import ctypes.util
import os
import sys
import threading

import pytest

from obm_plant.realtime import CpuLatencyRequest, set_timer_slack
from openfiles import open_count

DEVICE = CpuLatencyRequest.PATH
writable = pytest.mark.skipif(not os.access(DEVICE, os.W_OK), reason=f"{DEVICE} is not writable here (needs root)")


def _aggregate_us() -> int:
    """The kernel's current target [µs]: the least of every process's requests (reading the device)."""
    with open(DEVICE, "rb") as fh:
        return int.from_bytes(fh.read(4), "little", signed=True)


def test_the_request_writes_its_target_as_a_signed_32_bit_word(tmp_path):
    target = tmp_path / "cpu_dma_latency"
    target.write_bytes(b"")
    with CpuLatencyRequest(25, path=str(target)) as req:
        assert req.held and req.describe() == "25 us"
        assert open_count(str(target)) == 1
    assert target.read_bytes() == (25).to_bytes(4, "little", signed=True)
    assert not req.held and open_count(str(target)) == 0
    req.close()                                   # idempotent


def test_a_refused_request_says_why_and_holds_nothing(tmp_path):
    missing = tmp_path / "no-such-device"
    req = CpuLatencyRequest(0, path=str(missing))
    assert not req.held
    assert req.describe().startswith("refused: ") and str(missing) in req.reason
    req.close()
    with pytest.raises(ValueError, match=">= 0"):
        CpuLatencyRequest(-1)


@writable
def test_while_held_the_kernels_target_is_zero_and_after_close_the_file_is_gone():
    before = open_count(DEVICE)
    req = CpuLatencyRequest(0)
    try:
        assert req.held
        assert open_count(DEVICE) == before + 1
        assert _aggregate_us() == 0               # the least of all requests: ours holds it at 0
    finally:
        req.close()
    assert open_count(DEVICE) == before


_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
_PR_GET_TIMERSLACK = 30


def _slack_ns() -> int:
    """The calling thread's timer slack as the kernel reports it (prctl PR_GET_TIMERSLACK)."""
    return _libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)


def _thread_slack_ns(slack=None) -> int:
    """A new thread's slack after ``set_timer_slack(slack)`` (none: as it starts)."""
    out = []

    def body():
        if slack is not None:
            assert set_timer_slack(slack)
        out.append(_slack_ns())
    t = threading.Thread(target=body)
    t.start()
    t.join()
    return out[0]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl timer slack is Linux's")
def test_timer_slack_is_set_for_the_calling_thread_only():
    main_before = _slack_ns()
    assert main_before > 1                          # 50 µs by default: the setting has something to change
    assert _thread_slack_ns(1) == 1
    assert _thread_slack_ns(2000) == 2000
    assert _slack_ns() == main_before               # another thread's call did not touch this one
    assert _thread_slack_ns() == main_before        # a new thread inherits its creator's, not the last call's
