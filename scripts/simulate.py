#!/usr/bin/env python3
"""``obm simulate``: see obm_control.apps.simulate (`obm simulate --help`)."""
from obm_control.apps.simulate import main

raise SystemExit(main())
