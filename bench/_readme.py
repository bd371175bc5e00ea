"""The generated blocks of the README and of docs/: text between a begin and an end
marker, written by the bench that measured it (never typed) from its results in
``bench/results/`` and compared with them by a test (``tests/test_packaging.py``)."""

from __future__ import annotations

import json
from pathlib import Path

from _provenance import provenance

from core.formats.atomic import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RESULTS = ROOT / "bench" / "results"


def documents() -> list[Path]:
    """The files that may hold a generated block: the README and docs/*.md."""
    return [README, *sorted((ROOT / "docs").glob("*.md"))]


def holder(begin: str) -> Path:
    """The one document holding the ``begin`` marker."""
    found = [p for p in documents() if begin in p.read_text()]
    if len(found) != 1:
        raise LookupError(f"{begin!r} is in {len(found)} documents, not one: {found}")
    return found[0]


def write_block(begin: str, end: str, body: str, indent: str = "") -> None:
    """Put ``body`` between the markers (each line after ``indent``: inside a list item)."""
    path = holder(begin)
    text = path.read_text()
    start, stop = text.index(begin) + len(begin), text.index(end)
    lines = "\n".join(indent + line if line else line for line in body.split("\n"))
    path.write_text(text[:start] + "\n" + lines + "\n" + indent + text[stop:])


def read_block(begin: str, end: str) -> str:
    """What stands between the markers now (stripped)."""
    text = holder(begin).read_text()
    return text[text.index(begin) + len(begin):text.index(end)].strip()


def save(name: str, doc: dict, *, whole: bool = False) -> Path:
    """Write ``bench/results/NAME.json`` (atomically) with the ``provenance`` of the code
    it measured (:mod:`_provenance`: the commit and the hash of the modules the bench
    ran; ``whole``: the whole product, for a bench that runs a server as a process)."""
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / f"{name}.json"
    text = json.dumps({**doc, "provenance": provenance(whole=whole)}, indent=1)
    atomic_write_text(out, text + "\n")
    return out


def publish(name: str, doc: dict, body: str, indent: str = "", *, whole: bool = False
            ) -> None:
    """The results saved as ``bench/results/NAME.json`` and the block ``<!-- NAME:begin
    -->`` … written from them (``_`` in NAME written ``-`` in the markers)."""
    save(name, doc, whole=whole)
    mark = name.replace("_", "-")
    write_block(f"<!-- {mark}:begin -->", f"<!-- {mark}:end -->", body, indent)
