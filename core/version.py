"""seamteach's own version (from the installed package's metadata)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version


def package_version() -> str:
    """The installed version, or ``0+unknown`` when running from a source tree."""
    try:
        return version("seamteach")
    except PackageNotFoundError:
        return "0+unknown"
