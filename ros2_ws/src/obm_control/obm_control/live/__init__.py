"""The live view of the rig (``obm live``, ``obm rig --live``): a Foxglove WebSocket server in its own
node and process, and the dashboard page it serves.

Modules: :mod:`.derived` (what a viewer wants beside the raw topics: arm points in the base and
global frames, link errors, torques against their limits, realtime health; plain ROS-free
functions), :mod:`.channels` (the WebSocket channels: raw topics with their ``ros2msg`` schemas and
the derived JSON channels), :mod:`.server` (the live node: reads the rig's topics or the run's
recorder relay, :mod:`obm_control.graph.relay`, and republishes them; the controller-swap, recording and playback services), :mod:`.replay` (a bag
played back on the same channels), :mod:`.page` (the dashboard's static files, ``static/``).
"""
