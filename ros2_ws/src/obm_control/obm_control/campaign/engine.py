"""Campaign engines: in-process, a forked process pool, or Dask (LocalCluster or a scheduler address).

Every engine runs the same unit of work, :func:`~.cells.run_chunk` on a list of tasks, so the rows
are the same bit for bit whichever engine ran them (only the wall-time columns differ). The parent
writes each finished chunk to the store at once (:class:`~.store.Store`) and shows a tqdm progress
bar with an ETA. Workers are warmed once (compiled kernels loaded per law and base source) — the pool
forks after the parent warmed up; Dask workers run the warm-up through ``Client.run``.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

from ..forking import fork_context, worker_init
from .cells import git_commit, make_task, run_chunk, warm_up
from .store import Store, axis_types


class CampaignInterrupted(RuntimeError):
    """Ctrl-C or SIGTERM: the rows finished so far are stored; ``--resume`` continues."""


def _chunks(tasks, workers: int, chunk: int | None):
    if chunk is None:
        chunk = max(1, min(32, len(tasks) // (8 * max(1, workers)) or 1))
    return [tasks[i:i + chunk] for i in range(0, len(tasks), chunk)]


def _serial(chunks, commit):
    for c in chunks:
        yield run_chunk(c, commit)


def _pool(chunks, commit, workers, state):
    warm_up([t for c in chunks for t in c])          # load kernels before forking
    pool = fork_context().Pool(workers, initializer=worker_init)
    state["t_ready"] = time.perf_counter()
    try:
        for rows in pool.imap_unordered(_run_chunk_star, [(c, commit) for c in chunks], chunksize=1):
            yield rows
        state["t_done"] = time.perf_counter()
        pool.close()
        pool.join()
    finally:
        pool.terminate()


def _run_chunk_star(args):
    return run_chunk(*args)


def _dask(chunks, commit, workers, address, state):
    import dask
    from dask.distributed import Client, LocalCluster, as_completed
    cluster = None
    # no 10 ms stack-sampling profiler and GIL monitor in the workers: they take the GIL from the runs
    # and glibc's adaptive mmap threshold left on as in the pool's forked workers (dask's default
    # MALLOC_TRIM_THRESHOLD_ turns it off); tasks sent to workers at once (uniform chunks, no queuing)
    local_config = {"distributed.worker.profile.enabled": False,
                    "distributed.admin.system-monitor.gil.enabled": False,
                    "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                                                            "OPENBLAS_NUM_THREADS": 1},
                    "distributed.scheduler.worker-saturation": float("inf")}
    if address == "local":
        with dask.config.set(local_config):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
            client = Client(cluster)
    else:
        from .spec import CampaignError
        try:
            client = Client(address, timeout=30)
        except Exception as exc:          # unreachable scheduler, malformed address
            raise CampaignError(f"--dask {address}: cannot connect to a Dask scheduler ({exc}); "
                                "give 'local' or an address such as tcp://host:8786") from None

    def close():
        client.close()
        if cluster is not None:
            cluster.close()
    try:
        reps = {}                         # one task per controller block and base source is enough to warm
        for t in (t for c in chunks for t in c):
            reps.setdefault((json.dumps(t.scenario.controller, sort_keys=True), t.scenario.base_source), t)
        client.run(warm_up, list(reps.values()))
        state["t_ready"] = time.perf_counter()
        futures = client.map(run_chunk, chunks, commit=commit, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
        state["t_done"] = time.perf_counter()       # before the cluster's shutdown (~2 s)
    finally:
        close()


def engine_name(workers: int, dask: str | None) -> str:
    if dask:
        return "dask-local" if dask == "local" else f"dask:{dask}"
    return "serial" if workers == 1 else "pool"


def _check_ensemble(store, ensemble) -> None:
    """A resumed store must have been run with the same ensemble size (no mixed rows)."""
    from .spec import CampaignError
    table = store.read()
    if table is None:
        return
    have = set(table.column("ensemble_n").to_pylist()) if "ensemble_n" in table.column_names else {None}
    want = int(ensemble) if ensemble else None
    have = {int(h) if h else None for h in have}
    if have != {want}:
        raise CampaignError(f"the stored rows were run with ensemble {sorted(map(str, have))}, this run asks for "
                            f"{want}; resume with the same --ensemble or choose another --out")


def run_campaign(campaign, out, *, workers: int | None = None, dask: str | None = None, resume: bool = False,
                 progress: bool = True, chunk: int | None = None, ensemble: int | None = None) -> dict:
    """Run the missing cells of ``campaign`` into ``out``; the summary dict (see scripts/campaign.py).

    ``ensemble``: N perturbed members per cell (default the campaign's ``ensemble`` key); each row then
    carries the ensemble columns (``obm_control.ensemble.SUMMARY_KEYS``) beside the unperturbed run.
    Raises :class:`CampaignInterrupted` on Ctrl-C/SIGTERM (finished rows stay stored).
    """
    from .spec import CampaignError
    t0, cpu0 = time.perf_counter(), _cpu_s()
    workers = workers or os.cpu_count() or 1
    store = Store(out)
    if not resume and store.read() is not None:
        raise CampaignError(f"--out {out} already holds {store.read().num_rows} rows; pass --resume to add the "
                            "missing cells or choose another directory")
    ensemble = campaign.ensemble if ensemble is None else ensemble
    _check_ensemble(store, ensemble)
    done = store.done_ids()
    todo = [c for c in campaign.cells if c.cell_id not in done]
    tasks = [make_task(campaign.scenario, c, ensemble) for c in todo]
    types = axis_types(campaign.cells)
    commit = git_commit()
    chunks = _chunks(tasks, workers, chunk)
    engine = engine_name(workers, dask)
    state: dict = {}
    if dask:
        gen = _dask(chunks, commit, workers, dask, state)
    elif workers == 1 or len(chunks) < 2:
        gen = _serial(chunks, commit)
    else:
        gen = _pool(chunks, commit, workers, state)
    from tqdm import tqdm
    bar = tqdm(total=len(tasks), unit="run", desc=campaign.name, file=sys.stderr, disable=not progress,
               dynamic_ncols=True)
    previous = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise KeyboardInterrupt
    in_main = _in_main_thread()
    if in_main:
        signal.signal(signal.SIGTERM, on_term)
    n_new = 0
    t_run = time.perf_counter()
    try:
        for rows in gen:
            store.write_part(rows, types)
            n_new += len(rows)
            bar.update(len(rows))
    except KeyboardInterrupt:
        gen.close()
        raise CampaignInterrupted(f"interrupted: {n_new} new rows stored in {out}; rerun with --resume") from None
    finally:
        bar.close()
        if in_main:
            signal.signal(signal.SIGTERM, previous)
    t_end = state.get("t_done", time.perf_counter())
    teardown = time.perf_counter() - t_end
    table = store.consolidate({c.cell_id: c.index for c in campaign.cells})
    wall = time.perf_counter() - t0
    cpu = _cpu_s() - cpu0
    errors = sum(1 for e in table.column("error").to_pylist() if e) if table is not None else 0
    summary = {
        "campaign": campaign.name, "n_cells": len(campaign.cells), "n_runs": n_new, "n_resumed": len(done),
        "n_errors": errors, "wall_s": wall, "runs_per_s": n_new / wall if wall > 0 else 0.0,
        "run_wall_s": t_end - state.get("t_ready", t_run), "startup_s": state.get("t_ready", t_run) - t0,
        "teardown_s": teardown,
        "cpu_s": cpu, "engine": engine, "workers": workers,
        "out": str(Path(out)), "skipped": [m for m, _ in campaign.skipped],
    }
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "campaign.json").write_text(json.dumps({"campaign": campaign.name, "source": campaign.path,
                                                         "n_cells": len(campaign.cells),
                                                         "skipped": summary["skipped"]}, indent=1, sort_keys=True)
                                             + "\n")
    return summary


def _cpu_s() -> float:
    """User + system CPU time of this process and its reaped children (pool workers) [s]."""
    import resource
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def _in_main_thread() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()
