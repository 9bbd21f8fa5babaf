#!/usr/bin/env python3
"""``obm estimate bounds``: see obm_control.apps.estimation_bounds (`obm estimate bounds --help`)."""
from obm_control.apps.estimation_bounds import main

raise SystemExit(main())
