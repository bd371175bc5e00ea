"""A number's allowed range, declared once beside what uses it: REST's models, the
console's fields and the command line derive theirs from it (``backend.schemas``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any


@dataclass(frozen=True)
class Bounds:
    """``lo`` (open when ``lo_open``) to ``hi``, inclusive."""

    lo: float
    hi: float
    lo_open: bool = False

    def check(self, value: float, name: str, error: type[ValueError] = ValueError) -> None:
        """``error`` naming ``name`` unless ``value`` is finite and within."""
        low_ok = value > self.lo if self.lo_open else value >= self.lo
        if not (math.isfinite(value) and low_ok and value <= self.hi):
            low = "(" if self.lo_open else "["
            raise error(f"{name}: must be within {low}{self.lo:g}, {self.hi:g}], "
                        f"got {value:g}")


def bounded(default: float, lo: float, hi: float, *, lo_open: bool = False) -> Any:
    """A dataclass field with its default and :class:`Bounds` (in its metadata)."""
    return field(default=default, metadata={"bounds": Bounds(lo, hi, lo_open)})


def check_bounds(obj: Any, prefix: str = "", error: type[ValueError] = ValueError) -> None:
    """Check every field of the dataclass ``obj`` declared with :func:`bounded`; ``error``
    names the first one out of range (``prefix`` + its name)."""
    for f in fields(obj):
        if "bounds" in f.metadata:
            f.metadata["bounds"].check(getattr(obj, f.name), prefix + f.name, error)
