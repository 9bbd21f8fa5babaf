"""Where a sample's time goes: the per-stage latency breakdown of a rig-graph run.

The plant and the controller stamp each sample's stages (:mod:`obm_plant.stage_trace`, opt-in with
``OBM_STAGE_TRACE=DIR``); :func:`breakdown` joins the two files by sample index. The command
latency the plant reports (``latency_us``: sample published -> its command received) is cut into
stages that follow each other causally in either layout:

1. ``to_controller``: from the plant's publish call of the encoder sample (serialise + DDS write)
   over the transport and the executor's dispatch (with a typed subscription also rclpy's
   deserialisation) to the controller's callback; in one process also every callback the executor
   serves before it;
2. ``controller_parse``: the controller reading the sample;
3. ``law``: references, the control law and the saturation (``ControllerStep``);
4. ``reply_build``: the command's tag and message;
5. ``to_plant``: the command's publish call, the transport and the dispatch to the plant's callback.

Their sum is the end-to-end latency ``end_to_end`` by construction of the stamps; that it equals
the plant's own measurement (another clock read, ``PlantNode.latency``) checks that no stage is
missing or misattributed. The publish calls themselves (``plant_publish``, ``reply_publish``) are
reported beside them: they overlap the transport (in another process the subscriber may have the
message before the call returns), so they are parts of ``to_controller`` / ``to_plant``, not
stages of their own. Lockstep also has the rest of the cycle (``plant_check``: the tag and the
gate; ``plant_advance``: the integration to the next sample; ``plant_next_sample``: the next
sample's measurement and its other publishes until it is ready) and ``cycle`` (sample ready to the
next sample ready, i.e. Ts / real-time factor).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from obm_plant.stage_trace import CONTROLLER_STAGES, PLANT_STAGES

#: (name, (node, stage) it starts at, (node, stage) it ends at); node 'p' plant, 'c' controller
LATENCY_STAGES = (
    ("to_controller", ("p", "sample_ready"), ("c", "joint_received")),
    ("controller_parse", ("c", "joint_received"), ("c", "parsed")),
    ("law", ("c", "parsed"), ("c", "law_done")),
    ("reply_build", ("c", "law_done"), ("c", "command_ready")),
    ("to_plant", ("c", "command_ready"), ("p", "command_received")),
)
#: the publish calls, inside to_controller / to_plant (not summed)
CALLS = (
    ("plant_publish", ("p", "sample_ready"), ("p", "joint_published")),
    ("reply_publish", ("c", "command_ready"), ("c", "command_published")),
)
CYCLE_STAGES = (
    ("plant_check", ("p", "command_received"), ("p", "command_checked")),
    ("plant_advance", ("p", "command_checked"), ("p", "advanced")),
)


def load(directory: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(plant stamps, controller stamps) [ns] from a trace directory, columns as in
    :data:`~obm_plant.stage_trace.PLANT_STAGES` / ``CONTROLLER_STAGES``."""
    d = Path(directory)
    out = []
    for name, stages in (("plant_node", PLANT_STAGES), ("controller_node", CONTROLLER_STAGES)):
        with np.load(d / f"{name}.npz") as f:
            if tuple(str(s) for s in f["stages"]) != stages:
                raise ValueError(f"{d / name}.npz: stages {list(f['stages'])}, expected {list(stages)}")
            out.append(f["t_ns"])
    return out[0], out[1]


def stage_durations(plant: np.ndarray, controller: np.ndarray, *, lockstep: bool = True) -> dict[str, np.ndarray]:
    """{stage: durations [µs] over the samples where every stamp is present}, with ``end_to_end``
    (and, lockstep, the cycle stages and ``cycle``)."""
    n = min(len(plant), len(controller))
    p, c = plant[:n], controller[:n]
    col = {("p", s): p[:, i] for i, s in enumerate(PLANT_STAGES)}
    col.update({("c", s): c[:, i] for i, s in enumerate(CONTROLLER_STAGES)})
    stages = LATENCY_STAGES + CALLS + (CYCLE_STAGES if lockstep else ())
    needed = [col[a] for _, a, b in stages] + [col[b] for _, a, b in stages]
    ok = np.all(np.stack(needed) > 0, axis=0)
    if lockstep:                                    # the cycle needs the next sample's stamp too
        nxt = np.zeros(n, dtype=np.int64)
        nxt[:-1] = col[("p", "sample_ready")][1:]
        ok &= nxt > 0
    out = {name: (col[b][ok] - col[a][ok]) * 1e-3 for name, a, b in stages}
    out["end_to_end"] = (col[("p", "command_received")][ok] - col[("p", "sample_ready")][ok]) * 1e-3
    if lockstep:
        out["plant_next_sample"] = (nxt[ok] - col[("p", "advanced")][ok]) * 1e-3
        out["cycle"] = (nxt[ok] - col[("p", "sample_ready")][ok]) * 1e-3
    return out


def summarise(durations: dict[str, np.ndarray]) -> dict:
    """{stage: {p50, p99, mean}} [µs] and ``samples`` (how many samples had every stamp)."""
    out = {}
    for name, d in durations.items():
        if d.size:
            out[name] = {"p50": float(np.percentile(d, 50)), "p99": float(np.percentile(d, 99)),
                         "mean": float(d.mean())}
    out["samples"] = int(next(iter(durations.values())).size) if durations else 0
    return out


def breakdown(directory: str | Path, *, lockstep: bool = True) -> dict:
    """The summary of a trace directory (see the module docstring)."""
    return summarise(stage_durations(*load(directory), lockstep=lockstep))
