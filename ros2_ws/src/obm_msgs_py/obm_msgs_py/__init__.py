"""Topic names, QoS profiles, message converters and the MCAP bag writer/reader of the OBM rig.

Everything ROS-message-related lives in this package; import the submodules:

* :mod:`obm_msgs_py.topics`  — topic names, types and payload layouts (the one place naming them)
* :mod:`obm_msgs_py.qos`     — QoS profiles per topic, rosbag2 ``offered_qos_profiles`` YAML
* :mod:`obm_msgs_py.convert` — message <-> plain data converters, stamp helpers
* :mod:`obm_msgs_py.schema`  — rosbag2-style ``ros2msg`` schema text and type hashes
* :mod:`obm_msgs_py.bag`     — BagWriter / BagReader / BagRecorder (rosbag2-compatible MCAP)

``topics`` is importable without rclpy; the other modules need the ROS 2 Python packages.
Importing the package names obm's Fast DDS profile in the environment (:mod:`obm_msgs_py.middleware`),
before any rclpy participant exists.
"""

from . import middleware as _middleware

__version__ = "0.1.0"
_middleware.configure()
