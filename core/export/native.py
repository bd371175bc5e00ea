"""The native format: the ``seamteach-path/1`` document itself."""

from __future__ import annotations

import json

from core.export._base import ExportOptions, ExportResult, safe_name
from core.formats.pathfile import PathFile


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    return ExportResult(f"{safe_name(options.name)}.json", "application/json",
                        json.dumps(path.document, indent=1).encode())
