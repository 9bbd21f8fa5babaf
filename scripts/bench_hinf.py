#!/usr/bin/env python3
"""``obm bench hinf``: see obm_control.bench.hinf (`obm bench hinf --help`)."""
from obm_control.bench.hinf import main

raise SystemExit(main())
