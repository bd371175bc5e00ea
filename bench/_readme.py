"""The README's generated blocks: text between a begin and an end marker, written by the
bench that measured it (never typed) and compared with its results by a test."""

from __future__ import annotations

from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def write_block(begin: str, end: str, body: str, indent: str = "") -> None:
    """Put ``body`` between the markers (each line after ``indent``: inside a list item)."""
    text = README.read_text()
    start, stop = text.index(begin) + len(begin), text.index(end)
    lines = "\n".join(indent + line if line else line for line in body.split("\n"))
    README.write_text(text[:start] + "\n" + lines + "\n" + indent + text[stop:])


def read_block(begin: str, end: str) -> str:
    """What stands between the markers now (stripped)."""
    text = README.read_text()
    return text[text.index(begin) + len(begin):text.index(end)].strip()
