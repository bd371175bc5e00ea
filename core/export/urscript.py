"""Universal Robots URScript: ``movel`` to poses ``p[x, y, z, rx, ry, rz]`` in metres and
a rotation vector in radians, in the user frame ``T_base_workpiece`` (``pose_trans``);
``set_tcp`` for the torch."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export.poses import poses_for
from core.path import PathFile


def _p(t_mm: np.ndarray, R: Rotation) -> str:
    rv = R.as_rotvec()
    v = [*(np.asarray(t_mm) / 1000.0), *rv]
    return "p[" + ", ".join(f"{x:.7f}" for x in v) + "]"


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    o = options
    poses = poses_for(path.p, path.n, o)
    name = safe_name(o.name, 60)
    Tw, Tt = o.T_base_workpiece, o.T_flange_tcp
    v = o.speed_mm_s / 1000.0
    lines = [f"def {name}():",
             f"  # seamteach: {len(poses)} points, weld speed {o.speed_mm_s:g} mm/s",
             f"  set_tcp({_p(Tt[:3, 3], Rotation.from_matrix(Tt[:3, :3]))})",
             f"  uframe = {_p(Tw[:3, 3], Rotation.from_matrix(Tw[:3, :3]))}"]
    if o.approach_mm > 0:
        lines.append(f"  movel(pose_trans(pose_trans(uframe, {_p(poses.p[0], poses.R[0])}), "
                     f"p[0, 0, {-o.approach_mm / 1000.0:.6f}, 0, 0, 0]), a=0.5, v=0.1)")
    for k in range(len(poses)):
        r = 0.0 if k in (0, len(poses) - 1) else 0.0005
        lines.append(f"  movel(pose_trans(uframe, {_p(poses.p[k], poses.R[k])}), a=0.5, "
                     f"v={v:.5f}, r={r:g})")
    if o.approach_mm > 0:
        lines.append(f"  movel(pose_trans(pose_trans(uframe, {_p(poses.p[-1], poses.R[-1])}), "
                     f"p[0, 0, {-o.approach_mm / 1000.0:.6f}, 0, 0, 0]), a=0.5, v=0.1)")
    lines += ["end", f"{name}()", ""]
    return ExportResult(f"{name}.script", "text/plain", "\n".join(lines).encode())
