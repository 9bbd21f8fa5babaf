"""``python -m obm_control.cli`` = the ``obm`` command."""
import sys

from .main import main

sys.exit(main())
