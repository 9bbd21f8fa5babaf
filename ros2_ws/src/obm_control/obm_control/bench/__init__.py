"""The benchmarks: one module per section of ``obm bench`` (:mod:`obm_control.bench.suite`), each a
``bench(quick=False, ...) -> dict`` whose docstring lists its keys (``* ``key``: ...`` bullets, held
to the output by tests/test_bench.py) and a ``main(argv)`` for ``obm bench <section>``; the shared
helpers are in :mod:`.common`."""
