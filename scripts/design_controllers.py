#!/usr/bin/env python3
"""``obm design``: see obm_control.apps.design (`obm design --help`)."""
from obm_control.apps.design import main

raise SystemExit(main())
