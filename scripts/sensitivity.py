#!/usr/bin/env python3
"""Sensitivity of the quantised closed loop: ensemble spread against perturbation size, encoder
resolution and sampling period, and the divergence of nearby runs (obm_control.chaos).

    scripts/sensitivity.py [--scenario NAME] [--controller K22,PID] [--n 16] [--json]
"""
import sys

if __name__ == "__main__":
    from obm_control.chaos import main
    from obm_control.cli.args import run_main
    sys.exit(run_main(main))
