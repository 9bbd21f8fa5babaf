"""Benchmark of μ-synthesis: D–K designs, the 36 μc values, the SDC report.

    obm bench mu [--json] [--quick] [--designs K1b1,K2b2 | --all-designs]

``bench(designs=None, quick=False) -> dict`` is merged into ``obm bench`` (section 'mu', skip with
``obm bench --skip mu``); by default it designs K1b1 only (the six designs take minutes;
``--all-designs`` or OBM_BENCH_MU_ALL=1 runs all six).  CPU times are reported next to wall times
because the machine is shared.
Each figure is measured once in this process; the designs stay in memory (no design file is written).
Quick: one D–K iteration with first-order scalings, μc of one design file (robust stability only)
and the SDC report of that one design at one payload width. Keys:

* ``dk_design_wall_s``: wall time of each D–K design and its reduction (dict: name → s);
* ``dk_design_cpu_s``: CPU time of the same (dict: name → s; this process, all threads);
* ``muc_all_wall_s``: wall time of μc (constant scalings, LMI certificate) of every design file
  present, three analyses each, two worker processes on a 2-core machine [s];
* ``muc_all_cpu_s``: CPU time of the same, workers included [s];
* ``muc_n_values``: the number of μc values computed (3 per design file; 36 with all twelve);
* ``sdc_wall_s``: wall time of the SDC report (state-dependent coefficient stability, every payload
  width) of the same design files [s];
* ``sdc_n_controllers``: the number of controllers in that report;
* ``load_average_1min``: the machine's 1-minute load average at the end.
"""
from __future__ import annotations

import os
import sys
import time

from .common import section_entry

PROG = "obm bench mu"


def bench(designs=None, quick: bool = False) -> dict:
    import numpy as np
    from obm_control.design import dk, muc, sdc
    from obm_control.design.designfile import load_design
    from obm_control.design.inertia import vertex_matrices
    from obm_control.laws.hinf import design_path
    from obm_plant.params import load_rig_params

    if designs is None:
        designs = list(dk.MU_NAMES) if os.environ.get("OBM_BENCH_MU_ALL") == "1" else ["K1b1"]
    walls, cpus = {}, {}
    for name in designs:
        t0, c0 = time.perf_counter(), time.process_time()
        d = dk.dk_iteration(name, progress=None, **({"max_iter": 1, "max_order": 1} if quick else {}))
        dk.reduce_design(d)
        walls[name] = time.perf_counter() - t0
        cpus[name] = time.process_time() - c0          # CPU of this process (all threads)
    params = load_rig_params()
    dI1, dI2 = vertex_matrices(params)
    twelve = [f"K{c}{j}" for c in "12" for j in "123"] + [f"K{c}b{j}red" for c in "12" for j in "123"]
    loaded = {n: load_design(design_path(n)) for n in twelve if design_path(n).is_file()}
    if quick:
        loaded = dict(list(loaded.items())[:1])
    analyses = muc.ANALYSES[:1] if quick else muc.ANALYSES
    models = {n: d.data.get("oscillation_model") for n, d in loaded.items()}
    def cpu_all():                                     # this process and its finished workers
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system
    t0, c0 = time.perf_counter(), cpu_all()
    muc.muc_all({n: (muc.as_mimo(d), models[n]) for n, d in loaded.items()}, dI1, dI2, analyses=analyses)
    muc_wall, muc_cpu = time.perf_counter() - t0, cpu_all() - c0
    t0 = time.perf_counter()
    Ks = {}
    for n, d in loaded.items():
        K = muc.as_mimo(d)
        Ks[n] = (K.A, K.B, K.C, K.D)
    sdc.sdc_report(Ks, params, **({"widths": sdc.WIDTHS_MM[:1]} if quick else {}))
    sdc_wall = time.perf_counter() - t0
    return {"dk_design_wall_s": walls, "dk_design_cpu_s": cpus, "muc_all_wall_s": muc_wall,
            "muc_all_cpu_s": muc_cpu, "muc_n_values": len(analyses) * len(loaded),
            "sdc_wall_s": sdc_wall, "sdc_n_controllers": len(loaded),
            "load_average_1min": float(np.round(os.getloadavg()[0], 2))}


def _arguments(ap) -> None:
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--designs", metavar="K1b1,K2b2", help="comma-separated D-K designs to time (default K1b1)")
    g.add_argument("--all-designs", action="store_true", help="time all six D-K designs (minutes)")


def _kwargs(args) -> dict:
    from obm_control.design.dk import MU_NAMES

    from ..apps import flags
    if args.all_designs:
        return {"designs": list(MU_NAMES)}
    if args.designs:
        return {"designs": flags.parse_names(args.designs, MU_NAMES, (), "--designs")}
    return {}


parser, main = section_entry(PROG, __doc__, bench, _arguments, _kwargs)


if __name__ == "__main__":
    sys.exit(main())
