"""FANUC TP source (``.ls``): ``/PROG /ATTR /MN /POS /END``; ``L P[n] <speed>mm/sec FINE``
at the ends and ``CNT100`` between; W/P/R are fixed X-Y-Z angles (degrees); positions in
user frame 1 and tool 1, whose values (``T_base_workpiece``, the torch TCP) the header
comments give for the controller's UFRAME[1] / UTOOL[1]. The speed is an integer in
mm/sec (rounded, at least 1). Programs over ``MAX_POINTS`` positions are split into parts
called in turn from a main program (all in one zip). Names: ≤ 36 characters, upper case.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
from scipy.spatial.transform import Rotation

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export._chunks import chunks, zip_files
from core.export.poses import poses_for
from core.path import PathFile

MAX_POINTS = 1000


def wpr(R: Rotation) -> np.ndarray:
    """W, P, R (degrees): fixed X-Y-Z angles, R = Rz(R)·Ry(P)·Rx(W), P within ±90° (one
    Euler branch throughout) and −180° written as 180° (the torch pointing straight down
    has W = ±180°: neighbours never alternate between the two)."""
    a = R.as_euler("xyz", degrees=True)
    return np.where(np.isclose(a, -180.0, atol=1e-7), 180.0, a)


def _xyzwpr(T: np.ndarray) -> str:
    w, p, r = wpr(Rotation.from_matrix(T[:3, :3]))
    x, y, z = T[:3, 3]
    return f"X {x:.3f} Y {y:.3f} Z {z:.3f} W {w:.4f} P {p:.4f} R {r:.4f}"


def _program(name: str, lines: list[str], positions: list[str], stamp: str,
             o: ExportOptions) -> str:
    mn = [f"   {i + 1}:{line}" for i, line in enumerate(lines)]
    head = [f"/PROG  {name}", "/ATTR", "OWNER\t\t= MNEDITOR;",
            'COMMENT\t\t= "seamteach";', "PROG_SIZE\t= 0;",
            f"CREATE\t\t= DATE {stamp};", f"MODIFIED\t= DATE {stamp};",
            "FILE_NAME\t= ;", "VERSION\t\t= 0;", f"LINE_COUNT\t= {len(mn)};",
            "MEMORY_SIZE\t= 0;", "PROTECT\t\t= READ_WRITE;",
            "TCD:  STACK_SIZE\t= 0,", "      TASK_PRIORITY\t= 50,", "      TIME_SLICE\t= 0,",
            "      BUSY_LAMP_OFF\t= 0,", "      ABORT_REQUEST\t= 0,", "      PAUSE_REQUEST\t= 0;",
            "DEFAULT_GROUP\t= 1,*,*,*,*;", "CONTROL_CODE\t= 00000000 00000000;", "/MN"]
    return "\n".join([*head, *mn, "/POS", *positions, "/END", ""])


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    o = options
    poses = poses_for(path.p, path.n, o)
    name = safe_name(o.name, 36, upper=True)
    when = o.timestamp or dt.datetime.now(dt.UTC)
    stamp = when.strftime("%y-%m-%d  TIME %H:%M:%S")
    speed = max(int(round(o.speed_mm_s)), 1)
    angles = wpr(poses.R)
    parts = chunks(len(poses), MAX_POINTS)
    files: dict[str, str] = {}
    for c, rng in enumerate(parts):
        pname = name if len(parts) == 1 else safe_name(f"{name[:32]}_{c + 1}", 36, upper=True)
        lines = [f"  ! UFRAME[1] = {_xyzwpr(o.T_base_workpiece)} ;",
                 f"  ! UTOOL[1] = {_xyzwpr(o.T_flange_tcp)} ;",
                 "  UFRAME_NUM=1 ;", "  UTOOL_NUM=1 ;"]
        positions = []
        for j, k in enumerate(rng):
            ends = k in (0, len(poses) - 1) or j in (0, len(rng) - 1)
            lines.append(f"L P[{j + 1}] {speed}mm/sec {'FINE' if ends else 'CNT100'}    ;")
            x, y, z = poses.p[k]
            w, p, r = angles[k]
            positions.append(
                f"P[{j + 1}]{{\n   GP1:\n\tUF : 1, UT : 1,\t\tCONFIG : 'N U T, 0, 0, 0',\n"
                f"\tX = {x:10.3f}  mm,\tY = {y:10.3f}  mm,\tZ = {z:10.3f}  mm,\n"
                f"\tW = {w:10.4f} deg,\tP = {p:10.4f} deg,\tR = {r:10.4f} deg\n}};")
        files[f"{pname}.ls"] = _program(pname, lines, positions, stamp, o)
    notes = (f"speed rounded to {speed} mm/sec (FANUC takes whole mm/sec)",) \
        if abs(speed - o.speed_mm_s) > 1e-9 else ()
    if len(parts) == 1:
        return ExportResult(f"{name}.ls", "text/plain", files[f"{name}.ls"].encode(), notes)
    main = [f"  CALL {n[:-3]} ;" for n in files]
    files[f"{name}.ls"] = _program(name, main, [], stamp, o)
    return ExportResult(f"{name}.zip", "application/zip", zip_files(files), notes + (
        f"{len(poses)} points split into {len(parts)} programs of at most {MAX_POINTS}, "
        f"called from {name}",))
