"""The table of `obm` verbs: one row per command (words, one-line summary, what runs, examples).

Two kinds of verb:

* module verbs (``module = "obm_control.apps.simulate"``) call that module's ``main(argv)`` with the
  remaining arguments; the module declares its options (``prog = "obm <verb>"``) and shows the row's
  examples in its ``--help``;
* native verbs (``handler = "module:function"`` in this package) are the ros2cli-style tools; the
  module also has ``<function>_arguments(parser)`` declaring their options.

Adding a command is one row (and its module).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Verb:
    words: tuple[str, ...]          # ("bag", "analyze")
    summary: str                    # one line, shown by `obm --help`
    module: str | None = None       # importable module with main(argv) -> int (module verb)
    handler: str | None = None      # "module:function" in obm_control.cli (native verb)
    examples: tuple[str, ...] = ()  # real invocations, shown by `obm <verb> --help`
    section: str = "runs and studies"

    @property
    def name(self) -> str:
        return " ".join(self.words)


GRAPH = "a running graph (same domain and discovery as the rig)"
BENCH = "benchmarks"
TOOLS = "machine and test tools"
BAGS = "bags"
SECTIONS = ("runs and studies", BENCH, GRAPH, BAGS, TOOLS)
A = "obm_control.apps."
B = "obm_control.bench."

VERBS: tuple[Verb, ...] = (
    # ---- runs and studies ----------------------------------------------------------------------
    Verb(("simulate",), "run a scenario headless (no ROS) and print its metrics", A + "simulate",
         examples=("obm simulate", "obm simulate attitude_local_single --controller K22 --json",
                   "obm simulate position_global_double --base-source estimator --plot figs/")),
    Verb(("rig",), "start the ROS 2 graph (plant, estimator, controller, recorder), record a bag", A + "rig",
         examples=("obm rig", "obm rig --mode realtime --duration 30 --bag runs/rt.mcap",
                   "obm rig attitude_global_double --layout multi-process --controller K22")),
    Verb(("design",), "synthesise the H-infinity controllers into config/controllers/", A + "design",
         examples=("obm design --only K22 --out /tmp/designs --json", "obm design --only K1b2,K2b2 --max-iter 4")),
    Verb(("design", "check"), "re-run the D-K designs and fail if a committed one is worse (mu, 1 %)",
         A + "check_designs", examples=("obm design check --only K1b1", "obm design check --json")),
    Verb(("robustness",), "robustness report of the designed controllers", A + "robustness",
         examples=("obm robustness --only K22", "obm robustness --muc --sdc --json", "obm robustness --plot figs/")),
    Verb(("estimate",), "base-angle estimation study (chapter 7)", A + "estimation_study",
         examples=("obm estimate --case A1 --method resonant", "obm estimate --seeds 4 --json")),
    Verb(("estimate", "bounds"), "reference points for the base-angle estimators (tuned and exact-model filters)",
         A + "estimation_bounds", examples=("obm estimate bounds --case A1", "obm estimate bounds --json")),
    Verb(("estimate", "oracle"), "the gravity-aided bound's oracle: in the loop at sea, decomposed, in the lab profile",
         A + "estimation_oracle", examples=("obm estimate oracle --case A1 --problem position_global",
                                            "obm estimate oracle --case B2 --controller K22 --members 0 --json",
                                            "obm estimate oracle --case A1 --decompose", "obm estimate oracle --lab")),
    Verb(("tune",), "gain searches: F of the H-infinity laws, PID gains", A + "tune",
         examples=("obm tune F --F1 40:60:10 --F2 20:40:10 --refine 0", "obm tune pid --iterations 5 --surface 0")),
    Verb(("sensitivity",), "ensemble spread against perturbation, resolution and Ts; divergence of nearby runs",
         A + "sensitivity", examples=("obm sensitivity --controller K22 --n 8", "obm sensitivity --json")),
    Verb(("calibrate",), "calibrate the lab rig profile against the monograph's experiment (K22, PID)",
         A + "calibrate", examples=("obm calibrate --budget 480 --out runs/calibration.json",
                                    "obm calibrate --n 8 --budget 60 --json")),
    Verb(("identify",), "identify the lab rig's friction, delay, motor lag and compliance from a bag",
         A + "identify", examples=("obm identify runs/identify.mcap", "obm identify runs/identify.mcap --order both --json")),
    Verb(("campaign",), "batch campaign of scenario runs into a Parquet table", A + "campaign",
         examples=("obm campaign robust --workers 2", "obm campaign smc --list", "obm campaign robust --resume --json")),
    Verb(("campaign", "plots"), "figures and worst/mean RMSE of a campaign table", A + "campaign_plots",
         examples=("obm campaign plots results/campaigns/robust --out figs/",)),
    Verb(("report",), "the reproduction report: the monograph's tables as Markdown, PNG and CSV", A + "report",
         examples=("obm report --out /tmp/results --skip-tune", "obm report --from results/campaigns")),
    Verb(("smc", "study"), "sliding-mode controller studies (Table 6.3, SMC-I, resolution)", A + "smc_study",
         examples=("obm smc study --table 6.3 --workers 2", "obm smc study --compare-smci --plot figs/")),
    Verb(("smc", "stability"), "sliding-mode surface stability analysis (Lemma 6.1, Theorems 6.1-6.2)",
         A + "smc_stability", examples=("obm smc stability", "obm smc stability --set robust --json")),
    Verb(("faults",), "fault-injection study on a running graph", A + "faults",
         examples=("obm faults --duration 6", "obm faults --json --plot figs/")),
    # ---- benchmarks ----------------------------------------------------------------------------
    Verb(("bench",), "every benchmark, each section in a fresh process", B + "suite", section=BENCH,
         examples=("obm bench", "obm bench --json --skip ros mu", "obm bench --quick")),
    Verb(("bench", "headless"), "headless runner, batch and integrator figures", B + "headless", section=BENCH,
         examples=("obm bench headless --quick",)),
    Verb(("bench", "hinf"), "H-infinity designs, law step, K22 and PID real-time factors", B + "hinf", section=BENCH,
         examples=("obm bench hinf --quick --json",)),
    Verb(("bench", "estimation"), "base estimator cost per sample and study wall time", B + "estimation",
         section=BENCH, examples=("obm bench estimation --quick",)),
    Verb(("bench", "ros"), "ROS graph real-time factors, realtime overruns and latency", B + "ros", section=BENCH,
         examples=("obm bench ros --quick", "obm bench ros --realtime-duration 30")),
    Verb(("bench", "smc"), "sliding-mode law step, 1 kHz runs, Table 6.3 wall time", B + "smc", section=BENCH,
         examples=("obm bench smc --no-ros", "obm bench smc --quick --json")),
    Verb(("bench", "mu"), "D-K designs, the mu_c values, the SDC report", B + "mu", section=BENCH,
         examples=("obm bench mu --quick", "obm bench mu --designs K1b1,K2b2")),
    Verb(("bench", "campaign"), "robust campaign on the process pool and Dask", B + "campaign", section=BENCH,
         examples=("obm bench campaign --quick", "obm bench campaign --repeat 3 --json")),
    # ---- a running graph (ros2cli-style) -------------------------------------------------------
    Verb(("node", "list"), "nodes of the running graph", handler="node:list_nodes", section=GRAPH,
         examples=("obm node list", "obm node list --all")),
    Verb(("node", "info"), "a node's publishers, subscriptions, services and actions", handler="node:info",
         section=GRAPH, examples=("obm node info controller_node", "obm node info /plant_node --include-hidden")),
    Verb(("topic", "list"), "topics of the running graph", handler="topic:list_topics", section=GRAPH,
         examples=("obm topic list", "obm topic list -t")),
    Verb(("topic", "echo"), "print the messages of a topic as YAML", handler="topic:echo", section=GRAPH,
         examples=("obm topic echo /obm/joint_states --once", "obm topic echo /obm/gyro --field angular_velocity.z",
                   "obm topic echo /diagnostics --once")),
    Verb(("topic", "hz"), "publishing rate of a topic (average, min, max, std dev of the period)",
         handler="topic:hz", section=GRAPH,
         examples=("obm topic hz /obm/joint_states", "obm topic hz /obm/gyro --duration 5")),
    Verb(("topic", "info"), "a topic's type and its publisher and subscription counts", handler="topic:info",
         section=GRAPH, examples=("obm topic info /obm/joint_command", "obm topic info /obm/gyro --verbose")),
    Verb(("param", "list"), "parameters of a node", handler="param:list_params", section=GRAPH,
         examples=("obm param list controller_node", "obm param list plant_node --param-type")),
    Verb(("param", "dump"), "a node's parameters as a parameter file (loadable by obm rig --params)",
         handler="param:dump", section=GRAPH,
         examples=("obm param dump controller_node",
                   "obm param dump plant_node estimator_node controller_node > rig.yaml")),
    Verb(("param", "get"), "value of a node's parameter", handler="param:get_param", section=GRAPH,
         examples=("obm param get controller_node controller.type",)),
    Verb(("param", "set"), "set a node's parameter (the node validates it)", handler="param:set_param",
         section=GRAPH, examples=("obm param set controller_node controller.design K22",
                                  "obm param set controller_node base_source estimator")),
    Verb(("controller", "set"), "swap the running controller (type, design, base source) atomically",
         A + "controller_set", section=GRAPH,
         examples=("obm controller set K22", "obm controller set PID --base-source estimator",
                   "obm controller set hinf --design config/controllers/K13.json")),
    Verb(("live",), "watch and drive the running rig (or replay a bag) in a browser or Foxglove", A + "live",
         section=GRAPH, examples=("obm live", "obm live runs/run.mcap --rate 2", "obm live --host 0.0.0.0 --port 8765")),
    # ---- bags ------------------------------------------------------------------------------------
    Verb(("bag", "info"), "what `ros2 bag info` prints, plus the run's provenance", handler="bag:info", section=BAGS,
         examples=("obm bag info runs/run.mcap",)),
    Verb(("bag", "analyze"), "recompute a run's metrics from its bag, draw the figures", A + "bag_analyze",
         section=BAGS, examples=("obm bag analyze runs/run.mcap", "obm bag analyze runs/run.mcap --json --plot figs/")),
    Verb(("bag", "play"), "republish a bag's topics with their recorded timing", handler="bag:play", section=BAGS,
         examples=("obm bag play runs/run.mcap", "obm bag play runs/run.mcap -r 5 --topics /obm/gyro",
                   "obm bag play runs/run.mcap --loop --clock")),
    Verb(("bag", "export"), "one CSV or Parquet file per topic, flattened fields", handler="bag:export",
         section=BAGS, examples=("obm bag export runs/run.mcap --to csv out/",
                                 "obm bag export runs/run.mcap --to parquet out/")),
    Verb(("bag", "recover"), "rewrite a killed recording as a finalised bag every rosbag2 tool reads",
         handler="bag:recover", section=BAGS, examples=("obm bag recover runs/killed.mcap",
                                                        "obm bag recover runs/killed.mcap -o runs/recovered.mcap")),
    Verb(("bag", "reindex"), "the same as bag recover (ros2's name)", handler="bag:recover", section=BAGS,
         examples=("obm bag reindex runs/killed.mcap",)),
    # ---- machine and test tools ----------------------------------------------------------------
    Verb(("host", "jitter"), "how late this machine wakes a bare absolute-deadline loop", A + "host_jitter",
         section=TOOLS, examples=("obm host jitter --duration 120 --priority 30", "obm host jitter --duration 10 --json")),
    Verb(("rt", "attribution"), "realtime overruns of the rig: the host's or the rig's own", A + "rt_attribution",
         section=TOOLS, examples=("obm rt attribution --runs 3 --duration 60",
                                  "obm rt attribution --runs 1 --duration 10 -- --layout multi-process")),
    Verb(("under-load",), "run a command with a CPU burner on every core", A + "under_load", section=TOOLS,
         examples=("obm under-load -- python -m pytest -q tests/test_ros_graph.py",)),
    Verb(("intruder",), "a hostile participant answering every sample first (arbitration tests)", A + "intruder",
         section=TOOLS, examples=("obm intruder --mode nan --domain-id 7",)),
)


def verb_named(name: str) -> Verb | None:
    """The row whose name is ``name`` (``"bag play"``), or None."""
    return next((v for v in VERBS if v.name == name), None)


def examples_text(prog: str) -> str:
    """The ``examples:`` block of the verb ``prog`` (``"obm bag play"``), empty if it has none."""
    verb = verb_named(prog[4:] if prog.startswith("obm ") else prog)
    if verb is None or not verb.examples:
        return ""
    return "examples:\n" + "".join(f"  {e}\n" for e in verb.examples)
