"""Start the ROS 2 rig graph (plant, estimator, controller, recorder), run a scenario, record a bag.

Layouts: ``single-process`` (all nodes in this process, one executor, one rclpy Context) or
``multi-process`` (one process per node started from Python, the recorder here). The run ends when
the plant reports 'finished' (or on SIGINT/SIGTERM, or ``stop`` set); the bag is finalised in every
case, and the metrics are recomputed from the bag (:mod:`obm_control.baglog`), so the figures printed
are those any later analysis of the bag gives.

Modules: :mod:`.options` (GraphOptions, allowed values, effective scenario and node parameters),
:mod:`.compose` (in-process nodes), :mod:`.processes` (child processes: start, kill, restart),
:mod:`.handshake` (start handshake), :mod:`.recording` (bag, attachments, recorder), :mod:`.relay`
(what the recorder writes, in batches to live views: ``obm rig --live``),
:mod:`.run` (RigGraph.run, the watch loop), :mod:`.domain` (one graph per ROS domain on this machine).
"""
from .handshake import StartHandshake
from .options import EXECUTORS, LAYOUTS, MODES, NODE_MODULES, GraphOptions, RunFiles, node_parameters
from .processes import node_command
from .recording import attach_designs, open_bag
from .run import RigGraph, WatchState, run_graph

__all__ = ["EXECUTORS", "LAYOUTS", "MODES", "NODE_MODULES", "GraphOptions", "RigGraph", "RunFiles", "StartHandshake",
           "WatchState", "attach_designs", "node_command", "node_parameters", "open_bag", "run_graph"]
