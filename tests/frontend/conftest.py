"""A real viser server on a free port (no browser) and a stand-in for a browser client
that records what the console sends it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pytest
import viser

from tests.backend.conftest import free_port


@pytest.fixture
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield srv
    srv.stop()


@dataclass
class FakeClient:
    """Records notifications and downloads (the console calls these on the client that
    clicked)."""

    notes: list[tuple[str, str, Any]] = field(default_factory=list)
    files: list[tuple[str, bytes]] = field(default_factory=list)
    client_id: int = 0

    def add_notification(self, title: str, body: str, **kwargs: Any) -> None:
        self.notes.append((title, body, kwargs.get("color")))

    def send_file_download(self, filename: str, content: bytes, *args: Any,
                           **kwargs: Any) -> None:
        self.files.append((filename, content))

    @property
    def errors(self) -> list[str]:
        return [body for _, body, color in self.notes if color == "red"]


@dataclass
class FakeEvent:
    client: FakeClient = field(default_factory=FakeClient)
    target: Any = None  # the control clicked


def open_test_panel(console, client_id: int = 1) -> tuple[Any, FakeClient]:
    """A panel as a browser gets it on connecting (on the server-wide GUI here: no
    browser), and the stand-in client it belongs to."""
    client = FakeClient(client_id=client_id)
    return console.open_panel(client, gui=console.server.gui), client
