"""obm_control.forking: a pool worker ends on SIGTERM whatever handler its parent had at the fork
(Pool.terminate sends one SIGTERM, then joins)."""
import os
import signal

from obm_control.forking import fork_context, worker_init


def _handler_and_pid(_):
    h = signal.getsignal(signal.SIGTERM)
    return (h == signal.SIG_DFL, os.getpid())


def test_a_worker_takes_sigterm_s_default_action_and_terminate_returns():
    previous = signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt))
    try:
        with fork_context().Pool(2, initializer=worker_init) as pool:
            results = pool.map(_handler_and_pid, range(4))
            pool.terminate()
            pool.join()
        assert all(default for default, _ in results)
        # and without the initializer the worker keeps the parent's handler (the check can fail)
        with fork_context().Pool(1) as pool:
            assert pool.map(_handler_and_pid, [0])[0][0] is False
    finally:
        signal.signal(signal.SIGTERM, previous)
