#!/usr/bin/env python3
"""``obm bench smc``: see obm_control.bench.smc (`obm bench smc --help`)."""
from obm_control.bench.smc import main

raise SystemExit(main())
