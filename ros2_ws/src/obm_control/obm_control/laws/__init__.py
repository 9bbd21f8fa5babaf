"""Control laws, registered by name (``make_law``). See :mod:`obm_control.laws.base` for the interface."""
from .base import LawError, Observation, law_names, make_law, register_law
from .pid import PID, pid_factory

register_law("PID", pid_factory)

try:  # H-infinity laws K11..K23 (design files under config/controllers/)
    from . import hinf as _hinf  # noqa: F401  (registers itself)
except ImportError:  # pragma: no cover - only while the module is absent
    pass

__all__ = ["LawError", "Observation", "PID", "law_names", "make_law", "register_law"]
