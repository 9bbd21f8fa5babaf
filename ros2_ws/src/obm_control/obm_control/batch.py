"""Many headless runs at once (sweeps): one process per core, each running ``simulate``.

The workers are forked from this process after it has loaded the compiled kernels (a short run per law
and base source), so no worker loads the JIT cache itself; scenarios go out one at a time, which keeps
both cores busy to the end (a run is ~30 ms, the per-task overhead well under 1 ms).
"""
from __future__ import annotations

import os

from .forking import fork_context, worker_init
from .runner import simulate
from .warmup import warm_up


def _run(scenario):
    return simulate(scenario=scenario).metrics


def _warm_up(scenarios) -> None:
    """Load the kernels every scenario needs (law, base source) here, before the workers fork."""
    seen = set()
    for s in scenarios:
        key = (s.controller.get("name"), s.base_source)
        if key not in seen:
            seen.add(key)
            warm_up(s)


def run_batch(scenarios, processes: int | None = None) -> list[dict]:
    """Metrics of every scenario, in order. ``processes`` defaults to the number of cores."""
    processes = processes or os.cpu_count() or 1
    if processes == 1 or len(scenarios) < 2:
        return [_run(s) for s in scenarios]
    _warm_up(scenarios)
    with fork_context().Pool(processes, initializer=worker_init) as pool:
        return pool.map(_run, scenarios, chunksize=1)
