#!/usr/bin/env python3
"""``obm robustness``: see obm_control.apps.robustness (`obm robustness --help`)."""
from obm_control.apps.robustness import main

raise SystemExit(main())
