#!/usr/bin/env python3
"""Campaign benchmark: the robust campaign (config/campaigns/robust.yaml) on the process pool with 1
and 2 workers and on a Dask LocalCluster, each in a fresh process (scripts/campaign.py --json).

    scripts/bench_campaign.py [--repeat N] [--json]

Keys: campaign_robust_wall_s (2-worker pool, whole campaign: tasks, warm-up, runs, consolidation),
campaign_robust_runs, campaign_runs_per_s_1_worker, campaign_runs_per_s_2_workers,
campaign_dask_over_pool (Dask LocalCluster over pool, both from warm workers to the last stored row;
the cluster start-up is campaign_dask_startup_s, its shutdown teardown_s in the spread). With --repeat N: min/median/max of N fresh runs.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_once(*extra) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, str(ROOT / "scripts" / "campaign.py"), "robust", "--out", tmp, "--json",
                              "--no-progress", *extra], capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def bench(repeat: int = 1) -> dict:
    configs = (("w1", ("--workers", "1")), ("w2", ("--workers", "2")), ("dask", ("--workers", "2", "--dask", "local")))
    runs = {k: [] for k, _ in configs}
    for _ in range(repeat):           # interleaved, so a change of machine load hits every configuration alike
        for k, a in configs:
            runs[k].append(run_once(*a))
    med = statistics.median
    res = {
        "campaign_robust_wall_s": med(r["wall_s"] for r in runs["w2"]),
        "campaign_robust_runs": runs["w2"][0]["n_runs"],
        "campaign_runs_per_s_1_worker": med(r["runs_per_s"] for r in runs["w1"]),
        "campaign_runs_per_s_2_workers": med(r["runs_per_s"] for r in runs["w2"]),
        "campaign_dask_over_pool": med(r["run_wall_s"] for r in runs["dask"]) / med(r["run_wall_s"] for r in runs["w2"]),
        "campaign_dask_startup_s": med(r["startup_s"] for r in runs["dask"]),
        # CPU seconds of the 1-worker campaign: its runs/s on an idle core is about runs / cpu_s
        "campaign_runs_per_cpu_s": med(r["n_runs"] / r["cpu_s"] for r in runs["w1"]),
    }
    if repeat > 1:
        res["campaign_spread"] = {k: {f: [min(x[f] for x in v), med(x[f] for x in v), max(x[f] for x in v)]
                                      for f in ("wall_s", "runs_per_s", "run_wall_s", "startup_s", "teardown_s", "cpu_s")}
                                  for k, v in runs.items()}
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="campaign benchmark")
    ap.add_argument("--repeat", type=int, default=1, help="fresh runs per configuration (min/median/max)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = bench(args.repeat)
    print(json.dumps(res) if args.json else "\n".join(f"{k:34s} {v}" for k, v in res.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
