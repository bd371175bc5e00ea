"""Solving a capture's step: the intrinsics, the laser planes, the stage's or the robot's
hand-eye, stored as a new calibration version (not activated) with its change against the
one in use, the residuals per view and the views rejected and why."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from backend.errors import Invalid
from backend.services import calibrations
from backend.services.captures.session import Capture, View
from backend.services.teaching.service import TeachingService
from calibration.errors import CalibrationError
from calibration.hand_eye import HAND_EYE_METHODS, robot_hand_eye, robot_residuals, stage_hand_eye
from calibration.intrinsics import calibrate_intrinsics
from calibration.laser_planes import LaserPose, board_pose, calibrate_laser_planes
from calibration.uncertainty import SEAM_REGION, uncertainty_document
from core.formats.calibfile import Calibration

#: the quality keys each step writes (a step's new version drops the old ones)
STEP_KEYS: dict[str, tuple[str, ...]] = {
    "intrinsics": ("reprojection_rms_px", "intrinsics_views", "intrinsics_view_names",
                   "intrinsics_std", "residual_px", "projection_uncertainty_px"),
    "laser": ("laser_plane_rms_mm", "laser_plane_uncertainty", "laser_plane_views"),
    "stage": ("hand_eye", "hand_eye_displacement_rms_mm", "hand_eye_views"),
    "robot": ("hand_eye", "hand_eye_displacement_rms_mm", "hand_eye_views")}


def solve(db: Session, service: TeachingService, path: Path, cap: Capture,
          calibration: Calibration, author: str = "", method: str = "park"
          ) -> dict[str, Any]:
    """Solve the session's step (see the module): stored as a new calibration version
    with the other parts kept from the one in use, not activated."""
    with cap.lock:
        views = list(cap.views)
    if not views:
        raise Invalid("views: add board views first")
    solver = {"intrinsics": _solve_intrinsics, "laser": _solve_laser,
              "stage": _solve_stage, "robot": _solve_robot}[cap.step]
    try:
        doc, answer, note = solver(cap, views, calibration, method)
    except CalibrationError as exc:
        raise Invalid(f"views: {exc}") from None
    row = calibrations.store(db, service, path, doc, author=author,
                             note=f"guided capture {cap.id}: {note}", activate=False)
    return {"version": row.id, "step": cap.step, **answer,
            "change": calibrations.change_to_active(db, path, row)}


def _document(calibration: Calibration, step: str, quality: dict[str, Any], **parts: Any
              ) -> dict[str, Any]:
    """The calibration in use with the step's parts and quality keys replaced."""
    extras = {k: v for k, v in calibration.extras.items() if k not in STEP_KEYS[step]}
    return Calibration(parts.get("camera", calibration.camera),
                       parts.get("laser_planes", calibration.laser_planes),
                       parts.get("T_world_camera", calibration.T_world_camera),
                       {**extras, **quality}).to_dict()


def _rejected(views: Sequence[View]) -> dict[str, str]:
    return {v.name: f"no board: {v.reason}" for v in views if v.corners is None}


def _solve_intrinsics(cap: Capture, views: Sequence[View], calibration: Calibration,
                      _method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    result = calibrate_intrinsics([(v.name, v.image) for v in views], cap.board)
    if result.covariance is None or result.projection is None:
        raise CalibrationError("; ".join(result.warnings))
    doc = _document(calibration, "intrinsics", {
        "reprojection_rms_px": round(result.rms_px, 5),
        "intrinsics_views": len(result.views),
        "intrinsics_view_names": [v.name for v in result.views],
        **uncertainty_document(result.covariance, result.projection)},
        camera=result.camera)
    w, h = result.camera.image_size
    p = result.projection
    answer = {
        "rms_px": round(result.rms_px, 5),
        "views": [{"name": v.name, "rms_px": round(v.rms_px, 5)} for v in result.views],
        "rejected": result.rejected, "warnings": list(result.warnings),
        "intrinsics": {"fx": result.camera.fx, "fy": result.camera.fy,
                       "cx": result.camera.cx, "cy": result.camera.cy},
        "std": {k: result.covariance.of(k) for k in ("fx", "fy", "cx", "cy")},
        "projection_px": {"centre": round(p.at(w / 2, h / 2), 5),
                          "seam": round(p.worst_in(SEAM_REGION, (w, h)), 5),
                          "worst": round(float(p.sigma_px.max()), 5),
                          "needed": None if result.needed_px is None
                          else round(result.needed_px, 5)},
        "projection_map": {"u": p.u.tolist(), "v": p.v.tolist(),
                           "sigma": np.round(p.sigma_px, 5).tolist(),
                           "seam_region": list(SEAM_REGION), "image_size": [w, h]},
        "notes": ["the laser planes and the hand-eye were measured with the old "
                  "intrinsics: recalibrate them"] if calibration.laser_planes else []}
    return doc, answer, f"intrinsics from {len(result.views)} views"


def _solve_laser(cap: Capture, views: Sequence[View], calibration: Calibration,
                 _method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    poses = [LaserPose(v.name, v.image, v.name + " (laser)", v.laser) for v in views
             if v.laser is not None]
    result = calibrate_laser_planes(poses, cap.board, calibration.camera)
    quality: dict[str, Any] = {"laser_plane_rms_mm": [round(f.rms_mm, 6)
                                                      for f in result.planes],
                               "laser_plane_views": list(result.per_pose)}
    if all(f.uncertainty is not None for f in result.planes):
        quality["laser_plane_uncertainty"] = [
            {k: round(float(x), 6) for k, x in vars(f.uncertainty).items()}
            for f in result.planes]
    doc = _document(calibration, "laser", quality,
                    laser_planes=tuple(f.plane for f in result.planes))
    answer = {
        "planes": [{"normal": f.plane.normal.tolist(), "d_mm": f.plane.d,
                    "rms_mm": round(f.rms_mm, 6), "points": f.points, "rejected": f.rejected,
                    "poses": f.poses,
                    "uncertainty": None if f.uncertainty is None else
                    {k: round(float(x), 6) for k, x in vars(f.uncertainty).items()}}
                   for f in result.planes],
        "views": [{"name": n, "rms_mm": [round(x, 6) for x in r]}
                  for n, r in result.per_pose.items()],
        "rejected": result.skipped, "warnings": list(result.warnings), "notes": []}
    return doc, answer, f"laser planes from {len(result.per_pose)} poses"


def _solve_stage(cap: Capture, views: Sequence[View], calibration: Calibration,
                 _method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    found = [v for v in views if v.corners is not None and v.stage is not None]
    tools = [v for v in found if v.tool_point is not None]
    grid = [v for v in found if v.tool_point is None]
    if not tools:
        raise CalibrationError("no tool-point view: the translation needs one (touch a "
                               "board corner with the torch tip, then bring it under the "
                               "camera)")
    tool = tools[-1]
    cam = calibration.camera
    poses = [board_pose(v.corners, cap.board, cam) for v in grid]  # type: ignore[arg-type]
    assert tool.tool_point is not None and tool.corners is not None and tool.stage is not None
    result = stage_hand_eye([v.stage for v in grid], poses,  # type: ignore[misc]
                            tool.tool_point.board_point_mm, tool.tool_point.touch_stage,
                            tool.stage, board_pose(tool.corners, cap.board, cam))
    doc = _document(calibration, "stage", {
        "hand_eye": "stage rig", "hand_eye_displacement_rms_mm":
        round(result.displacement_rms_mm, 6),
        "hand_eye_views": [v.name for v in grid] + [tool.name]},
        T_world_camera=result.T_world_camera)
    rejected = _rejected(views)
    rejected.update({v.name: "an older tool-point view (the last one is used)"
                     for v in tools[:-1]})
    answer = {"T_world_camera": result.T_world_camera.tolist(),
              "displacement_rms_mm": round(result.displacement_rms_mm, 6),
              "board_rotation_deg": round(result.board_rotation_deg, 5),
              "tool_point_view": tool.name,
              "views": [{"name": v.name, "stage": v.stage.tolist(),  # type: ignore[union-attr]
                         "residual_mm": round(r, 6)}
                        for v, r in zip(grid, result.per_view_mm, strict=True)],
              "rejected": rejected, "warnings": list(result.warnings), "notes": []}
    return doc, answer, f"hand-eye (stage) from {len(grid)} views and a tool point"


def _solve_robot(cap: Capture, views: Sequence[View], calibration: Calibration,
                 method: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    if method not in HAND_EYE_METHODS:
        raise CalibrationError(f"method: one of {', '.join(HAND_EYE_METHODS)}")
    found = [v for v in views if v.corners is not None]
    missing = [v.name for v in found if v.T_base_flange is None]
    if missing:
        raise CalibrationError(f"no flange pose for {', '.join(missing)}: send the robot's "
                               "pose file")
    cam = calibration.camera
    boards = [board_pose(v.corners, cap.board, cam) for v in found]  # type: ignore[arg-type]
    flanges = [v.T_base_flange for v in found]
    T = robot_hand_eye(flanges, boards, method)  # type: ignore[arg-type]
    residuals = robot_residuals(T, flanges, boards)  # type: ignore[arg-type]
    rms = float(np.sqrt(np.mean([r[0] ** 2 for r in residuals])))
    doc = _document(calibration, "robot", {"hand_eye": f"robot flange ({method})",
                                           "hand_eye_displacement_rms_mm": round(rms, 6),
                                           "hand_eye_views": [v.name for v in found]},
                    T_world_camera=T)
    answer = {"T_flange_camera": T.tolist(), "method": method,
              "board_scatter_rms_mm": round(rms, 6),
              "views": [{"name": v.name, "residual_mm": round(mm, 6),
                         "residual_deg": round(deg, 5)}
                        for v, (mm, deg) in zip(found, residuals, strict=True)],
              "rejected": _rejected(views), "warnings": [],
              "notes": ["stored as T_world_camera: the world frame moves with the flange"]}
    return doc, answer, f"hand-eye (robot, {method}) from {len(found)} views"
