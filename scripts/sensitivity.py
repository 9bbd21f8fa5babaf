#!/usr/bin/env python3
"""``obm sensitivity``: see obm_control.apps.sensitivity (`obm sensitivity --help`)."""
from obm_control.apps.sensitivity import main

raise SystemExit(main())
