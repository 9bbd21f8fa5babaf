"""Ensembles on the ROS graph: N lockstep runs of perturbed copies of a scenario, one bag each.

A lockstep run reproduces the headless run exactly, so a member's ē from its bag equals
``simulate()`` of the same member; :func:`run_graph_ensemble` runs the members one after another
(each a whole graph: nodes, DDS discovery, recorder) and summarises them as
:func:`obm_control.ensemble.summarise` does.
"""
from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import yaml

from ..ensemble import EnsembleSpec, member_scenarios, summarise


def member_bag(bag: Path, i: int) -> Path:
    """Bag of member ``i`` beside the unperturbed run's: ``<stem>-member<ii>.mcap``."""
    bag = Path(bag)
    return bag.with_name(f"{bag.stem}-member{i:02d}{bag.suffix or '.mcap'}")


def run_graph_ensemble(*, opts, scenario, spec: EnsembleSpec, bag: Path) -> dict:
    """Run ``spec.n`` lockstep graphs, member i on ``scenario``'s perturbed copy i, bag i beside ``bag``.

    Parameters
    ----------
    opts : GraphOptions
        The unperturbed run's options (mode must be lockstep); scenario and bag are replaced per member.
    scenario : Scenario
        The effective scenario of the unperturbed run (``RigGraph.scenario``).

    Returns
    -------
    dict
        The summary keys, ``ensemble`` (the spec), ``ensemble_rmse`` and ``ensemble_bags``.
    """
    from .run import RigGraph
    if opts.mode != "lockstep":
        raise ValueError("an ensemble needs --mode lockstep (a realtime run is not reproducible)")
    rmses, bags = [], []
    with tempfile.TemporaryDirectory(prefix="obm-ensemble-") as tmp:
        for i, m in enumerate(member_scenarios(scenario, spec)):
            path = Path(tmp) / f"member{i:02d}.yaml"
            path.write_text(yaml.safe_dump({**m.to_dict(), "description": m.description}, sort_keys=False))
            b = member_bag(bag, i)
            res = RigGraph(dataclasses.replace(opts, scenario=str(path), bag=str(b), controller=None,
                                               duration=None, base_source=None)).run()
            rmses.append(res["rmse"])
            bags.append(str(b))
    return dict(summarise(rmses), ensemble=spec.as_dict(), ensemble_rmse=rmses, ensemble_bags=bags)
