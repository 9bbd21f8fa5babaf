#!/usr/bin/env python3
"""``obm campaign plots``: see obm_control.apps.campaign_plots (`obm campaign plots --help`)."""
from obm_control.apps.campaign_plots import main

raise SystemExit(main())
