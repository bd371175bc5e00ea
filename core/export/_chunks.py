"""Splitting long programs for controllers that limit their size."""

from __future__ import annotations

import io
import zipfile


def chunks(n: int, limit: int) -> list[range]:
    """Index ranges of at most ``limit`` points covering 0..n; consecutive chunks share
    their boundary point so that the seam is welded without a gap."""
    if n <= limit:
        return [range(n)]
    out, start = [], 0
    while start < n - 1:
        end = min(start + limit, n)
        out.append(range(start, end))
        start = end - 1
    return out


def zip_files(files: dict[str, str]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, text in files.items():
            z.writestr(name, text)
    return buf.getvalue()
