"""Field types and helpers shared by the REST models: stored text, ranges derived
from the core's declarations, the workpiece, RAPID and format names, one-line errors."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    Field,
    ValidationError,
    WithJsonSchema,
)

from core.errors import FormatError
from core.export import (
    Bounds,
    ExportError,
)
from core.export.cell import RAPID_IDENTIFIER, rapid_identifier
from core.formats.jsonvalues import text
from core.sim.workpieces import WORKPIECES, canonical_name


def _storable(v: str) -> str:
    try:
        return text(v, "text")
    except FormatError as exc:
        raise ValueError(str(exc)) from None


#: a string the database can store and give back (valid UTF-8, no NUL)
StoredStr = Annotated[str, AfterValidator(_storable)]


#: the largest row id: ids are the database's INTEGER (32-bit on PostgreSQL), so a larger
#: one is a 422, never a query the database refuses
MAX_ID = 2**31 - 1


def bounds_field(default: float, b: Bounds, **extra: Any) -> Any:
    """A pydantic ``Field`` with ``default`` and the range ``b`` (:mod:`core.bounds`)."""
    value: Any = default
    if isinstance(default, int):  # an integer field: integer bounds
        lo, hi = int(b.lo), int(b.hi)
        return Field(value, gt=lo, le=hi, **extra) if b.lo_open else \
            Field(value, ge=lo, le=hi, **extra)
    if b.lo_open:
        return Field(value, gt=b.lo, le=b.hi, allow_inf_nan=False, **extra)
    return Field(value, ge=b.lo, le=b.hi, allow_inf_nan=False, **extra)


def core_field(cls: type, name: str, **extra: Any) -> Any:
    """The pydantic ``Field`` of the core's parameter ``cls.name`` (:mod:`core.bounds`: the
    one declaration of that parameter): its default, range (:func:`bounds_field`) and
    description (the declaration's doc and unit), marked ``x-declared`` with where it is
    declared (``docs/parameters.md`` lists which requests set a parameter)."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    default: Any = f.default
    doc, unit = f.metadata.get("doc", ""), f.metadata.get("unit", "")
    extra.setdefault("description", f"{doc} ({unit})" if unit else doc)
    extra["json_schema_extra"] = {"x-declared": f"{cls.__name__}.{name}"}
    if "bounds" not in f.metadata:
        return Field(default, **extra)
    return bounds_field(default, f.metadata["bounds"], **extra)


def _workpiece(name: str) -> str:
    return canonical_name(name)  # ValueError (a 422 naming the field) for another name


#: a built-in workpiece of the simulator: the one list, core.sim.workpieces.WORKPIECES
WorkpieceName = Annotated[str, AfterValidator(_workpiece),
                          WithJsonSchema({"type": "string", "enum": list(WORKPIECES)})]


# -- robot cell and program export ---------------------------------------------------
Finite = Annotated[float, Field(allow_inf_nan=False)]


Vec3 = Annotated[list[Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]],
                 Field(min_length=3, max_length=3)]


def _rapid(value: str) -> str:
    try:
        return rapid_identifier(value, "a RAPID name")
    except ExportError as exc:
        raise ValueError(str(exc)) from None


#: a name written into an ABB program as code (core.export.cell.rapid_identifier)
RapidName = Annotated[str, Field(pattern=f"^{RAPID_IDENTIFIER}$"), AfterValidator(_rapid)]


ExportFormat = Literal["json", "csv", "abb", "kuka", "fanuc", "yaskawa", "urscript", "gcode",
                       "gcode5"]


def first_error(exc: ValidationError) -> str:
    """A validation error as one line naming the field (pydantic's ``Value error, ``
    prefix dropped: the message of a validator already says what is wrong)."""
    e = exc.errors()[0]
    msg = str(e["msg"]).removeprefix("Value error, ")
    loc = ".".join(str(x) for x in e["loc"])
    return f"{loc}: {msg}" if loc and not msg.startswith(f"{loc}:") else msg


def option_error(exc: ValidationError, options: dict[str, str]) -> str:
    """A validation error as one line naming the command-line option (``options``: the
    model's dotted field → the option) where it has one."""
    e = exc.errors()[0]
    loc = ".".join(str(x) for x in e["loc"] if str(x) not in ("simulated",))
    return f"{options.get(loc, loc)}: {e['msg']}"
