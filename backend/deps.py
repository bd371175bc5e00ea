"""FastAPI dependencies: the service objects held by the app, and authentication."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy.orm import Session, sessionmaker

from backend.settings import Settings
from backend.teaching.service import TeachingService


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_service(request: Request) -> TeachingService:
    return request.app.state.service


async def get_db(request: Request):
    factory: sessionmaker = request.app.state.sessions
    with factory() as session:
        yield session


def authorized(request: Request, settings: Settings) -> bool:
    """Does the request carry the token (always true when none is configured)?"""
    token = settings.api_token
    if not token:
        return True
    # compare bytes: headers arrive as bytes (Starlette decodes them as latin-1), the token
    # may be any Unicode (UTF-8); a non-ASCII header is just a wrong token
    header = request.headers.get("authorization", "").encode("latin-1")
    scheme, _, given = header.partition(b" ")
    return scheme.lower() == b"bearer" and secrets.compare_digest(given.strip(),
                                                                  token.encode("utf-8"))


async def require_token(request: Request, settings: Annotated[Settings, Depends(get_settings)]
                  ) -> None:
    """Mutating requests need ``Authorization: Bearer <token>`` when a token is set."""
    if not authorized(request, settings):
        raise HTTPException(401, "missing or wrong bearer token (Authorization header)",
                            headers={"WWW-Authenticate": "Bearer"})


SettingsDep = Annotated[Settings, Depends(get_settings)]
ServiceDep = Annotated[TeachingService, Depends(get_service)]
DbDep = Annotated[Session, Depends(get_db)]
Auth = Depends(require_token)
