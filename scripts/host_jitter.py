#!/usr/bin/env python3
"""``obm host jitter``: see obm_control.apps.host_jitter (`obm host jitter --help`)."""
from obm_control.apps.host_jitter import main

raise SystemExit(main())
