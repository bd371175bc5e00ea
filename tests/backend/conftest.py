"""An app on a temporary data folder (no console, no idle preview) for API tests."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings


def make_settings(tmp_path, **overrides) -> Settings:
    base = {"data_dir": tmp_path, "viser_enabled": False, "preview": False}
    base.update(overrides)
    return Settings(**base)


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(make_settings(tmp_path))) as c:
        yield c
