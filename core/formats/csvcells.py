"""Cells of every CSV the project writes: text a spreadsheet would run as a formula
(a leading ``=``, ``+``, ``-``, ``@``, tab, CR or LF, or their full-width forms) gets a
leading apostrophe, as OWASP's CSV-injection advice has it; numbers are written as they
are, and so is text of numbers only (``-0.12`` or ``-0.1 0.2 0.3``: data, nothing a
spreadsheet could call)."""

from __future__ import annotations

import re
from typing import Any

#: the first characters that make a spreadsheet evaluate a cell
FORMULA_LEADS = ("=", "+", "-", "@", "\t", "\r", "\n", "\uff1d", "\uff0b", "\uff0d",
                 "\uff20")

_NUMBERS = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
                      r"( [-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)*")


def csv_cell(value: Any) -> Any:
    """``value`` as a CSV cell: text quoted when it would be a formula, None as an empty
    cell, anything else (numbers) unchanged."""
    if value is None:
        return ""
    if isinstance(value, str) and value.startswith(FORMULA_LEADS) \
            and not _NUMBERS.fullmatch(value):
        return "'" + value
    return value
