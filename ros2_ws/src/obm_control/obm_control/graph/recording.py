"""The bag of a run: the writer with the scenario record and the attachments (rig, every design
and SMC parameter-set file, the scenario's own design file), and the recorder node's subscriptions."""
from __future__ import annotations

from pathlib import Path

from obm_msgs_py import topics
from obm_msgs_py.bag import BagRecorder, BagWriter
from obm_plant.paths import config_dir

from ..baglog import RIG_ATTACHMENT, SCENARIO_RECORD, scenario_metadata

READER_NODE = "recorder_reader"     # the node that holds the recorder's subscriptions (never spun)
MEDIA_TYPES = {".json": "application/json", ".yaml": "application/yaml", ".yml": "application/yaml"}


def _media_type(path: Path) -> str:
    return MEDIA_TYPES.get(path.suffix.lower(), "application/octet-stream")


def open_bag(bag_path: Path, scenario) -> BagWriter:
    """A new bag with the scenario record and the attachments."""
    bag_path.parent.mkdir(parents=True, exist_ok=True)
    writer = BagWriter(bag_path, metadata=None)
    writer.add_metadata(SCENARIO_RECORD, scenario_metadata(scenario))
    writer.add_attachment(RIG_ATTACHMENT, (config_dir() / "rig.yaml").read_bytes(), "application/yaml")
    attach_designs(writer, scenario)
    return writer


def attach_designs(writer, scenario) -> None:
    """Every design file and SMC parameter set (a swap during the run may use any), and the
    scenario's own design file."""
    directory = config_dir() / "controllers"
    files = sorted(f for f in directory.iterdir() if f.suffix in (".json", ".yaml")) if directory.is_dir() else []
    for f in files:
        writer.add_attachment(f"config/controllers/{f.name}", f.read_bytes(), _media_type(f))
    design = scenario.controller.get("design")
    if design and Path(design).is_file():
        writer.add_attachment(f"design/{Path(design).name}", Path(design).read_bytes(), _media_type(Path(design)))


def make_recorder(reader_node, writer, tap=None) -> BagRecorder:
    """Polled recorder on ``reader_node`` (a node no executor spins, :data:`READER_NODE`): the run's watch
    timer takes what its subscriptions hold and writes it between samples, in the order received (and
    hands each message to ``tap``, the live relay, if given); no executor dispatch per message."""
    return BagRecorder(reader_node, topics.RECORDED_TOPICS, writer, canonicalize=True, deferred=True, polled=True,
                       tap=tap)
