"""The ``obm`` verbs as library modules: one module per capability, each with a keyword-only
``run(...)`` that returns data (no printing) and ``main(argv=None) -> int`` that parses the verb's
arguments (:class:`obm_control.cli.args.ArgumentParser`, ``prog="obm <verb>"``, the shared flags of
:mod:`.flags`), calls ``run``, prints text or ``--json`` and reports an expected error as one line
``obm <verb>: error: <message>`` (exit status 2 bad input, 1 failed run). The verb table is
:mod:`obm_control.cli.registry`; ``scripts/<name>.py`` are shims of these modules.
"""
