"""ABB RAPID module (``.mod``): robtargets in the work object of the workpiece.

Positions in mm, orientations as scalar-first unit quaternions with q1 ≥ 0 (RAPID's
convention), confdata [0,0,0,0] (ConfL\\Off: the controller picks the configuration along
linear moves), 9E9 for unused external axes; ``MoveL`` at the weld speed with ``fine`` at
the ends and ``z1`` zones between; tooldata for the torch TCP and wobjdata whose user frame
is ``T_base_workpiece``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export.poses import poses_for
from core.path import PathFile


def _q(R: Rotation) -> np.ndarray:
    q = R.as_quat(scalar_first=True)
    return q if q[0] >= 0 else -q


def _pose(p: np.ndarray, q: np.ndarray) -> str:
    """``[x,y,z],[q1,q2,q3,q4]`` (the inside of a pose or the start of a robtarget)."""
    return (f"[{p[0]:.4f},{p[1]:.4f},{p[2]:.4f}],"
            f"[{q[0]:.8f},{q[1]:.8f},{q[2]:.8f},{q[3]:.8f}]")


def _frame(T: np.ndarray) -> str:
    return "[" + _pose(T[:3, 3], _q(Rotation.from_matrix(T[:3, :3]))) + "]"


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    return _write(path, options, arc=False)


def write_arc(path: PathFile, options: ExportOptions) -> ExportResult:
    """The Arc variant: ``ArcLStart`` / ``ArcL`` / ``ArcLEnd`` with seamdata and welddata
    (declared with neutral values to be tuned on the controller)."""
    return _write(path, options, arc=True)


def _write(path: PathFile, options: ExportOptions, arc: bool) -> ExportResult:
    o = options
    poses = poses_for(path.p, path.n, o)
    name = safe_name(o.name, 32)
    Tw = np.asarray(o.T_base_workpiece, dtype=float)
    Tt = np.asarray(o.T_flange_tcp, dtype=float)
    lines = [f"MODULE {name}",
             f"  ! seamteach: {len(poses)} points, weld speed {o.speed_mm_s:g} mm/s, "
             f"work {o.work_deg:g} deg, travel {o.travel_deg:g} deg",
             f"  PERS tooldata tTorch := [TRUE,{_frame(Tt)},[1,[0,0,100],[1,0,0,0],0,0,0]];",
             f"  PERS wobjdata wSeam := [FALSE,TRUE,\"\",{_frame(Tw)},[[0,0,0],[1,0,0,0]]];",
             f"  CONST speeddata vWeld := [{o.speed_mm_s:.3f},500,5000,1000];"]
    if arc:
        lines += ["  PERS seamdata sm1 := [0,0,[0,0,0,0,0,0,0,0,0],0,0,0,0,0,[0,0,0,0,0,0,0,0,0],"
                  "0,0,[0,0,0,0,0,0,0,0,0],0,0,[0,0,0,0,0,0,0,0,0]];",
                  f"  PERS welddata wd1 := [{o.speed_mm_s:.3f},0,[0,0,0,0,0,0,0,0,0],"
                  "[0,0,0,0,0,0,0,0,0]];"]
    ext = "[9E9,9E9,9E9,9E9,9E9,9E9]"
    for k in range(len(poses)):
        q = _q(poses.R[k])
        lines.append(f"  CONST robtarget p{k} := [{_pose(poses.p[k], q)},[0,0,0,0],{ext}];")
    approach = o.approach_mm
    lines += ["", "  PROC main()", "    ConfL\\Off;"]
    if approach > 0:  # approach and retract along the tool axis
        lines.append(f"    MoveL RelTool(p0,0,0,-{approach:.3f}), v100, z5, tTorch\\WObj:=wSeam;")
    for k in range(len(poses)):
        zone = "fine" if k in (0, len(poses) - 1) else "z1"
        if not arc:
            lines.append(f"    MoveL p{k}, vWeld, {zone}, tTorch\\WObj:=wSeam;")
            continue
        inst = "ArcLStart" if k == 0 else "ArcLEnd" if k == len(poses) - 1 else "ArcL"
        lines.append(f"    {inst} p{k}, vWeld, sm1, wd1, {zone}, tTorch\\WObj:=wSeam;")
    last = len(poses) - 1
    if approach > 0:
        lines.append(f"    MoveL RelTool(p{last},0,0,-{approach:.3f}), v100, z5, "
                     "tTorch\\WObj:=wSeam;")
    lines += ["    ConfL\\On;", "  ENDPROC", "ENDMODULE", ""]
    return ExportResult(f"{name}.mod", "text/plain", "\n".join(lines).encode())
