#!/usr/bin/env python3
"""``obm controller set``: see obm_control.apps.controller_set (`obm controller set --help`)."""
from obm_control.apps.controller_set import main

raise SystemExit(main())
