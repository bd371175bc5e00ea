"""What the server's actions refuse with: one exception per kind of refusal, raised by the
teaching service and the library, mapped to HTTP codes by the routes (``backend/api/``)
and to notifications by the console's bridge."""

from __future__ import annotations


class Busy(RuntimeError):
    """A session is already running (409)."""


class NotFound(LookupError):
    """The thing asked for does not exist (404)."""


class Unavailable(RuntimeError):
    """The source cannot be opened here: no camera, no driver (503)."""


class NotReady(RuntimeError):
    """The server is still preparing what a session needs (the vision kernels): 503 with
    ``Retry-After``; the message says how far it is."""


class OutsideDataFolder(ValueError):
    """A path in a request points outside the data folder (422)."""


class Conflict(RuntimeError):
    """The request cannot be done in the current state: no session, no points yet (409)."""


class Invalid(ValueError):
    """The request's content is wrong; the message names the field (422)."""


class NameTaken(Conflict):
    """A path of that name exists: ``existing`` is its id, ``suggestion`` a free name."""

    def __init__(self, name: str, existing: int, suggestion: str) -> None:
        self.name, self.existing, self.suggestion = name, existing, suggestion
        super().__init__(f"name: '{name}' is already used by path #{existing}; choose "
                         f"another name (e.g. '{suggestion}') or replace that path "
                         "(replace: true)")
