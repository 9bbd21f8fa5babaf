"""The input/output delay of the rig's digital loop.

The command τ_k computed from the samples of t_k reaches the amplifier at t_k + d·Ts, 0 ≤ d ≤ 1:
over [t_k, t_k + d·Ts) the amplifier still holds τ_{k−1}, then τ_k until t_{k+1} + d·Ts. d = 1 is the
classic one-sample delay (command k applied over [t_{k+1}, t_{k+2})), d = 0 the ideal loop.
The plant integrates in sub-steps of h = Ts/n_sub, so the switch is placed at the nearest
sub-step boundary: the delay actually applied is round(d·n_sub)·h (:func:`delay_substeps`), which
the rig reports. This delay is the computation/IO latency of one controller, distinct from the ROS
graph's own message latency (``obm_control.graph``).
"""
from __future__ import annotations


def delay_substeps(fraction: float, nsub: int) -> int:
    """Sub-steps (of n_sub per period) during which the previous command is still applied."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"delay fraction {fraction!r} must be in [0, 1] of a period")
    return int(round(fraction * nsub))
