"""A parameter declared once beside what uses it: its default, its unit, one sentence of
what it does and, for a number, its allowed range. REST's models, the console's fields,
the command line and ``docs/parameters.md`` derive theirs from it (``backend.schemas``,
``seamteach parameters``).

One style for every parameter set (``*Params`` an algorithm's settings, ``*Options`` one
request's choices, ``Settings`` the service): a frozen dataclass whose fields are declared
with :func:`bounded` (numbers) or :func:`param` (choices, switches, nested sets), checked in
``__post_init__`` by :func:`check_bounds`."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any


@dataclass(frozen=True)
class Bounds:
    """``lo`` (open when ``lo_open``) to ``hi``, inclusive; ``hi`` may be ``inf`` (no upper
    limit: then, and only then, an infinite value is allowed)."""

    lo: float
    hi: float
    lo_open: bool = False

    def check(self, value: float, name: str, error: type[ValueError] = ValueError) -> None:
        """``error`` naming ``name`` unless ``value`` is a number within."""
        low_ok = value > self.lo if self.lo_open else value >= self.lo
        number = not math.isnan(value) and (math.isfinite(value) or value == self.hi)
        if not (number and low_ok and value <= self.hi):
            low = "(" if self.lo_open else "["
            raise error(f"{name}: must be within {low}{self.lo:g}, {self.hi:g}], "
                        f"got {value:g}")


def bounded(default: float | None, lo: float, hi: float, *, unit: str = "", doc: str = "",
            lo_open: bool = False) -> Any:
    """A dataclass field: a number with its ``default``, range (:class:`Bounds`), ``unit``
    and ``doc`` (in its metadata). A ``None`` default or value means "off" (the ``doc``
    says so) and is not range-checked."""
    return field(default=default, metadata={"bounds": Bounds(lo, hi, lo_open), "unit": unit,
                                            "doc": doc})


def param(default: Any = MISSING, *, doc: str, unit: str = "",
          default_factory: Callable[[], Any] | None = None) -> Any:
    """A dataclass field without a range (a choice, a switch, a nested parameter set) with
    its ``default`` (or ``default_factory``), ``unit`` and ``doc``."""
    meta = {"unit": unit, "doc": doc}
    if default_factory is not None:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def check_bounds(obj: Any, prefix: str = "", error: type[ValueError] = ValueError) -> None:
    """Check every field of the dataclass ``obj`` declared with :func:`bounded`; ``error``
    names the first one out of range (``prefix`` + its name). A bool or None is no number
    to check; an integer field must hold an integer."""
    for f in fields(obj):
        if "bounds" in f.metadata:
            value = getattr(obj, f.name)
            if value is None:
                continue
            if isinstance(f.default, int) and not isinstance(f.default, bool) and \
                    not isinstance(value, int | float):
                raise error(f"{prefix}{f.name}: must be a number, got {value!r}")
            f.metadata["bounds"].check(value, prefix + f.name, error)


@dataclass(frozen=True)
class ParameterDoc:
    """One declared parameter as ``docs/parameters.md`` lists it: ``name`` (dotted below
    nested sets), ``default`` (as written), ``unit``, ``bounds`` (None: no range), ``doc``,
    and ``owner``: where it is declared (``TrackingParams.kp``)."""

    name: str
    default: str
    unit: str
    bounds: Bounds | None
    doc: str
    owner: str


def _default(f: Field[Any]) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


def is_declared(cls: type) -> bool:
    """Is every field of the dataclass ``cls`` declared with :func:`bounded` /
    :func:`param` (a doc each)?"""
    return all(f.metadata.get("doc") for f in fields(cls))


def declared(cls: type, prefix: str = "") -> list[ParameterDoc]:
    """Every parameter of the parameter set ``cls`` (a dataclass declared with
    :func:`bounded` / :func:`param`), the fields of nested parameter sets listed under
    them (``groove.window``); a nested dataclass of another kind (a cell setup: a file
    format) is one entry. ValueError naming a field declared without a ``doc``."""
    out: list[ParameterDoc] = []
    for f in fields(cls):
        if not f.metadata.get("doc"):
            raise ValueError(f"{cls.__name__}.{f.name}: declared without a doc (bounded(), "
                             "param())")
        value = _default(f)
        nested = hasattr(value, "__dataclass_fields__")
        if nested and is_declared(type(value)):
            out.extend(declared(type(value), f"{prefix}{f.name}."))
            continue
        shown = "required" if value is MISSING else \
            f"{type(value).__name__}()" if nested else repr(value)
        out.append(ParameterDoc(prefix + f.name, shown, f.metadata.get("unit", ""),
                                f.metadata.get("bounds"), f.metadata["doc"],
                                f"{cls.__name__}.{f.name}"))
    return out
