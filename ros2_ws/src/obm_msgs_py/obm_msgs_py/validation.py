"""One validation layer for every file a user hands the project (scenarios, node parameter files,
design files, campaign files), built on pydantic 2.

Every schema derives from :class:`StrictModel` (unknown keys rejected at every level, no type
coercion, finite numbers only). :func:`validate` checks a parsed mapping against a schema and raises
the caller's error class with ONE line naming the full key path and the allowed values, e.g.::

    scenario key 'oscillation.amplitude_deg' is unknown; allowed: model, seed, onset
    scenario key 'Ts' = 0.0 is not allowed (input should be greater than or equal to 0.001); allowed: a number ≥ 0.001 and ≤ 1

:func:`format_validation_error` is the formatter on its own, for packages that run their own
pydantic models (campaign files): ``raise MyError(format_validation_error(exc, "campaign"))``.
:func:`key_paths` lists the key paths a schema accepts (used to check that documentation and
schema agree). Nothing here imports ROS.
"""
from __future__ import annotations

import types
import typing
from typing import Any, Literal, Union, get_args, get_origin

import annotated_types as at
from pydantic import BaseModel, ConfigDict, ValidationError
from pydantic.fields import FieldInfo
from .errors import UserError

__all__ = ["StrictModel", "ValidationError", "format_validation_error", "key_paths", "load_structured_text",
           "validate", "FileFormatError"]


class StrictModel(BaseModel):
    """Base of every file schema: unknown keys are errors, no coercion ('1' is not 1), finite floats."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, validate_default=False)


class FileFormatError(UserError, ValueError):
    """A user file that cannot be read at all (missing, empty, not YAML/JSON); one-line message."""


# ----------------------------------------------------------------------------- schema walking
def _strip(ann):
    """(annotation without Optional/Annotated, metadata list, nullable)."""
    meta: list = []
    nullable = False
    while True:
        origin = get_origin(ann)
        if origin is typing.Annotated:
            args = get_args(ann)
            for m in args[1:]:
                meta += list(m.metadata) if isinstance(m, FieldInfo) else [m]
            ann = args[0]
            continue
        if origin in (Union, types.UnionType):
            args = [a for a in get_args(ann) if a is not type(None)]
            if len(args) < len(get_args(ann)):
                nullable = True
            if len(args) == 1:
                ann = args[0]
                continue
        return ann, meta, nullable


def _is_model(ann) -> bool:
    return isinstance(ann, type) and issubclass(ann, BaseModel)


def _union_models(ann) -> list | None:
    """Member models of a (discriminated) union of models, else None."""
    if get_origin(ann) in (Union, types.UnionType):
        members = [_strip(a)[0] for a in get_args(ann) if a is not type(None)]
        if members and all(_is_model(m) for m in members):
            return members
    return None


def _tags_of(model, discriminator: str) -> tuple:
    """The discriminator values a union member accepts (a Literal may list several)."""
    f = model.model_fields.get(discriminator)
    if f is None:
        return ()
    args = get_args(_strip(f.annotation)[0])
    return tuple(args) if args else (f.default,)


def _all_tags(members, discriminator: str) -> str:
    return ", ".join(str(t) for m in members for t in _tags_of(m, discriminator))


def _discriminator(finfo, members) -> str | None:
    d = getattr(finfo, "discriminator", None) if finfo is not None else None
    if isinstance(d, str):
        return d
    for m in members:           # a common Literal field
        for name, f in m.model_fields.items():
            if get_origin(_strip(f.annotation)[0]) is Literal and all(name in x.model_fields for x in members):
                return name
    return None


def _walk(model, loc):
    """Follow a pydantic error location through the schema.

    Returns (path parts for the user, annotation at the end, FieldInfo at the end or None, the model
    that owns the last key or None). Union tags that pydantic puts into the location are dropped."""
    path: list[str] = []
    ann, finfo, owner = model, None, None
    i = 0
    loc = list(loc)
    while i < len(loc):
        el = loc[i]
        base, _, _ = _strip(ann)
        members = _union_models(base)
        if members is not None:
            disc = _discriminator(finfo, members)
            chosen = [m for m in members if disc and el in _tags_of(m, disc)]
            if chosen:              # the tag pydantic inserted
                ann, i = chosen[0], i + 1
                continue
            base = members[0]
        elif get_origin(base) in (Union, types.UnionType):     # e.g. number | list: the rest of the
            return path, ann, finfo, owner                     # location is pydantic's member label
        if _is_model(base):
            owner = base
            f = base.model_fields.get(el) if isinstance(el, str) else None
            if f is None:
                path.append(str(el))
                return path, None, None, owner
            path.append(el)
            ann, finfo = f.annotation, f
        elif get_origin(base) in (list, tuple) or base in (list, tuple):
            if path:
                path[-1] = f"{path[-1]}[{el}]"
            else:
                path.append(f"[{el}]")
            args = [a for a in get_args(base) if a is not Ellipsis]
            ann = args[0] if len(args) == 1 or get_origin(base) is list else (
                args[el] if isinstance(el, int) and el < len(args) else Any)
            finfo = None
        elif get_origin(base) is dict:
            path.append(str(el))
            ann, finfo = get_args(base)[1] if get_args(base) else Any, None
        else:
            path.append(str(el))
            ann, finfo = Any, None
        i += 1
    return path, ann, finfo, owner


def _number_bounds(meta) -> str:
    parts = []
    for m in meta:
        for cls, sym in ((at.Gt, ">"), (at.Ge, "≥"), (at.Lt, "<"), (at.Le, "≤")):
            if isinstance(m, cls):
                val = getattr(m, {at.Gt: "gt", at.Ge: "ge", at.Lt: "lt", at.Le: "le"}[cls])
                parts.append(f"{sym} {val:g}" if isinstance(val, (int, float)) else f"{sym} {val}")
        if isinstance(m, at.Interval):
            parts += [f"{s} {getattr(m, k):g}" for k, s in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤"))
                      if getattr(m, k) is not None]
    return " and ".join(parts)


def allowed_values(ann, finfo=None) -> str:
    """A short description of what a schema position accepts (for error messages and docs)."""
    base, meta, nullable = _strip(ann)
    meta = meta + (list(finfo.metadata) if finfo is not None else [])
    suffix = " (or null)" if nullable else ""
    members = _union_models(base)
    if members is not None:
        disc = _discriminator(finfo, members)
        return f"a mapping whose '{disc}' is one of: " + _all_tags(members, disc)
    if get_origin(base) in (Union, types.UnionType):
        return " or ".join(allowed_values(a) for a in get_args(base) if a is not type(None)) + suffix
    if get_origin(base) is Literal:
        return ", ".join(str(a) if a != "" else "''" for a in get_args(base)) + suffix
    if _is_model(base):
        return "a mapping with keys: " + ", ".join(base.model_fields) + suffix
    bounds = _number_bounds(meta)
    if base is bool:
        return "true or false" + suffix
    if base is int:
        return ("an integer" + (f" {bounds}" if bounds else "")) + suffix
    if base is float:
        return ("a number" + (f" {bounds}" if bounds else "")) + suffix
    if base is str:
        return "a string" + suffix
    origin = get_origin(base)
    if origin is tuple:
        args = [a for a in get_args(base) if a is not Ellipsis]
        if Ellipsis in get_args(base):
            return f"a list of {allowed_values(args[0])}" + suffix
        return f"a list of {len(args)} items ({', '.join(allowed_values(a) for a in args)})" + suffix
    if origin is list:
        lo = next((m.min_length for m in meta if isinstance(m, (at.MinLen, at.Len))), 0)
        hi = next((getattr(m, "max_length", None) for m in meta if isinstance(m, (at.MaxLen, at.Len))), None)
        n = f"{lo}" if lo == hi else (f"{lo}…{hi}" if hi is not None else (f"≥ {lo}" if lo else "any number of"))
        return f"a list of {n} × ({allowed_values(get_args(base)[0])})" + suffix
    if origin is dict or base is dict:
        return "a mapping" + suffix
    return getattr(base, "__name__", str(base)) + suffix


# ----------------------------------------------------------------------------- formatting
def _short(value, limit: int = 60) -> str:
    text = repr(value)
    text = text.replace("\n", "\\n").replace("\r", "\\r")
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _one(err: dict, model, what: str) -> str:
    loc = err.get("loc", ())
    typ = err.get("type", "")
    ctx = err.get("ctx") or {}
    path, ann, finfo, owner = _walk(model, loc)
    key = ".".join(path)
    where = f"{what} key '{key}'" if key else what
    if typ == "extra_forbidden":
        allowed = ", ".join(owner.model_fields) if owner is not None else "?"
        return f"{where} is unknown; allowed: {allowed}"
    if typ in ("union_tag_invalid", "union_tag_not_found"):
        disc = ctx.get("discriminator", "").strip("'")
        members = _union_models(_strip(ann)[0]) if ann is not None else None
        tags = _all_tags(members, disc) if members else \
            str(ctx.get("expected_tags", "")).replace("'", "")
        full = f"{what} key '{key + '.' if key else ''}{disc}'"
        if typ == "union_tag_not_found":
            return f"{full} is missing; allowed: {tags}"
        return f"{full} = {_short(ctx.get('tag'))} is unknown; allowed: {tags}"
    if typ == "missing":
        return f"{where} is missing; allowed: {allowed_values(ann, finfo)}"
    msg = str(err.get("msg", "")).removeprefix("Value error, ").removeprefix("Assertion failed, ")
    msg = msg[:1].lower() + msg[1:]
    if typ in ("value_error", "assertion_error"):
        return f"{where}: {msg}" if key else f"{what}: {msg}"
    if typ in ("model_type", "model_attributes_type", "dict_type") and not key:
        return f"{what} must be a mapping, got {type(err.get('input')).__name__}; allowed: {allowed_values(model)}"
    allowed = allowed_values(ann, finfo) if ann is not None else ""
    base = _strip(ann)[0] if ann is not None else None
    if get_origin(base) in (Union, types.UnionType) and _union_models(base) is None:
        return f"{where} = {_short(err.get('input'))} is not allowed; allowed: {allowed}"   # msg: one member's
    if typ == "literal_error":
        return f"{where} = {_short(err.get('input'))} is unknown; allowed: {allowed}"
    return f"{where} = {_short(err.get('input'))} is not allowed ({msg}); allowed: {allowed}"


def format_validation_error(exc: ValidationError, what: str, model=None) -> str:
    """One line for a pydantic ``ValidationError``: the first error with its full key path and the
    allowed values, plus how many further errors there are.

    Parameters
    ----------
    exc : pydantic.ValidationError
    what : str
        What was validated, e.g. ``"scenario"`` or ``"campaign file runs/c.yaml"``.
    model : type[BaseModel], optional
        The schema validated against (default: the one that raised), used to name keys and list
        allowed values.
    """
    errs = exc.errors(include_url=False)
    if model is None:
        model = _model_by_title(exc.title)
    line = _one(errs[0], model, what) if errs else f"{what}: {exc}"
    if len(errs) > 1:
        line += f" (and {len(errs) - 1} more error{'s' if len(errs) > 2 else ''})"
    return line.replace("\n", " ")


def _model_by_title(title: str):
    stack = list(BaseModel.__subclasses__())
    while stack:
        cls = stack.pop()
        if cls.__name__ == title:
            return cls
        stack.extend(cls.__subclasses__())
    return BaseModel


def validate(model, data, what: str, error=ValueError):
    """``model.model_validate(data)``; a failure raises ``error(one line)``."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise error(format_validation_error(exc, what, model)) from None


def key_paths(model, prefix: str = "") -> set[str]:
    """Every key path a schema accepts ('a', 'a.b', ...); union members are merged, free-form
    mappings stop the descent."""
    out: set[str] = set()
    for name, f in model.model_fields.items():
        path = prefix + name
        out.add(path)
        base = _strip(f.annotation)[0]
        members = _union_models(base)
        for sub in (members or ([base] if _is_model(base) else [])):
            out |= key_paths(sub, path + ".")
    return out


def load_structured_text(text: str, what: str, *, fmt: str = "yaml"):
    """Parse YAML or JSON text; errors become one :class:`FileFormatError` line."""
    import json

    import yaml
    if not text.strip():
        raise FileFormatError(f"{what} is empty")
    try:
        if fmt == "json":
            return json.loads(text)
        data = yaml.safe_load(text)
        if data is None:
            raise FileFormatError(f"{what} holds no YAML document (only comments or null)")
        return data
    except FileFormatError:
        raise
    except (ValueError, RecursionError) as exc:      # JSONDecodeError; YAML's bad timestamps
        kind = "JSON" if fmt == "json" else "YAML"
        raise FileFormatError(f"{what} is not valid {kind}: {(str(exc).splitlines() or ['?'])[0]}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at_ = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise FileFormatError(f"{what} is not valid YAML: {problem}{at_}") from None


def read_text(path, what: str) -> str:
    """The text of a user file; missing/unreadable/binary files give one :class:`FileFormatError` line."""
    from pathlib import Path
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise FileFormatError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise FileFormatError(f"{what} {path} is a directory, not a file") from None
    except OSError as exc:
        raise FileFormatError(f"{what} {path} cannot be read: {exc.strerror}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{what} {path} is not UTF-8 text (byte {exc.start})") from None
