"""What the benchmarks share: the keys a docstring promises, null figures with their reason, the
quantiles of a plant timing summary, and the one ROS domain (and its lock) of their graphs."""
from __future__ import annotations

import contextlib
import json
import statistics
import subprocess
import importlib.util
import os
import re
import sys
import tempfile
from pathlib import Path

_KEY_LINE = re.compile(r"^\* ``([A-Za-z][A-Za-z0-9_]*)``", re.M)


def promised_keys(doc: str) -> list[str]:
    """The keys a benchmark's docstring promises: its bullet lines ``* ``key``: ...``."""
    return _KEY_LINE.findall(doc or "")


def missing_module(*names: str) -> str | None:
    """``cannot run here: ...`` if one of the modules ``names`` cannot be imported, else None."""
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            return f"cannot run here: module {name!r} is missing"
    return None


def all_null(doc: str, reason: str, keys=None) -> dict:
    """Every key of ``doc`` (or ``keys``) null, with ``reason`` (a section that cannot run here)."""
    keys = promised_keys(doc) if keys is None else list(keys)
    print(f"note: {reason}; {len(keys)} figures are null", file=sys.stderr)
    return {**{k: None for k in keys}, "null_reasons": {k: reason for k in keys}}


def quantiles(summary: dict, key: str, reasons: dict, what: str) -> dict | None:
    """{p50, p99, max} of a plant timing summary (``obm rig``'s ``latency_us``, ``tick_lateness_us``), or
    None with ``reasons[key]`` when the run measured none (e.g. every command came after its sample)."""
    q = {k: summary.get(k) for k in ("p50", "p99", "max")}
    if any(v is None for v in q.values()):
        reasons[key] = f"no {what} was measured in the run"
        return None
    return q


def ros_domain() -> str:
    """The ROS domain of the benchmark's graphs: the environment's, else 90 + pid % 10."""
    return os.environ.get("ROS_DOMAIN_ID") or str(90 + os.getpid() % 10)


@contextlib.contextmanager
def ros_graph_lock():
    """Held while one of the benchmark's ROS graphs runs: two graphs on one domain would hear each
    other (sections running side by side, or two bench runs on this machine)."""
    import fcntl
    with open(Path(tempfile.gettempdir()) / f"obm-bench-ros-domain-{ros_domain()}.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def section_parser(prog: str, doc: str, add_arguments=None):
    """The parser of one benchmark section: ``--quick``, ``--json`` and ``add_arguments(parser)``'s."""
    from ..apps import flags
    ap = flags.parser_for(prog, doc)
    ap.add_argument("--quick", action="store_true", help="the same keys from tiny sizes (seconds, for the tests)")
    flags.add_json(ap)
    if add_arguments is not None:
        add_arguments(ap)
    return ap


def section_main(prog: str, doc: str, bench, argv, add_arguments=None, bench_kwargs=None) -> int:
    """The command line of one benchmark section (:func:`section_parser`): the options are passed to
    ``bench`` by ``bench_kwargs(args) -> dict``; prints the figures as JSON or one ``key value`` line
    each."""
    import json
    args = section_parser(prog, doc, add_arguments).parse_args(argv)
    res = bench(quick=args.quick, **(bench_kwargs(args) if bench_kwargs else {}))
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        for k, v in res.items():
            print(f"{k:40s} {v}")
    return 0


def section_entry(prog: str, doc: str, bench, add_arguments=None, bench_kwargs=None):
    """(parser, main) of a benchmark section module: ``parser()`` builds its :func:`section_parser`,
    ``main(argv=None) -> int`` runs :func:`section_main` with the project's one-line errors."""
    from ..cli.args import run_main

    def parser():
        return section_parser(prog, doc, add_arguments)

    def main(argv=None) -> int:
        return run_main(lambda a: section_main(prog, doc, bench, a, add_arguments, bench_kwargs), argv, prog=prog)

    return parser, main


_ENGINE_RUNS = r"""
import json, sys, time
from obm_control.fast import clear_base_cache
from obm_control.runner import simulate
from obm_plant.scenario import load_scenario
a = json.loads(sys.argv[1])
sc = load_scenario(a["scenario"], **a["overrides"])
t0 = time.perf_counter()
simulate(scenario=sc, engine=a["engine"])
first, wall, cpu = time.perf_counter() - t0, [], []
for _ in range(a["repeats"]):
    clear_base_cache()                         # each call evaluates its base motion, as a single run does
    c0, t0 = time.process_time(), time.perf_counter()
    res = simulate(scenario=sc, engine=a["engine"])
    wall.append(time.perf_counter() - t0)
    cpu.append(time.process_time() - c0)
    assert res.engine == a["engine"], res.engine
print(json.dumps({"first_s": first, "wall_s": wall, "cpu_s": cpu, "sim_s": sc.n_steps * sc.Ts}))
"""


def spread(values) -> dict:
    """{min, median, max} of a list of numbers."""
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def engine_runs(scenario, overrides: dict, engine: str, processes: int, repeats: int,
                cache_dir: str | None = None) -> dict:
    """Whole ``simulate(engine=...)`` calls in ``processes`` fresh processes, ``repeats`` each after its
    first: {"first_s": [...], "rtf": [...] (simulated / wall s), "cpu_rtf": [...] (simulated / CPU s)}.
    ``cache_dir``: the processes' ``NUMBA_CACHE_DIR`` (a new directory: everything compiles)."""
    env = dict(os.environ, **({"NUMBA_CACHE_DIR": cache_dir} if cache_dir else {}))
    arg = json.dumps({"scenario": scenario, "overrides": overrides, "engine": engine, "repeats": repeats})
    out = {"first_s": [], "rtf": [], "cpu_rtf": []}
    for _ in range(processes):
        p = subprocess.run([sys.executable, "-c", _ENGINE_RUNS, arg], capture_output=True, text=True, env=env)
        if p.returncode != 0:
            raise RuntimeError(f"simulate(engine={engine!r}) in a fresh process failed: {p.stderr.strip()[-2000:]}")
        r = json.loads(p.stdout.strip().splitlines()[-1])
        out["first_s"].append(r["first_s"])
        out["rtf"] += [r["sim_s"] / w for w in r["wall_s"]]
        out["cpu_rtf"] += [r["sim_s"] / c for c in r["cpu_s"]]
    return out


def compile_s(scenario, overrides: dict) -> float:
    """The first compiled ``simulate()`` call of a fresh process with an empty Numba cache [s]."""
    with tempfile.TemporaryDirectory() as d:
        return engine_runs(scenario, overrides, "compiled", 1, 0, cache_dir=d)["first_s"][0]
