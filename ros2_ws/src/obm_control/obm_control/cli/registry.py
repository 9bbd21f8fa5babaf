"""The table of `obm` verbs: one row per command (words, one-line summary, what runs, examples).

Two kinds of verb:

* script verbs run ``scripts/<script>`` as ``__main__`` with the remaining arguments passed through
  unchanged, so a flag added to the script is a flag of the verb with no edit here; a script verb
  is offered only when its file exists (``obm campaign`` appears once ``scripts/campaign.py`` does);
* native verbs (``handler = "module:function"`` in this package) are the ros2cli-style tools; the
  module also has ``<function>_arguments(parser)`` declaring their options.

Adding a command is one row.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Verb:
    words: tuple[str, ...]          # ("bag", "analyze")
    summary: str                    # one line, shown by `obm --help`
    script: str | None = None       # file name under scripts/ (script verb)
    handler: str | None = None      # "module:function" in obm_control.cli (native verb)
    examples: tuple[str, ...] = ()
    loop: bool = False              # offer --loop (run the script again until Ctrl-C) if it has none

    @property
    def name(self) -> str:
        return " ".join(self.words)


VERBS: tuple[Verb, ...] = (
    # ---- runs and studies (today's scripts) ----------------------------------------------------
    Verb(("simulate",), "run a scenario headless (no ROS) and print its metrics", script="simulate.py",
         examples=("obm simulate", "obm simulate attitude_local_single --controller K22 --json",
                   "obm simulate position_global_double --base-source estimator --plot figs/")),
    Verb(("rig",), "start the ROS 2 graph (plant, estimator, controller, recorder), record a bag",
         script="run_rig.py",
         examples=("obm rig", "obm rig --mode realtime --duration 30 --bag runs/rt.mcap",
                   "obm rig attitude_global_double --layout multi-process --controller K22")),
    Verb(("design",), "synthesise the H-infinity controllers into config/controllers/",
         script="design_controllers.py", examples=("obm design", "obm design --help")),
    Verb(("robustness",), "robustness report of the designed controllers", script="robustness_report.py",
         examples=("obm robustness", "obm robustness --help")),
    Verb(("estimate",), "base-angle estimation study", script="estimation_study.py",
         examples=("obm estimate", "obm estimate --help")),
    Verb(("bench",), "benchmarks (headless, H-infinity, estimation, ROS graph)", script="bench.py",
         examples=("obm bench", "obm bench --json --skip ros")),
    Verb(("campaign",), "batch campaign of scenario runs", script="campaign.py",
         examples=("obm campaign --help",)),
    Verb(("report",), "report of a campaign or study", script="report.py", examples=("obm report --help",)),
    Verb(("smc", "study"), "sliding-mode controller study", script="smc_study.py",
         examples=("obm smc study --help",)),
    Verb(("smc", "stability"), "sliding-mode controller stability analysis", script="smc_stability.py",
         examples=("obm smc stability --help",)),
    Verb(("faults",), "fault-injection study", script="fault_study.py", examples=("obm faults --help",)),
    # ---- a running graph (ros2cli-style) -------------------------------------------------------
    Verb(("node", "list"), "nodes of the running graph", handler="node:list_nodes",
         examples=("obm node list", "obm node list --all")),
    Verb(("node", "info"), "a node's publishers, subscriptions, services and actions", handler="node:info",
         examples=("obm node info controller_node", "obm node info /plant_node --include-hidden")),
    Verb(("topic", "list"), "topics of the running graph", handler="topic:list_topics",
         examples=("obm topic list", "obm topic list -t")),
    Verb(("topic", "echo"), "print the messages of a topic as YAML", handler="topic:echo",
         examples=("obm topic echo /obm/joint_states --once", "obm topic echo /obm/gyro --field angular_velocity.z",
                   "obm topic echo /diagnostics --once")),
    Verb(("topic", "hz"), "publishing rate of a topic (average, min, max, std dev of the period)",
         handler="topic:hz", examples=("obm topic hz /obm/joint_states", "obm topic hz /obm/gyro --duration 5")),
    Verb(("topic", "info"), "a topic's type and its publisher and subscription counts", handler="topic:info",
         examples=("obm topic info /obm/joint_command", "obm topic info /obm/gyro --verbose")),
    Verb(("param", "list"), "parameters of a node", handler="param:list_params",
         examples=("obm param list controller_node", "obm param list plant_node --param-type")),
    Verb(("param", "dump"), "a node's parameters as a parameter file (loadable by obm rig --params)",
         handler="param:dump",
         examples=("obm param dump controller_node",
                   "obm param dump plant_node estimator_node controller_node > rig.yaml")),
    Verb(("param", "get"), "value of a node's parameter", handler="param:get_param",
         examples=("obm param get controller_node controller.type",)),
    Verb(("param", "set"), "set a node's parameter (the node validates it)", handler="param:set_param",
         examples=("obm param set controller_node controller.design K22",
                   "obm param set controller_node base_source estimator")),
    Verb(("controller", "set"), "swap the running controller (type, design, base source) atomically",
         script="set_controller.py",
         examples=("obm controller set K22", "obm controller set PID --base-source estimator",
                   "obm controller set hinf --design config/controllers/K13.json")),
    # ---- bags ------------------------------------------------------------------------------------
    Verb(("bag", "info"), "what `ros2 bag info` prints, plus the run's provenance", handler="bag:info",
         examples=("obm bag info runs/run.mcap",)),
    Verb(("bag", "analyze"), "recompute a run's metrics from its bag, draw the figures", script="analyze_bag.py",
         examples=("obm bag analyze runs/run.mcap", "obm bag analyze runs/run.mcap --json --plot figs/")),
    Verb(("bag", "play"), "republish a bag's topics with their recorded timing", handler="bag:play",
         examples=("obm bag play runs/run.mcap", "obm bag play runs/run.mcap -r 5 --topics /obm/gyro",
                   "obm bag play runs/run.mcap --loop --clock")),
    Verb(("bag", "export"), "one CSV or Parquet file per topic, flattened fields", handler="bag:export",
         examples=("obm bag export runs/run.mcap --to csv out/", "obm bag export runs/run.mcap --to parquet out/")),
    Verb(("bag", "recover"), "rewrite a killed recording as a finalised bag every rosbag2 tool reads",
         handler="bag:recover", examples=("obm bag recover runs/killed.mcap",
                                          "obm bag recover runs/killed.mcap -o runs/recovered.mcap")),
    Verb(("bag", "reindex"), "the same as bag recover (ros2's name)", handler="bag:recover",
         examples=("obm bag reindex runs/killed.mcap",)),
)
