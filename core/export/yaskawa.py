"""Yaskawa INFORM job (``.JBI``): ``/JOB //NAME //POS ///NPOS ///TOOL ///POSTYPE
///RCONF``, rectangular positions ``C0000n=X,Y,Z,Rx,Ry,Rz`` in the user frame (fixed
X-Y-Z angles in degrees), ``//INST`` with ``MOVL C… V=<mm/s> PL=…`` (PL=0 at the ends).
Jobs over ``MAX_POINTS`` positions are split into parts called from a main job (zip);
the user frame (``T_base_workpiece``) is given in a comment for the controller's user
coordinate 1. Names: ≤ 32 characters, upper case."""

from __future__ import annotations

import datetime as dt

from scipy.spatial.transform import Rotation

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export._chunks import chunks, zip_files
from core.export.fanuc import wpr
from core.export.poses import poses_for
from core.path import PathFile

MAX_POINTS = 999


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    o = options
    poses = poses_for(path.p, path.n, o)
    name = safe_name(o.name, 32, upper=True)
    when = o.timestamp or dt.datetime.now(dt.UTC)
    angles = wpr(poses.R)
    Tw = o.T_base_workpiece
    uf = [*Tw[:3, 3], *wpr(Rotation.from_matrix(Tw[:3, :3]))]
    parts = chunks(len(poses), MAX_POINTS)
    files: dict[str, str] = {}

    def job(jname: str, pos: list[str], inst: list[str]) -> str:
        head = ["/JOB", f"//NAME {jname}", "//POS", f"///NPOS {len(pos)},0,0,0,0,0"]
        if pos:
            head += ["///USER 1", "///TOOL 1", "///POSTYPE USER", "///RECTAN",
                     "///RCONF 0,0,0,0,0,0,0,0", *pos]
        return "\n".join([*head, "//INST", f"///DATE {when:%Y/%m/%d %H:%M}",
                          "///COMM seamteach", "///ATTR SC,RW", "///GROUP1 RB1", "NOP",
                          "'USER FRAME 1 = " + ",".join(f"{v:.3f}" for v in uf),
                          *inst, "END", ""])

    for c, rng in enumerate(parts):
        jname = name if len(parts) == 1 else safe_name(f"{name[:28]}_{c + 1}", 32, upper=True)
        pos, inst = [], []
        for j, k in enumerate(rng):
            x, y, z = poses.p[k]
            rx, ry, rz = angles[k]
            pos.append(f"C{j:05d}={x:.3f},{y:.3f},{z:.3f},{rx:.4f},{ry:.4f},{rz:.4f}")
            pl = 0 if k in (0, len(poses) - 1) or j in (0, len(rng) - 1) else 1
            inst.append(f"MOVL C{j:05d} V={o.speed_mm_s:.1f} PL={pl}")
        files[f"{jname}.JBI"] = job(jname, pos, inst)
    if len(parts) == 1:
        return ExportResult(f"{name}.JBI", "text/plain", files[f"{name}.JBI"].encode())
    files[f"{name}.JBI"] = job(name, [], [f"CALL JOB:{n[:-4]}" for n in files])
    return ExportResult(f"{name}.zip", "application/zip", zip_files(files), (
        f"{len(poses)} points split into {len(parts)} jobs of at most {MAX_POINTS}, called "
        f"from {name}",))
