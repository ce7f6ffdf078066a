"""Reference documentation of the configuration, generated from the schema's fields."""

from __future__ import annotations

import typing
from typing import Any

import tomli_w
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from pendular.config.messages import range_text
from pendular.config.schema import SECTIONS, RunConfig

__all__ = ["schema_markdown", "type_text", "default_text"]


def type_text(annotation: Any) -> str:
    """'float', 'int', 'bool', 'string', 'one of "a", "b"', 'list of float', 'list of tables'."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return "one of " + ", ".join(f'"{a}"' for a in args)
    if origin is typing.Annotated:
        return type_text(args[0])
    if origin is tuple:
        return "list of " + type_text(args[0])
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        inner = [a for a in args if a is not type(None)]
        return type_text(inner[0]) + " (optional)"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "table"
    return {float: "float", int: "int", bool: "bool", str: "string"}.get(annotation, str(annotation))


def default_text(value: Any) -> str:
    """A default as TOML writes it."""
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(default_text(v) for v in value) + "]"
    if isinstance(value, BaseModel):
        return "(table)"
    return tomli_w.dumps({"x": value}).split("=", 1)[1].strip()


def _allowed(info: FieldInfo) -> str:
    extra = dict(info.json_schema_extra or {})  # type: ignore[arg-type]
    if extra.get("lo") is not None or extra.get("hi") is not None:
        text = range_text(extra)
        return ("each in " if extra.get("items") else "") + text
    if extra.get("unit"):
        return extra["unit"]
    return ""


def schema_markdown() -> str:
    """Markdown reference of every section and key: type, default, allowed values, description."""
    lines = ["# Configuration reference", "",
             "Generated from `pendular.config.schema`. Unknown sections and keys are errors; a string never "
             "passes as a number and true/false never as a number; numbers must be finite. Angles are "
             "degrees only in `*_deg` keys.", ""]
    for name, cls in SECTIONS.items():
        top = RunConfig.model_fields[name]
        lines.append(f"## [{name}]")
        lines.append("")
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        lines.append(f"{doc}" + (" Optional section." if name == "sweep" else ""))
        lines.append("")
        lines.append("| key | type | default | allowed | description |")
        lines.append("|---|---|---|---|---|")
        for key, info in cls.model_fields.items():
            if key == "agitation":
                typ = "list of tables ([[sweep.agitation]])"
                dflt = "[]"
                allowed = "keys of [prepare], same ranges"
            else:
                typ = type_text(info.annotation)
                dflt = default_text(info.default)
                allowed = _allowed(info)
                if typ.startswith("one of "):
                    allowed, typ = typ[len("one of "):], "string"
                elif typ.startswith("list of one of "):
                    allowed, typ = "each " + typ[len("list of one of "):], "list of string"
            desc = (info.description or "").replace("|", "\\|")
            lines.append(f"| `{key}` | {typ} | `{dflt}` | {allowed.replace('|', '/')} | {desc} |")
        lines.append("")
        del top
    lines.append("Cross-checks: theta_r_deg <= theta_a_deg; network.source = packing or bed needs network.path; "
                 "liquid.distribution = bed needs network.source = bed or prepare; every output.pdf_times "
                 "<= integrator.t_end; sweep.dtheta_deg <= 85 - theta_r_deg; the wall moves at most 0.1 R+ per "
                 "Contact Dynamics step ([prepare] and every [[sweep.agitation]]); integrator.name is a "
                 "registered integrator.")
    return "\n".join(lines) + "\n"
