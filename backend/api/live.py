"""The newest frame: of the running session, else of the idle preview."""

from __future__ import annotations

from typing import Any

import cv2
from fastapi import APIRouter, HTTPException, Request, Response

from backend.deps import ServiceDep

router = APIRouter(prefix="/api/live", tags=["live"])


@router.get("")
async def live_status(request: Request, service: ServiceDep) -> dict[str, Any]:
    """The newest frame: of the running session, else of the idle preview."""
    st = service.snapshot()
    live = request.app.state.live
    live.watch()
    state = live.latest.get()
    newest = max((f for f in (state.led, state.laser) if f is not None),
                 key=lambda f: f.index, default=None)
    return {"sensor": live.kind,
            "workpiece": None if live.workpiece is None else live.workpiece.name,
            "frames": state.frames,
            "passes": state.passes, "error": state.error,
            "session": None if st is None else {"state": st.state, "frames": st.frames},
            "frame": None if newest is None else {
                "index": newest.index, "t": newest.t, "light": newest.light,
                "stage": newest.stage.tolist()}}


@router.get("/{light}.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}}})
def live_image(light: str, request: Request, service: ServiceDep) -> Response:
    if light not in ("led", "laser"):
        raise HTTPException(404, f"unknown light {light!r}; use 'led' or 'laser'")
    st = service.snapshot()
    image, index = None, -1
    if st is not None and st.state in ("running", "finishing"):
        image = st.led_image if light == "led" else st.laser_image
    if image is None:
        request.app.state.live.watch()
        frame = getattr(request.app.state.live.latest.get(), light)
        if frame is not None:
            image, index = frame.image, frame.index
    if image is None:
        raise HTTPException(503, "no frame captured yet")
    ok, png = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise HTTPException(500, "PNG encoding failed")
    return Response(png.tobytes(), media_type="image/png",
                    headers={"X-Frame-Index": str(index)})
