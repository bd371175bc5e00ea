"""Playwright driving Debian's Chromium (no browser download). Without it the browser
tests skip on a developer's machine and fail under CI (CI=true)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from tests.needs import missing as _missing

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader"]


def _chromium() -> str | None:
    for candidate in (os.environ.get("SEAMTEACH_CHROMIUM"), "/usr/bin/chromium",
                      shutil.which("chromium"), shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


@pytest.fixture(scope="module")
def browser():
    """Chromium, per test module: Playwright's sync API keeps an event loop running in the
    main thread while it is open, and the suite runs in a random order (an ``asyncio.run``
    of another module's test must never find it still open)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("playwright is not installed (pip install -e '.[dev]')")
    executable = _chromium()
    if executable is None:
        _missing("no Chromium at /usr/bin/chromium (apt-get install chromium)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
