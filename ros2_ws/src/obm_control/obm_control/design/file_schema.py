"""Schema of a controller design file (``config/controllers/K*.json``, format ``obm-hinf-design``).

Checked by :func:`obm_control.design.designfile.design_from_dict` before the numerical checks
(dimensions, ``discrete.dt`` = ``Ts``, stability). Unknown keys are rejected at every level except
the free-form provenance blocks ``weights``, ``parameters``, ``checks`` and ``software``, which the
loader never reads. A new design-file key is a new field of :class:`DesignFile`.
"""
from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field

from obm_msgs_py.validation import StrictModel

Matrix = list[list[float]]
Root = Annotated[list[float], Field(min_length=2, max_length=2)]      # [re, im]


class ContinuousSS(StrictModel):
    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix


class DiscreteSS(ContinuousSS):
    dt: Annotated[float, Field(gt=0.0)]


class DesignFile(StrictModel):
    format: Literal["obm-hinf-design"]
    version: Literal[1]
    name: Annotated[str, Field(min_length=1)]
    kind: str = "hinf_gamma_iteration"
    configuration: str | None = None
    oscillation_model: str | None = None
    sign_convention: str | None = None
    gamma: Annotated[float, Field(gt=0.0)]
    gamma_opt: float | None = None
    gamma_bound: float | None = None
    gamma_full_order: float | None = None
    order: Annotated[int, Field(ge=0)] | None = None
    poles: list[Root] = []
    zeros: list[Root] = []
    removed_poles: list[Root] = []
    F: Annotated[list[float], Field(min_length=2, max_length=2)]
    Ts: Annotated[float, Field(gt=0.0)]
    discretisation: str
    continuous: ContinuousSS
    discrete: DiscreteSS
    # mu-synthesis (D-K) designs K1b1..K2b3 and their reductions (docs/mu.md)
    mimo: bool = False                                   # one 2x2 controller instead of two SISO ones
    mu_upper: Annotated[float, Field(gt=0.0)] | None = None
    mu_lower: Annotated[float, Field(ge=0.0)] | None = None
    w_peak_rad_s: float | None = None
    mu_structure: str | None = None
    mu_iterations: list[float] = []                      # peak mu upper bound per D-K iteration
    dk_iterations: list[dict[str, Any]] = []
    best_iteration: Annotated[int, Field(ge=0)] | None = None
    scaling_orders: list[Any] = []
    order_full: Annotated[int, Field(ge=0)] | None = None
    reduction: dict[str, Any] | None = None              # balanced truncation: Hankel values, bound, checks
    mu_curve: dict[str, Any] = {}
    weights: dict[str, Any] = {}
    parameters: dict[str, Any] = {}
    checks: dict[str, Any] = {}
    software: dict[str, Any] = {}
