#!/usr/bin/env python3
"""``obm rig``: see obm_control.apps.rig (`obm rig --help`)."""
from obm_control.apps.rig import main

raise SystemExit(main())
