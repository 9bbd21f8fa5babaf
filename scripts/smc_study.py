#!/usr/bin/env python3
"""``obm smc study``: see obm_control.apps.smc_study (`obm smc study --help`)."""
from obm_control.apps.smc_study import main

raise SystemExit(main())
