#!/usr/bin/env python3
"""``obm smc stability``: see obm_control.apps.smc_stability (`obm smc stability --help`)."""
from obm_control.apps.smc_stability import main

raise SystemExit(main())
