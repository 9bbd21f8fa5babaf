#!/usr/bin/env python3
"""``obm faults``: see obm_control.apps.faults (`obm faults --help`)."""
from obm_control.apps.faults import main

raise SystemExit(main())
