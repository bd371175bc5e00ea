"""The server itself: health and version."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from backend.deps import ServiceDep
from core.version import package_version

router = APIRouter(prefix="/api", tags=["system"])


@router.get("/health")
async def health(request: Request, service: ServiceDep) -> dict[str, Any]:
    """The server is up; ``session_error`` reports a session that ended in error."""
    st = service.snapshot()
    live = request.app.state.live
    preview = live.latest.get()
    sensor = service.kind if st is not None and not st.finished else \
        live.kind if live.running else "none"
    return {"status": "ok", "sensor": sensor,
            "session_error": st.reason if st is not None and st.state == "error" else None,
            "error": preview.error}


@router.get("/version")
async def get_version() -> dict[str, str]:
    return {"version": package_version()}
