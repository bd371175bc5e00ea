"""The library's refusals as HTTP errors (backend.errors → 404, 409, 422, 503; a running
session's Busy → 409)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from fastapi import HTTPException

from backend import errors


@contextmanager
def http_errors() -> Iterator[None]:
    """The operations' exceptions as HTTP errors."""
    try:
        yield
    except errors.NotFound as exc:
        raise HTTPException(404, str(exc)) from None
    except (errors.Conflict, errors.Busy) as exc:
        raise HTTPException(409, str(exc)) from None
    except errors.Invalid as exc:
        raise HTTPException(422, str(exc)) from None
    except errors.Unavailable as exc:
        raise HTTPException(503, str(exc)) from None
