"""``obm controller set``: swap the running controller through the controller node's standard parameter service.

    obm controller set NAME [--design D] [--boundary-layer PHI] [--base-source encoder|estimator]
                            [--node controller_node] [--domain-id N] [--timeout S]

NAME: pid | hinf | smc, or a law name (PID, K11..K23, SMC-RSSI, SMC-RSSI-robust, SMC-RSSI-example, SMC-I,
SMC-RSSI-implicit[-robust|-example]) that implies type and design. The node validates the request (atomically); a rejected one is printed
with its reason (exit status 1) and the running law continues.
"""
from __future__ import annotations

import sys

from ..cli.args import run_main
from ..controller_swap import CLI_PROG as PROG
from ..controller_swap import NoAnswer, request_for, result_line, run, set_parameters  # noqa: F401 (the verb's library)
from . import flags


def parser():
    ap = flags.parser_for(PROG, __doc__)
    ap.add_argument("name", help="pid | hinf | smc | PID | K11..K23 | SMC-RSSI[-robust|-example] | SMC-I")
    ap.add_argument("--design", help="design name or file (hinf); SMC law name or parameter-set file (smc)")
    ap.add_argument("--boundary-layer", type=float, metavar="PHI", help="smc boundary layer phi >= 0 (0 = off)")
    flags.add_base_source(ap)
    ap.add_argument("--node", default="controller_node", help="the controller node's name (default controller_node)")
    flags.add_domain_id(ap)
    ap.add_argument("--timeout", type=float, default=5.0, metavar="S",
                    help="wait at most S s for the node's parameter service and its answer (default 5)")
    return ap


def _main(argv) -> int:
    args = parser().parse_args(argv)
    flags.check_common(args)
    res = run(name=args.name, design=args.design, boundary_layer=args.boundary_layer, base_source=args.base_source,
              node=args.node, domain_id=args.domain_id, timeout=args.timeout)
    print(result_line(res))
    return 0 if res["accepted"] else 1


def main(argv=None) -> int:
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
