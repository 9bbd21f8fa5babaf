#!/usr/bin/env python3
"""``obm bench estimation``: see obm_control.bench.estimation (`obm bench estimation --help`)."""
from obm_control.bench.estimation import main

raise SystemExit(main())
