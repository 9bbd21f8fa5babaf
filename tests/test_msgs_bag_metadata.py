"""obm_msgs_py.bag package layout and the rosbag2 metadata YAML (obm_msgs_py.bag.metadata)."""
import subprocess
import sys

import yaml
from hypothesis import given, settings, strategies as st

from obm_msgs_py.bag import metadata
from obm_msgs_py.qos import dump_rosbag2_yaml

# every code point PyYAML can hold in a str (no lone surrogates: not encodable as UTF-8 in a bag)
TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=40)
HARD = ["a\u2028b", "x\u0085y", "\u2029", "\ufeffbom", "tab\tend", " lead", "trail ", "- dash", "key: v",
        "#c", "~", "null", "true", "1e3", "0x1F", "'q'", '"dq"', "\x00\x01\x7f\x9f", "\r\n"]


def test_metadata_yaml_round_trips_the_hard_strings():
    doc = {"custom_data": {s: s for s in HARD}, "topics": [{"name": s} for s in HARD]}
    assert yaml.safe_load(metadata.dump_metadata_yaml(doc)) == doc
    assert yaml.safe_load(dump_rosbag2_yaml(doc)) == doc


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(TEXT, TEXT, min_size=1, max_size=5), TEXT)
def test_metadata_yaml_round_trips_any_string(custom, distro):
    doc = metadata.bag_metadata(file_name="run.mcap", start_ns=5, end_ns=9, message_count=3,
                                topics=[({"name": "/t", "type": "std_msgs/msg/String"}, 3)],
                                custom_data=custom, ros_distro=distro)
    assert yaml.safe_load(metadata.dump_metadata_yaml(doc)) == doc
    assert yaml.safe_load(dump_rosbag2_yaml(doc)) == doc


def test_empty_maps_are_null_like_yaml_cpp():
    doc = metadata.bag_metadata(file_name="e.mcap", start_ns=None, end_ns=None, message_count=0, topics=[],
                                custom_data={}, ros_distro="jazzy")
    back = yaml.safe_load(metadata.dump_metadata_yaml(doc))
    assert back["custom_data"] is None and back["topics_with_message_count"] == []
    assert back["starting_time"]["nanoseconds_since_epoch"] == 2**63 - 1 and back["duration"]["nanoseconds"] == 0


def test_offline_reading_does_not_import_rclpy():
    """Reading and analysing a bag (reader, run log, metrics) must work without rclpy."""
    code = ("import sys\n"
            "from obm_msgs_py.bag import BagReader, BagFileError, BAG_METADATA_VERSION\n"
            "import obm_msgs_py.bag.reader, obm_msgs_py.bag.metadata\n"
            "import obm_control.baglog\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rpyutils'))\n"
            "print(','.join(bad) or 'none')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "none"


def test_every_public_name_is_reexported():
    from obm_msgs_py import bag
    from obm_msgs_py.bag import reader, recorder, writer
    for mod in (metadata, reader, writer, recorder):
        for name in mod.__all__:
            if name != "NS_MAX":
                assert getattr(bag, name) is getattr(mod, name), name
    assert set(bag.__all__) >= {"BagWriter", "BagReader", "BagRecorder", "BagMessage", "BagRecord", "TopicInfo"}
