"""Number fields whose default and range come from a request model's JSON schema (the
one model the REST API validates with), so that the console never keeps its own copy."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from core.formats.jsonvalues import inline_refs


@dataclass(frozen=True)
class Limits:
    """A field's ``default`` and its inclusive ``lo``/``hi`` (None: unbounded); an
    exclusive bound is moved in by ``step``."""

    default: float
    lo: float | None
    hi: float | None


def _property(node: Mapping[str, Any], name: str) -> Mapping[str, Any] | None:
    """Property ``name`` of a schema node (without references), or of one of its options."""
    if name in node.get("properties", {}):
        found: Mapping[str, Any] = node["properties"][name]
        return found
    for option in node.get("oneOf", node.get("anyOf", node.get("allOf", []))):
        found_in = _property(option, name)
        if found_in is not None:
            return found_in
    return None


def limits(schema: Mapping[str, Any], dotted: str, step: float = 0.0) -> Limits:
    """The default and range of the field ``dotted`` (e.g. ``"source.device"``) of a
    pydantic model's JSON schema; KeyError naming it if the schema has no such number."""
    node: Mapping[str, Any] | None = inline_refs(schema)
    for name in dotted.split("."):
        node = None if node is None else _property(node, name)
    if node is None or "default" not in node:
        raise KeyError(f"the request model has no number field {dotted!r} with a default")
    lo = node.get("minimum")
    if lo is None and "exclusiveMinimum" in node:
        lo = node["exclusiveMinimum"] + step
    hi = node.get("maximum")
    if hi is None and "exclusiveMaximum" in node:
        hi = node["exclusiveMaximum"] - step
    return Limits(float(node["default"]), None if lo is None else float(lo),
                  None if hi is None else float(hi))


def number_field(gui: Any, label: str, schema: Mapping[str, Any], dotted: str, step: float,
                 **kwargs: Any) -> Any:
    """``gui.add_number`` with the model's default and range for ``dotted``."""
    lim = limits(schema, dotted, step)
    default: float | int = int(lim.default) if float(step).is_integer() and \
        lim.default.is_integer() else lim.default
    return gui.add_number(label, default, min=lim.lo, max=lim.hi, step=step, **kwargs)


def set_value(handle: Any, value: Any) -> None:
    """Assign a GUI input's value from the server (viser sends it to the browser).

    (viser declares ``value``'s setter apart from its getter, which mypy reads as a
    read-only property: assignments go through here, typed once.)"""
    handle.value = value
