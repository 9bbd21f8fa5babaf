#!/usr/bin/env python3
"""``obm bag analyze``: see obm_control.apps.bag_analyze (`obm bag analyze --help`)."""
from obm_control.apps.bag_analyze import main

raise SystemExit(main())
