#!/usr/bin/env python3
"""``obm tune``: see obm_control.apps.tune (`obm tune --help`)."""
from obm_control.apps.tune import main

raise SystemExit(main())
