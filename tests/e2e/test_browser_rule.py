"""The rule for a missing browser or SDK: skip on a developer's machine, fail under CI."""

from __future__ import annotations

import pytest

from tests.needs import missing as _missing


def test_missing_browser_fails_under_ci(monkeypatch) -> None:
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        _missing("no Chromium")


def test_missing_browser_skips_elsewhere(monkeypatch) -> None:
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception):
        _missing("no Chromium")
