#!/usr/bin/env python3
"""``obm rt attribution``: see obm_control.apps.rt_attribution (`obm rt attribution --help`)."""
from obm_control.apps.rt_attribution import main

raise SystemExit(main())
