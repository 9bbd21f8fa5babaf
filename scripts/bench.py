#!/usr/bin/env python3
"""``obm bench``: see obm_control.bench.suite (`obm bench --help`)."""
from obm_control.bench.suite import main

raise SystemExit(main())
