"""Per-sample stage timestamps of the rig graph's nodes (the latency breakdown of docs/rig.md).

Opt-in through the environment, so the nodes' parameter tables do not change: with
``OBM_STAGE_TRACE=DIR`` each tracing node (``plant_node``, ``controller_node``) stamps the stages
of every sample with ``time.monotonic_ns()`` (CLOCK_MONOTONIC, one clock for every process of the
machine, so stamps of different processes compare) into preallocated storage and writes
``DIR/<node name>.npz`` at the end of its run: ``t_ns`` (samples x stages, int64, 0 where a
stage was not reached) and ``stages`` (the names). Without the variable :meth:`StageTrace.mark`
returns at once. :mod:`obm_control.graph.latency` joins the files into the breakdown.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

ENV = "OBM_STAGE_TRACE"

#: plant_node's stages of sample k (lockstep and realtime)
PLANT_STAGES = ("sample_ready", "joint_published", "command_received", "command_checked", "advanced")
#: controller_node's stages of the sample it answers
CONTROLLER_STAGES = ("joint_received", "parsed", "law_done", "command_ready", "command_published",
                     "outputs_published")


class StageTrace:
    """Stamps of ``stages`` for samples 0 … n of one node (see the module docstring).

    ``on`` is False without ``OBM_STAGE_TRACE``; then nothing is allocated or written.
    """

    def __init__(self, node_name: str, stages: tuple[str, ...], n_samples: int):
        directory = os.environ.get(ENV, "")
        self.on = bool(directory)
        self.stages = tuple(stages)
        self.path = Path(directory) / f"{node_name}.npz" if self.on else None
        self.t_ns = np.zeros((n_samples + 1, len(stages)), dtype=np.int64) if self.on else None

    def mark(self, k: int, stage: int, t_ns: int | None = None) -> None:
        """Stamp ``stage`` (its index in ``stages``) of sample ``k`` now (or at ``t_ns``); the first
        stamp of a sample's stage is kept (a duplicate or stale message does not move it)."""
        if not self.on or not 0 <= k < len(self.t_ns):
            return
        row = self.t_ns[k]
        if row[stage] == 0:
            row[stage] = time.monotonic_ns() if t_ns is None else t_ns

    def save(self) -> Path | None:
        """Write the file (once); returns its path, None when tracing is off."""
        if not self.on:
            return None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(self.path, t_ns=self.t_ns, stages=np.array(self.stages))
        self.on = False
        return self.path
