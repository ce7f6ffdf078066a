"""pydantic ValidationError -> one ConfigError line naming key path, value and what is allowed.

The ranges, units and choices come from the fields of :mod:`pendular.config.schema`,
so a message says e.g. ``hysteresis.theta_a_deg = 95.0 is outside the allowed
range [0, 85] deg`` and never shows pydantic's multi-line dump.
"""

from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from pendular.errors import ConfigError

__all__ = ["key_path", "field_at", "model_at", "range_text", "value_text", "error_line", "to_config_error"]

_TYPE_WORDS = {
    "float_type": "must be a number (a quoted string is not a number)",
    "int_type": "must be an integer",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
    "finite_number": "must be a finite number",
    "tuple_type": "must be a list",
    "list_type": "must be a list",
    "int_from_float": "must be an integer",
}
_BOUND_TYPES = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")


def key_path(loc: tuple[Any, ...]) -> str:
    """('output', 'pdf_times', 2) -> 'output.pdf_times[2]'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """Model classes inside an annotation (X, X | None, tuple[X, ...])."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        out.extend(_models_in(arg))
    return out


def _walk(root: type[BaseModel], loc: tuple[Any, ...]) -> tuple[type[BaseModel] | None, FieldInfo | None, bool]:
    """Follow the named parts of ``loc``: (model reached, FieldInfo of the last key, all keys known)."""
    model: type[BaseModel] | None = root
    info: FieldInfo | None = None
    for part in loc:
        if isinstance(part, int):
            continue
        if model is None or part not in model.model_fields:
            return model, None, False
        info = model.model_fields[part]
        inner = _models_in(info.annotation)
        model = inner[0] if inner else None
    return model, info, True


def field_at(root: type[BaseModel], loc: tuple[Any, ...]) -> FieldInfo | None:
    """FieldInfo of the key at ``loc`` (None if unknown)."""
    return _walk(root, loc)[1]


def model_at(root: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The section model at ``loc`` (the root for ())."""
    model, _, known = _walk(root, loc)
    return model if known else None


def _num(x: Any) -> str:
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x)
    return f"{x:g}"


def range_text(extra: dict[str, Any]) -> str:
    """'[0, 85] deg', '(0, 1]', '>= 0 R0' from a field's json_schema_extra."""
    lo, hi = extra.get("lo"), extra.get("hi")
    unit = f" {extra['unit']}" if extra.get("unit") else ""
    if lo is not None and hi is not None:
        lb = "(" if extra.get("lo_open") else "["
        rb = ")" if extra.get("hi_open") else "]"
        return f"{lb}{_num(lo)}, {_num(hi)}{rb}{unit}"
    if lo is not None:
        return f"{'>' if extra.get('lo_open') else '>='} {_num(lo)}{unit}"
    if hi is not None:
        return f"{'<' if extra.get('hi_open') else '<='} {_num(hi)}{unit}"
    return "any value"


def value_text(v: Any, limit: int = 60) -> str:
    """repr of a value, shortened to ``limit`` characters."""
    if isinstance(v, bool):
        return "true" if v else "false"
    try:
        r = repr(v)
    except RecursionError:  # pragma: no cover - a pathological nested value
        r = "<deeply nested value>"
    return r if len(r) <= limit else r[:limit - 3] + "..."


def _choices(info: FieldInfo | None) -> list[Any] | None:
    if info is None:
        return None

    def lits(a: Any) -> list[Any]:
        if typing.get_origin(a) is typing.Literal:
            return list(typing.get_args(a))
        out: list[Any] = []
        for arg in typing.get_args(a):
            out.extend(lits(arg))
        return out

    found = lits(info.annotation)
    return found or None


def error_line(err: dict[str, Any], root: type[BaseModel]) -> str:
    """One line for one pydantic error dict."""
    loc = tuple(err.get("loc", ()))
    typ = err.get("type", "")
    key = key_path(loc)
    val = err.get("input")
    if typ == "pendular_cross":
        return str(err["msg"])
    if typ == "extra_forbidden":
        model = model_at(root, loc[:-1])
        names = ", ".join(model.model_fields) if model is not None else ""
        if len(loc) == 1:
            return f"unknown section [{loc[0]}]; allowed sections: {names}"
        section = key_path(loc[:-1])
        return f"unknown key {key} = {value_text(val)}; allowed keys in [{section}]: {names}"
    info = field_at(root, loc)
    extra = dict((info.json_schema_extra or {}) if info is not None else {})  # type: ignore[arg-type]
    if typ == "pendular_value":
        return f"{key} = {value_text(val)} {err['msg']}"
    if typ in _BOUND_TYPES:
        return f"{key} = {value_text(val)} is outside the allowed range {range_text(extra)}"
    if typ in ("literal_error", "enum"):
        ch = _choices(info)
        allowed = ", ".join(repr(c) for c in ch) if ch else str(err.get("ctx", {}).get("expected", ""))
        return f"{key} = {value_text(val)} must be one of {allowed}"
    if typ in ("model_type", "dict_type", "model_attributes_type"):
        return f"{key} = {value_text(val)} must be a table of keys ([{key}])" if key else \
            f"a configuration must be a table of sections, got {value_text(val)}"
    if typ in _TYPE_WORDS:
        words = _TYPE_WORDS[typ]
        if typ in ("tuple_type", "list_type"):
            words = "must be a list (TOML array [...])"
        elif isinstance(val, bool) and typ in ("float_type", "int_type"):
            words = words.split(" (")[0] + " (true/false is not a number)"
        if typ in ("float_type", "int_type", "finite_number") and extra.get("lo") is not None:
            words += f"; allowed: {range_text(extra)}"
        return f"{key} = {value_text(val)} {words}"
    if typ == "recursion_loop":
        return f"{key}: the value is nested too deeply"
    msg = str(err.get("msg", typ)).replace("\n", " ")
    return f"{key} = {value_text(val)}: {msg}" if key else msg


def to_config_error(exc: ValidationError, root: type[BaseModel], source: str | None = None) -> ConfigError:
    """One ConfigError for a ValidationError: the first problem, and how many more there are."""
    errs = exc.errors(include_url=False)
    line = error_line(errs[0], root) if errs else "invalid configuration"
    if len(errs) > 1:
        others = sorted({key_path(tuple(e.get("loc", ()))) or "(config)" for e in errs[1:]})
        line += f" (and {len(errs) - 1} more: {', '.join(others[:5])}{', ...' if len(others) > 5 else ''})"
    if source:
        line = f"{source}: {line}"
    return ConfigError(line)
