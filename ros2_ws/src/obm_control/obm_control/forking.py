"""Fork process pools that load compiled kernels once in the parent (batch, campaign, SMC study).

A forked worker inherits every object of the parent, including objects other threads of the parent
(rclpy/DDS, pyarrow, a test process's earlier graphs) were changing at the instant of the fork. The
first garbage collection in the worker then walks them: a fresh-clone CI run segfaulted there
("Garbage-collecting" in a worker of ``smc_study.run_jobs`` forked from the pytest process).
:func:`worker_init` freezes the inherited objects, so the worker's collections never visit them.
"""
from __future__ import annotations

import gc
import multiprocessing as mp
import signal


def fork_context():
    """The ``fork`` start method (workers share the kernels the parent loaded)."""
    return mp.get_context("fork")


def worker_init() -> None:
    """Pool initializer: SIGTERM ends the worker (its default action), whatever handler the parent had
    when it forked, and inherited objects leave the collector's generations (``gc.freeze``).

    The campaign forks its pool after installing a SIGTERM handler that raises KeyboardInterrupt; a
    worker inherited it, and where the exception came in a finaliser it was printed and ignored, the
    worker lived on, and ``Pool.terminate()`` (one SIGTERM, then join) waited for it forever: 1 of 60
    SIGTERMed campaigns hung so (a stack dump showed the parent in ``terminate`` joining a sleeping worker)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    gc.freeze()
