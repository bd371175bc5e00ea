"""Checks of values parsed from JSON (documents from files or from clients): numbers that
are finite and in range (a 400-digit integer is refused, never an overflow), integers
within 64 bits, lists of the right shape, strings that can be stored (UTF-8, no NUL), and
nesting depth. Each raises :class:`core.errors.FormatError` naming the field. And the way
back: :func:`strict_dumps` writes strict JSON (a non-finite number, which only Python's
parser takes, becomes the string ``"NaN"`` / ``"Infinity"`` / ``"-Infinity"``)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from core.errors import FormatError

#: the largest magnitude of a coordinate or length in any document (mm): 1 km
MAX_MM = 1e6
#: the deepest nesting of arrays and objects a stored document may have
MAX_DEPTH = 32


def number(x: Any, where: str, limit: float = MAX_MM) -> float:
    """A finite number (int or float, not bool) within ±``limit``."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise FormatError(f"{where}: must be a number")
    if isinstance(x, int) and abs(x) > limit:  # before float(): no overflow
        raise FormatError(f"{where}: must be within ±{limit:g}")
    v = float(x)
    if not math.isfinite(v):
        raise FormatError(f"{where}: non-finite value (NaN or infinity)")
    if abs(v) > limit:
        raise FormatError(f"{where}: must be within ±{limit:g}")
    return v


def integer(x: Any, where: str, lo: int = -(2 ** 53), hi: int = 2 ** 53) -> int:
    """An integer (not bool) within [lo, hi]."""
    if isinstance(x, bool) or not isinstance(x, int) or not lo <= x <= hi:
        raise FormatError(f"{where}: must be an integer within {lo}..{hi}")
    return int(x)


def numbers(v: Any, size: int | None, where: str, limit: float = MAX_MM) -> list[float]:
    """A list of ``size`` (any when None) numbers, each as :func:`number`."""
    if not isinstance(v, list) or (size is not None and len(v) != size):
        raise FormatError(f"{where}: must be a list of {size if size else 'some'} numbers")
    return [number(x, f"{where}[{i}]", limit) for i, x in enumerate(v)]


def text(s: Any, where: str, max_len: int = 10000) -> str:
    """A string that can be stored: valid UTF-8 (no lone surrogates), no NUL."""
    if not isinstance(s, str) or len(s) > max_len:
        raise FormatError(f"{where}: must be a string of at most {max_len} characters")
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        raise FormatError(f"{where}: not valid Unicode (a lone surrogate)") from None
    if "\x00" in s:
        raise FormatError(f"{where}: must not contain NUL characters")
    return s


def check_depth(doc: Any, where: str, max_depth: int = MAX_DEPTH) -> None:
    """Refuse nesting deeper than ``max_depth`` (iteratively: no recursion limit)."""
    stack: list[tuple[Any, int, str]] = [(doc, 1, "")]
    while stack:
        value, depth, at = stack.pop()
        if isinstance(value, dict):
            if depth > max_depth:
                raise FormatError(f"{where}{at}: nested deeper than {max_depth} levels "
                                  "(depth)")
            for k, v in value.items():
                text(k, f"{where}{at}: a key")
                stack.append((v, depth + 1, f"{at}.{k}"))
        elif isinstance(value, list):
            if depth > max_depth:
                raise FormatError(f"{where}{at}: nested deeper than {max_depth} levels "
                                  "(depth)")
            stack.extend((v, depth + 1, f"{at}[{i}]") for i, v in enumerate(value))
        elif isinstance(value, str):
            text(value, f"{where}{at} (text)", max_len=10 ** 7)


def finite_for_json(value: Any) -> Any:
    """``value`` (dicts, lists, tuples, scalars) with every non-finite float replaced by
    its name as a string: what strict JSON can carry of an echoed ``NaN``."""
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, dict):
        return {k: finite_for_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_for_json(v) for v in value]
    return value


def strict_dumps(value: Any, *, ensure_ascii: bool = False) -> str:
    """Strict JSON text of ``value`` (:func:`finite_for_json` first; ``allow_nan=False``
    so anything left that strict JSON cannot carry raises)."""
    return json.dumps(finite_for_json(value), allow_nan=False, ensure_ascii=ensure_ascii,
                      separators=(",", ":"))


def inline_refs(schema: Mapping[str, Any]) -> dict[str, Any]:
    """A JSON schema with its ``$defs`` references replaced by the definitions (and no
    ``$defs``); the schema given is not changed."""
    defs = schema.get("$defs", {})

    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith("#/$defs/"):
                return walk(defs[ref.rsplit("/", 1)[1]])
            return {k: walk(v) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    return {k: walk(v) for k, v in schema.items() if k != "$defs"}
