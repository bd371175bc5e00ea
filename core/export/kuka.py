"""KUKA KRL: ``NAME.src`` (motion) and ``NAME.dat`` (the E6POS points), delivered as one
zip. Positions in mm; A, B, C are the intrinsic Z-Y-X Euler angles in degrees, unwrapped
along the path so that no neighbouring points differ by a turn; ``$BASE`` is
``T_base_workpiece``, ``$TOOL`` the torch TCP; ``$VEL.CP`` in m/s (never rounded to 0);
``$APO.CDIS`` for the approximation between the points (``C_DIS``)."""

from __future__ import annotations

import io
import zipfile

import numpy as np
from scipy.spatial.transform import Rotation

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export.poses import poses_for
from core.path import PathFile


def _abc(R: Rotation) -> np.ndarray:
    """Intrinsic Z-Y-X angles (A, B, C) in degrees, N×3 (or 3)."""
    return R.as_euler("ZYX", degrees=True)


def _frame(T: np.ndarray) -> str:
    a, b, c = _abc(Rotation.from_matrix(T[:3, :3]))
    x, y, z = T[:3, 3]
    return f"{{X {x:.4f},Y {y:.4f},Z {z:.4f},A {a:.5f},B {b:.5f},C {c:.5f}}}"


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    o = options
    poses = poses_for(path.p, path.n, o)
    name = safe_name(o.name, 24)
    abc = np.degrees(np.unwrap(np.radians(_abc(poses.R)), axis=0))
    vel = max(o.speed_mm_s / 1000.0, 1e-5)
    dat = [f"DEFDAT {name}", f"; seamteach: {len(poses)} points"]
    for k, (p, e) in enumerate(zip(poses.p, abc, strict=True)):
        dat.append(f"DECL E6POS XP{k + 1}={{X {p[0]:.4f},Y {p[1]:.4f},Z {p[2]:.4f},"
                   f"A {e[0]:.5f},B {e[1]:.5f},C {e[2]:.5f},S 6,T 27,E1 0.0,E2 0.0,E3 0.0,"
                   "E4 0.0,E5 0.0,E6 0.0}")
    dat += ["ENDDAT", ""]
    src = [f"DEF {name}()", f"; seamteach: weld speed {o.speed_mm_s:g} mm/s",
           f"$BASE = {_frame(o.T_base_workpiece)}", f"$TOOL = {_frame(o.T_flange_tcp)}",
           "$ORI_TYPE = #VAR", f"$VEL.CP = {vel:.5f}", "$APO.CDIS = 0.5"]
    if o.approach_mm > 0:
        src.append(f"LIN XP1 : {{X 0,Y 0,Z {-o.approach_mm:.3f},A 0,B 0,C 0}}")
    for k in range(len(poses)):
        src.append(f"LIN XP{k + 1}" + ("" if k in (0, len(poses) - 1) else " C_DIS"))
    if o.approach_mm > 0:
        src.append(f"LIN XP{len(poses)} : {{X 0,Y 0,Z {-o.approach_mm:.3f},A 0,B 0,C 0}}")
    src += ["END", ""]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"{name}.src", "\n".join(src))
        z.writestr(f"{name}.dat", "\n".join(dat))
    return ExportResult(f"{name}.zip", "application/zip", buf.getvalue(),
                        ("KRL .src and .dat in one zip",))
