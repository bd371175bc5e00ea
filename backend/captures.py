"""Guided calibration capture (the intrinsics step): a capture session collects board
views — on the simulated sensor the twin presents the board at the next guided pose, as
an operator holding it would; from any camera a client uploads the frame (PNG) —, says
per view whether the board was found (and why not), where in the image corners have
been seen and which regions are still empty, and solves: the intrinsics with their
uncertainty, stored as a new calibration version (not activated: its change against the
one in use comes with it). Sessions live in memory (at most :data:`MAX_SESSIONS`, at
most :data:`MAX_VIEWS` views each)."""

from __future__ import annotations

import base64
import itertools
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from sqlalchemy.orm import Session

from backend import calibrations
from backend.errors import Conflict, Invalid, NotFound
from backend.teaching.service import TeachingService
from calibration.board import Chessboard, find_corners
from calibration.coverage import coverage
from calibration.errors import CalibrationError
from calibration.intrinsics import calibrate_intrinsics
from calibration.laser_planes import board_pose
from calibration.uncertainty import SEAM_REGION, uncertainty_document
from core.formats.calibfile import Calibration
from core.formats.untrusted import check_image_size

MAX_SESSIONS = 4
MAX_VIEWS = 60


@dataclass
class Capture:
    """One capture session: its board, the views (name, grey image, corners or None,
    the reason when not found), the source (``simulated``: the twin's guided poses)."""

    id: int
    board: Chessboard
    source: str
    views: list[tuple[str, np.ndarray, np.ndarray | None, str]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    _poses: list[np.ndarray] | None = None

    def status(self, calibration: Calibration) -> dict[str, Any]:
        found = [c for _, _, c, _ in self.views if c is not None]
        poses = []
        for c in found:
            try:
                poses.append(board_pose(c, self.board, calibration.camera))
            except CalibrationError:
                continue
        cov = coverage(found, calibration.camera.image_size, poses)
        return {"id": self.id, "source": self.source,
                "board": {"cols": self.board.cols, "rows": self.board.rows,
                          "square_mm": self.board.square_mm},
                "views": [{"name": n, "found": c is not None, "reason": why,
                           "corners": 0 if c is None else len(c)}
                          for n, _, c, why in self.views],
                "coverage": {"seen": cov.seen.tolist(), "counts": cov.counts.tolist(),
                             "missing": list(cov.missing), "hint": cov.hint},
                "tilts_deg": [round(t, 1) for t in cov.tilts_deg]}


class Captures:
    """The server's capture sessions."""

    def __init__(self) -> None:
        self._sessions: dict[int, Capture] = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()

    def open(self, board: Chessboard, source: str) -> Capture:
        with self._lock:
            if len(self._sessions) >= MAX_SESSIONS:
                oldest = min(self._sessions)
                del self._sessions[oldest]  # the oldest gives way
            cap = Capture(next(self._ids), board, source)
            self._sessions[cap.id] = cap
            return cap

    def get(self, capture_id: int) -> Capture:
        found = self._sessions.get(capture_id)
        if found is None:
            raise NotFound(f"no capture session {capture_id}")
        return found

    def close(self, capture_id: int) -> None:
        with self._lock:
            if self._sessions.pop(capture_id, None) is None:
                raise NotFound(f"no capture session {capture_id}")


def _decode_png(data: str, calibration: Calibration) -> np.ndarray:
    try:
        raw = base64.b64decode(data, validate=True)
    except ValueError:
        raise Invalid("image_png_base64: not base64") from None
    if raw[:8] != b"\x89PNG\r\n\x1a\n" or len(raw) < 24 or raw[12:16] != b"IHDR":
        raise Invalid("image_png_base64: not a PNG image")
    width, height = int.from_bytes(raw[16:20], "big"), int.from_bytes(raw[20:24], "big")
    try:  # the size from the header, before anything is decoded (no decompression bomb)
        check_image_size(width, height, "image_png_base64")
    except ValueError as exc:
        raise Invalid(str(exc)) from None
    img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise Invalid("image_png_base64: not an image OpenCV can read")
    if (img.shape[1], img.shape[0]) != calibration.camera.image_size:
        raise Invalid(f"image_png_base64: {img.shape[1]}×{img.shape[0]}, the camera's images "
                      f"are {calibration.camera.image_size[0]}×"
                      f"{calibration.camera.image_size[1]}")
    return img


def add_view(cap: Capture, calibration: Calibration, image_png_base64: str | None
             ) -> dict[str, Any]:
    """Add a view: the uploaded frame, or on the simulated sensor the twin's board at
    the next guided pose. Returns the session's status."""
    with cap.lock:
        if len(cap.views) >= MAX_VIEWS:
            raise Conflict(f"a capture session holds at most {MAX_VIEWS} views: solve it")
        if image_png_base64 is not None:
            img = _decode_png(image_png_base64, calibration)
        elif cap.source == "simulated":
            img = _twin_view(cap, len(cap.views))
        else:
            raise Invalid("image_png_base64: this capture's source needs the frame uploaded")
        corners = find_corners(img, cap.board)
        name = f"view {len(cap.views) + 1}"
        cap.views.append((name, img, corners.uv if corners.found else None, corners.reason))
        return cap.status(calibration)


def _twin_view(cap: Capture, k: int) -> np.ndarray:
    from core.sim.board import BoardRenderer, BoardSpec
    from core.sim.calibset import guided_poses
    from core.sim.rig import default_rig

    rig = default_rig()
    spec = BoardSpec(cap.board.cols, cap.board.rows, cap.board.square_mm)
    if cap._poses is None:
        cap._poses = guided_poses(rig, spec, MAX_VIEWS)
    pose = cap._poses[k % len(cap._poses)]
    return BoardRenderer(rig.camera, spec).render(pose, np.random.default_rng([cap.id, k]))


def solve(db: Session, service: TeachingService, path: Path, cap: Capture,
          calibration: Calibration, author: str = "") -> dict[str, Any]:
    """The intrinsics from the session's views, with their uncertainty; stored as a new
    calibration version (the rest — laser planes, hand-eye — kept from the one in use,
    with a note that they were measured with the old intrinsics), not activated."""
    with cap.lock:
        views = [(n, img) for n, img, _, _ in cap.views]
    if not views:
        raise Invalid("views: add board views first")
    try:
        result = calibrate_intrinsics(views, cap.board)
    except CalibrationError as exc:
        raise Invalid(f"views: {exc}") from None
    if result.covariance is None or result.projection is None:
        raise Invalid("views: " + "; ".join(result.warnings))
    doc = Calibration(result.camera, calibration.laser_planes, calibration.T_world_camera,
                      {**{k: v for k, v in calibration.extras.items()
                          if k not in calibrations.QUALITY_KEYS},
                       "reprojection_rms_px": round(result.rms_px, 5),
                       "intrinsics_views": len(result.views),
                       "intrinsics_view_names": [v.name for v in result.views],
                       **uncertainty_document(result.covariance, result.projection)}
                      ).to_dict()
    row = calibrations.store(db, service, path, doc, author=author,
                             note=f"guided capture {cap.id}: intrinsics from "
                             f"{len(result.views)} views", activate=False)
    w, h = result.camera.image_size
    return {"version": row.id, "rms_px": round(result.rms_px, 5),
            "views": [{"name": v.name, "rms_px": round(v.rms_px, 5)} for v in result.views],
            "rejected": result.rejected, "warnings": list(result.warnings),
            "intrinsics": {"fx": result.camera.fx, "fy": result.camera.fy,
                           "cx": result.camera.cx, "cy": result.camera.cy},
            "std": {k: result.covariance.of(k) for k in ("fx", "fy", "cx", "cy")},
            "projection_px": {"centre": round(result.projection.at(w / 2, h / 2), 5),
                              "seam": round(result.projection.worst_in(SEAM_REGION, (w, h)),
                                            5),
                              "worst": round(float(result.projection.sigma_px.max()), 5)},
            "change": calibrations.change_to_active(db, path, row),
            "notes": ["the laser planes and the hand-eye were measured with the old "
                      "intrinsics: recalibrate them"] if calibration.laser_planes else []}
