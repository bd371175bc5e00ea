"""What every robot writer shares: the motion plan of an export and its header."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from core.export._base import ExportOptions, comment_text
from core.export.motion import Interpolation, MotionPlan, plan_motion, summary_sentence
from core.export.poses import torch_frames
from core.formats.pathfile import PathFile


def plan_for(path: PathFile, o: ExportOptions, interpolation: Interpolation = "slerp",
             T_frame_workpiece: np.ndarray | None = None) -> MotionPlan:
    """The export's targets (workpiece frame, or ``T_frame_workpiece``'s frame)."""
    frames = torch_frames(path.p, path.n, work_deg=o.work_deg, travel_deg=o.travel_deg,
                          kink_deg=2.0 * o.orientation_tolerance_deg)
    return plan_motion(frames, tolerance_mm=o.chord_tolerance_mm,
                       orientation_tolerance_deg=o.orientation_tolerance_deg,
                       approach_mm=o.approach_mm, interpolation=interpolation,
                       T_frame_workpiece=T_frame_workpiece)


def _pose_text(T: np.ndarray) -> str:
    q = Rotation.from_matrix(T[:3, :3]).as_quat(scalar_first=True)
    q = q if q[0] >= 0 else -q
    x, y, z = T[:3, 3]
    return (f"[{x:.3f}, {y:.3f}, {z:.3f}] mm, quaternion wxyz "
            f"[{q[0]:.6f}, {q[1]:.6f}, {q[2]:.6f}, {q[3]:.6f}]")


def header(o: ExportOptions, plan: MotionPlan, name: str, fmt: str) -> list[str]:
    """The program's summary and cell setup, as comment lines (without the marker), each
    safe inside one comment of ``fmt`` (:func:`core.export._base.comment_text`: free text
    such as the controller's name never becomes code)."""
    s = plan.summary(o.speed_mm_s, o.cell.reorient_speed_deg_s)
    c = o.cell
    version = "(not stored)" if o.cell_version is None else f"version {o.cell_version}"
    home = "none" if c.home_joints_deg is None else \
        "[" + ", ".join(f"{v:g}" for v in c.home_joints_deg) + "] deg"
    controller = c.controllers.get(fmt)
    lines = [f"seamteach program {name}: {summary_sentence(s)}",
             f"weld {s['length_mm']:.1f} mm at {o.speed_mm_s:g} mm/s: {s['duration_s']:.1f} s;"
             f" tolerance {plan.tolerance_mm:g} mm, {plan.orientation_tolerance_deg:g} deg",
             f"torch: work {o.work_deg:g} deg, travel {o.travel_deg:g} deg (push > 0); "
             + ("WELD ON" if o.weld else "dry run (arc off)"),
             f"approach/retract {o.approach_mm:g} mm along the tool axis at "
             f"{c.approach_speed_mm_s:g} mm/s",
             f"cell setup {version}: tool {c.tool.number} TCP {_pose_text(c.T_flange_tcp)}, "
             f"{c.tool.mass_kg:g} kg",
             f"work object {c.work_object.number}: {_pose_text(c.T_base_workpiece)}; "
             f"home {home}"]
    if o.calibration:
        lines.append(f"taught with calibration {o.calibration}")
    if controller:
        lines.append(f"controller: {controller}")
    if o.configurations is not None:
        lines.append(f"arm configuration of every target as checked on "
                     f"{o.configurations.robot} (seamteach program check)")
    return [comment_text(line, fmt) for line in lines]


def wrap180(deg: np.ndarray) -> np.ndarray:
    """Angles (degrees) in (−180, 180]: −180 written as 180, and no −0."""
    a = (np.asarray(deg, float) + 180.0) % 360.0 - 180.0
    a = np.where(a <= -180.0 + 1e-7, 180.0, a)
    return a + 0.0
