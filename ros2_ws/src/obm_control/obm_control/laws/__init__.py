"""Control laws, registered by name (``make_law``). See :mod:`obm_control.laws.base` for the interface.

Names: ``PID`` (§8), the H∞ laws ``K11`` … ``K23`` (design files under ``config/controllers/``) and the
sliding-mode laws ``SMC-RSSI``, ``SMC-RSSI-robust``, ``SMC-RSSI-example``, ``SMC-I`` (§9, parameter sets
``config/controllers/SMC-RSSI-<set>.yaml``) and the discrete-time ``SMC-RSSI-implicit[-robust|-example]``
(docs/smc.md).
The ROS parameters ``controller.type`` / ``controller.design`` map onto them with
:func:`law_parameters` and :func:`law_from_parameters`. The names and each law's options are the
scenario schema's (:mod:`obm_plant.schema`); a factory builds its law from the validated options of
the scenario's controller block when the block names that law (:func:`~.base.law_options`).
"""
from pathlib import Path

from . import hinf  # noqa: F401  (registers K11..K23)
from . import smc  # noqa: F401  (registers SMC-RSSI, SMC-RSSI-robust, SMC-RSSI-example, SMC-I, SMC-RSSI-implicit…)
from .base import LawError, Observation, law_names, law_options, make_law, register_law
from .pid import PID, pid_factory

register_law("PID", pid_factory)


def law_parameters(name: str) -> tuple[str, str]:
    """(controller.type, controller.design) of a law name: 'PID' -> ('pid', ''), 'K22' -> ('hinf', 'K22')."""
    if name == "PID":
        return "pid", ""
    if name in hinf.HINF_NAMES:
        return "hinf", name
    if name in smc.SMC_NAMES:
        return "smc", name
    raise LawError(f"controller {name!r} is unknown; allowed: {', '.join(law_names())}")


def law_from_parameters(ctype: str, design: str, scenario, params, boundary_layer: float | None = None):
    """A law from the controller node's parameters.

    ``ctype`` 'pid' -> PID with the scenario's gains; 'hinf' -> the design ``design``: a name
    (K11…K23) or a design file path; 'smc' -> ``design`` an SMC law name (SMC-RSSI, SMC-RSSI-robust,
    SMC-RSSI-example, SMC-I; '' = SMC-RSSI) or a parameter-set file (SMC-RSSI with it), with the
    boundary layer φ ``boundary_layer`` (None: the scenario's). A name the scenario's controller
    block names runs with that block's options (its design file, its parameter set), so
    ``law_from_parameters(*law_parameters(name), ...)`` is the scenario's law. Raises
    :class:`LawError` otherwise.
    """
    if ctype == "pid":
        return make_law("PID", scenario, params)
    if ctype == "hinf":
        if not design:
            raise LawError("controller.design is required for controller.type hinf (e.g. K22 or a design file)")
        if design in hinf.HINF_NAMES:
            return make_law(design, scenario, params)
        path = Path(design)
        if not path.is_file():
            raise LawError(f"design file {design!r} does not exist (give K11..K23 or a path)")
        try:
            return hinf.HinfLaw(path, params, local=scenario.problem == "attitude_local", Ts=scenario.Ts)
        except hinf.DesignFileError as exc:
            raise LawError(str(exc)) from None
    if ctype == "smc":
        return smc_from_parameters(design, scenario, params, boundary_layer)
    raise LawError(f"controller.type {ctype!r} is unknown; allowed: pid, hinf, smc")


def smc_from_parameters(design: str, scenario, params, boundary_layer: float | None = None):
    """The SMC law of controller.type 'smc' (see :func:`law_from_parameters`)."""
    name, block = design or "SMC-RSSI", {}
    if name not in smc.SMC_NAMES:
        smc.parameter_set_path(name)                     # LawError naming the allowed values
        name, block = "SMC-RSSI", {"parameters": design}
    elif scenario.controller.get("name") == name:
        block = dict(scenario.controller)                # the scenario's options of this law
    if boundary_layer is None and scenario.controller.get("name") == name:
        boundary_layer = scenario.controller.get("boundary_layer", 0.0)
    block.update(name=name, boundary_layer=0.0 if boundary_layer is None else boundary_layer)
    return make_law(name, scenario.replace(controller=block), params)


__all__ = ["LawError", "Observation", "PID", "law_from_parameters", "law_names", "law_options", "law_parameters",
           "make_law", "register_law"]
