#!/usr/bin/env python3
"""``obm bench mu``: see obm_control.bench.mu (`obm bench mu --help`)."""
from obm_control.bench.mu import main

raise SystemExit(main())
