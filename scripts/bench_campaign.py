#!/usr/bin/env python3
"""``obm bench campaign``: see obm_control.bench.campaign (`obm bench campaign --help`)."""
from obm_control.bench.campaign import main

raise SystemExit(main())
