"""JSON output of numpy values: arrays as lists, numpy scalars as Python numbers, complex as [re, im]."""
from __future__ import annotations

import json

import numpy as np


def to_jsonable(obj):
    """Convert numpy scalars/arrays (and complex numbers as [re, im]) for ``json.dumps``."""
    if isinstance(obj, dict):
        return {k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [float(obj.real), float(obj.imag)]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def dumps(obj, **kwargs) -> str:
    """``json.dumps`` of :func:`to_jsonable` (obj)."""
    return json.dumps(to_jsonable(obj), **kwargs)
