#!/usr/bin/env python3
"""``obm report``: see obm_control.apps.report (`obm report --help`)."""
from obm_control.apps.report import main

raise SystemExit(main())
