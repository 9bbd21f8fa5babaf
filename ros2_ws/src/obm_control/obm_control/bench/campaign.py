"""Campaign benchmark: the robust campaign (config/campaigns/robust.yaml) on the process pool with 1
and 2 workers and on a Dask LocalCluster, each in a fresh process (``obm campaign --json``).

    obm bench campaign [--repeat N] [--quick] [--json]

``bench(repeat=1, quick=False) -> dict``; with ``--repeat N`` each figure is the median of N fresh
runs per configuration (interleaved), and the keys ``campaign_spread`` and ``lab_campaign_spread`` (not
in ``obm bench``) add min/median/max of each summary field. Quick: the robust campaign cut to its first problem and payload
widths 0 and 1 mm (30 runs). Keys:

* ``campaign_robust_wall_s``: the 2-worker pool, whole campaign: tasks, warm-up, runs, consolidation [s];
* ``campaign_robust_runs``: runs in the campaign;
* ``campaign_runs_per_s_1_worker``: runs per second of the whole 1-worker campaign;
* ``campaign_runs_per_s_2_workers``: the same with 2 workers;
* ``campaign_dask_over_pool``: Dask LocalCluster over the 2-worker pool, both from warm workers to
  the last stored row (null where dask is missing);
* ``campaign_dask_startup_s``: the Dask cluster's start-up [s] (its shutdown is ``teardown_s`` in the
  spread; null where dask is missing);
* ``campaign_runs_per_cpu_s``: runs per CPU second of the 1-worker campaign (about its runs/s on an
  idle core);
* ``ensemble16_robust_campaign_wall_s``: the robust campaign with ``--ensemble 16`` (each cell's
  unperturbed run and 16 perturbed copies, obm_control.ensemble) on the 2-worker pool, whole
  campaign [s] (target ≤ 30 s on 2 cores);
* ``ensemble16_robust_campaign_runs``: simulations in it (cells × 17);
* ``lab_campaign_runs_per_s``: runs per second of the robust campaign in the ``lab`` rig profile
  (axis ``rig_profile: [lab]``, docs/lab.md) on the 2-worker pool, whole campaign (target ≥ 100).
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

from obm_msgs_py.errors import UsageError

from .common import missing_module, section_entry

PROG = "obm bench campaign"


def campaign_config(name: str, quick: bool, tmp: Path) -> str:
    """The campaign to time: ``name`` (config/campaigns/), or with ``quick`` a copy of it cut to its
    first problem and payload widths 0 and 1 mm, written to ``tmp``."""
    if not quick:
        return name
    from obm_control.campaign.spec import resolve_campaign_path
    data = yaml.safe_load(resolve_campaign_path(name).read_text())
    axes = data["axes"]
    axes["problem"] = axes["problem"][:1]
    axes["payload_width_mm"] = {"start": 0, "stop": 1, "step": 1}
    data["name"] = f"{data['name']}-quick"
    path = tmp / f"{name}-quick.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def run_once(config: str, *extra: str) -> dict:
    """``obm campaign CONFIG --json`` in a fresh process, into a temporary directory."""
    with tempfile.TemporaryDirectory() as tmp:
        p = subprocess.run([sys.executable, "-m", "obm_control.apps.campaign", config, "--out", tmp, "--json",
                            "--no-progress", *extra], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"obm campaign {config} {' '.join(extra)} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    return json.loads(p.stdout)


def robust_pool_and_dask(repeat: int, quick: bool, tmp: Path) -> dict:
    """The robust campaign on the 1- and 2-worker pools and a Dask LocalCluster (keys campaign_*)."""
    config = campaign_config("robust", quick, tmp)
    configs = [("w1", ("--workers", "1")), ("w2", ("--workers", "2"))]
    no_dask = missing_module("dask", "distributed")
    if no_dask:
        print(f"note: {no_dask}; the Dask figures are null", file=sys.stderr)
    else:
        configs.append(("dask", ("--workers", "2", "--dask", "local")))
    runs = {k: [] for k, _ in configs}
    for _ in range(repeat):           # interleaved, so a change of machine load hits every configuration alike
        for k, a in configs:
            runs[k].append(run_once(config, *a))
    med = statistics.median
    res = {
        "campaign_robust_wall_s": med(r["wall_s"] for r in runs["w2"]),
        "campaign_robust_runs": runs["w2"][0]["n_runs"],
        "campaign_runs_per_s_1_worker": med(r["runs_per_s"] for r in runs["w1"]),
        "campaign_runs_per_s_2_workers": med(r["runs_per_s"] for r in runs["w2"]),
        "campaign_dask_over_pool": None,
        "campaign_dask_startup_s": None,
        # CPU seconds of the 1-worker campaign: its runs/s on an idle core is about runs / cpu_s
        "campaign_runs_per_cpu_s": med(r["n_runs"] / r["cpu_s"] for r in runs["w1"]),
    }
    if no_dask:
        res["null_reasons"] = {"campaign_dask_over_pool": no_dask, "campaign_dask_startup_s": no_dask}
    else:
        res["campaign_dask_over_pool"] = (med(r["run_wall_s"] for r in runs["dask"])
                                          / med(r["run_wall_s"] for r in runs["w2"]))
        res["campaign_dask_startup_s"] = med(r["startup_s"] for r in runs["dask"])
    if repeat > 1:
        res["campaign_spread"] = {k: {f: [min(x[f] for x in v), med(x[f] for x in v), max(x[f] for x in v)]
                                      for f in ("wall_s", "runs_per_s", "run_wall_s", "startup_s", "teardown_s", "cpu_s")}
                                  for k, v in runs.items()}
    return res


#: The timed parts of this benchmark, in order: each ``fn(repeat, quick, tmp) -> dict`` returns some of
#: the keys listed in the docstring (and optionally ``null_reasons``: {key: why it is null}). One more
#: figure (such as the planned ``ensemble16_robust_campaign_wall_s``) is one more function here, with
#: its key in the docstring's list (tests/test_bench.py fails until the two agree); use
#: ``campaign_config(name, quick, tmp)`` and ``run_once`` for a campaign in a fresh process.
def robust_ensemble16(repeat: int, quick: bool, tmp: Path) -> dict:
    """The robust campaign with --ensemble 16 on the 2-worker pool (keys ensemble16_robust_campaign_*)."""
    config = campaign_config("robust", quick, tmp)
    runs = [run_once(config, "--workers", "2", "--ensemble", "16") for _ in range(repeat)]
    return {"ensemble16_robust_campaign_wall_s": statistics.median(r["wall_s"] for r in runs),
            "ensemble16_robust_campaign_runs": runs[0]["n_runs"] * 17}


def lab_robust(repeat: int, quick: bool, tmp: Path) -> dict:
    """The robust campaign in the lab rig profile on the 2-worker pool (key lab_campaign_runs_per_s)."""
    from obm_control.campaign.spec import resolve_campaign_path
    data = yaml.safe_load(Path(campaign_config("robust", quick, tmp)).read_text()
                          if quick else resolve_campaign_path("robust").read_text())
    data["axes"] = {"rig_profile": ["lab"], **data["axes"]}
    data["name"] = f"{data['name']}-lab"
    path = tmp / "robust-lab.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    runs = [run_once(str(path), "--workers", "2") for _ in range(repeat)]
    res = {"lab_campaign_runs_per_s": statistics.median(r["runs_per_s"] for r in runs)}
    if repeat > 1:
        res["lab_campaign_spread"] = {f: [min(x[f] for x in runs), statistics.median(x[f] for x in runs),
                                          max(x[f] for x in runs)]
                                      for f in ("wall_s", "runs_per_s", "run_wall_s", "startup_s", "cpu_s")}
    return res


TIMED = [robust_pool_and_dask, robust_ensemble16, lab_robust]


def bench(repeat: int = 1, quick: bool = False) -> dict:
    out, reasons = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for fn in TIMED:
            res = fn(repeat, quick, Path(tmp))
            reasons.update(res.pop("null_reasons", {}))
            out.update(res)
    if reasons:
        out["null_reasons"] = reasons
    return out


def _arguments(ap) -> None:
    ap.add_argument("--repeat", type=int, default=1, help="fresh runs per configuration (min/median/max; default 1)")


def _kwargs(args) -> dict:
    if args.repeat < 1:
        raise UsageError(f"--repeat {args.repeat}: must be >= 1")
    return {"repeat": args.repeat}


parser, main = section_entry(PROG, __doc__, bench, _arguments, _kwargs)


if __name__ == "__main__":
    sys.exit(main())
