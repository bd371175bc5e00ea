"""The generated blocks of the README and of docs/: text between a begin and an end
marker, written by the bench that measured it (never typed) from its results in
``bench/results/`` and compared with them by a test (``tests/test_packaging.py``)."""

from __future__ import annotations

import json
from pathlib import Path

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


def save(name: str, doc: dict) -> Path:
    """Write ``bench/results/NAME.json``."""
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / f"{name}.json"
    out.write_text(json.dumps(doc, indent=1) + "\n")
    return out


def publish(name: str, doc: dict, body: str, indent: str = "") -> None:
    """The results saved as ``bench/results/NAME.json`` and the block ``<!-- NAME:begin
    -->`` … written from them (``_`` in NAME written ``-`` in the markers)."""
    save(name, doc)
    mark = name.replace("_", "-")
    write_block(f"<!-- {mark}:begin -->", f"<!-- {mark}:end -->", body, indent)
