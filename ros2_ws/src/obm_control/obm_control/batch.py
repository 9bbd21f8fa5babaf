"""Many headless runs at once (sweeps): one process per core, each running ``simulate``."""
from __future__ import annotations

import multiprocessing as mp
import os

from .runner import simulate


def _run(scenario):
    return simulate(scenario=scenario).metrics


def run_batch(scenarios, processes: int | None = None) -> list[dict]:
    """Metrics of every scenario, in order. ``processes`` defaults to the number of cores."""
    processes = processes or os.cpu_count() or 1
    if processes == 1 or len(scenarios) < 2:
        return [_run(s) for s in scenarios]
    with mp.get_context("fork").Pool(processes) as pool:
        return pool.map(_run, scenarios, chunksize=max(1, len(scenarios) // (4 * processes)))
