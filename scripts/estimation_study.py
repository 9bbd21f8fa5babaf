#!/usr/bin/env python3
"""``obm estimate``: see obm_control.apps.estimation_study (`obm estimate --help`)."""
from obm_control.apps.estimation_study import main

raise SystemExit(main())
