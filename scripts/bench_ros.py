#!/usr/bin/env python3
"""``obm bench ros``: see obm_control.bench.ros (`obm bench ros --help`)."""
from obm_control.bench.ros import main

raise SystemExit(main())
