#!/usr/bin/env python3
"""``obm intruder``: see obm_control.apps.intruder (`obm intruder --help`)."""
from obm_control.apps.intruder import main

raise SystemExit(main())
