#!/usr/bin/env python3
"""``obm bench``: see obm_control.apps.bench (`obm bench --help`)."""
from obm_control.apps.bench import main

raise SystemExit(main())
