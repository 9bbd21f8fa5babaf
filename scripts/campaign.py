#!/usr/bin/env python3
"""``obm campaign``: see obm_control.apps.campaign (`obm campaign --help`)."""
from obm_control.apps.campaign import main

raise SystemExit(main())
