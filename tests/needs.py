"""The rule for something a test needs that is not installed: skip on a developer's
machine, fail under CI (``CI=true``: ``.ci/run`` installs everything the tests need)."""

from __future__ import annotations

import os

import pytest


def missing(what: str) -> None:
    """Skip (or, under CI, fail) a test that needs ``what``."""
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"{what} (CI=true: every test must run; .ci/run installs it)")
    pytest.skip(what)
