"""Yaskawa INFORM job (``.JBI``), a relative job in the cell setup's user frame.

``/JOB //NAME //POS ///NPOS ///USER n ///TOOL n ///POSTYPE USER ///RECTAN ///RCONF``,
rectangular positions ``C0000n=X,Y,Z,Rx,Ry,Rz`` (mm, fixed X-Y-Z angles in degrees), then
``//INST ///DATE ///COMM ///ATTR SC,RW,RJ ////FRAME USER n ///GROUP1 RB1`` (the relative
job attribute with its frame, as the public JBI generators write it). Motion: ``MOVJ``
to the approach point, ``MOVL`` along the tool axis onto the seam at the approach speed;
on the seam ``MOVL … V=<mm/s>``, ``PL=0`` at the ends and at sharp corners (the corner
turn is a ``MOVL`` to the same position with ``VR=<deg/s>``), ``PL=<n>`` (cell setup
``yaskawa_pl``) elsewhere; welding: ``ARCON ASF#(n)`` / ``ARCOF AEF#(n)``. PL levels are
distances set in the controller's parameters (S1CxG033…): the header states the largest
the planned blends allow. The home position is not written (INFORM joint positions are
in encoder pulses, which depend on the robot model; the result says so).

Jobs are split into parts called from a main job only where the cell setup gives the
controller's limit (``max_points["yaskawa"]``); a ``CALL JOB`` ends the blending (PL acts
as PL=0 at the join): the robot stops there, and the result says so.
Names: ≤ 32 characters, upper case.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
from scipy.spatial.transform import Rotation

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export._chunks import chunks, zip_files
from core.export._plan import header, plan_for
from core.export.fanuc import wpr
from core.formats.pathfile import PathFile


def _c(j: int, p: np.ndarray, a: np.ndarray) -> str:
    x, y, z = np.round(p, 3) + 0.0
    rx, ry, rz = a
    return f"C{j:05d}={x:.3f},{y:.3f},{z:.3f},{rx:.4f},{ry:.4f},{rz:.4f}"


def write(path: PathFile, options: ExportOptions) -> ExportResult:
    o, c = options, options.cell
    plan = plan_for(path, o)
    name = safe_name(o.name, 32, upper=True)
    when = o.timestamp or dt.datetime.now(dt.UTC)
    angles = wpr(plan.R)
    uf, ut = c.work_object.number, c.tool.number
    Tw, Tt = c.T_base_workpiece, c.T_flange_tcp
    frame_text = ",".join(f"{v:.3f}" for v in [*Tw[:3, 3], *wpr(Rotation.from_matrix(
        Tw[:3, :3]))])
    tool_text = ",".join(f"{v:.3f}" for v in [*Tt[:3, 3], *wpr(Rotation.from_matrix(
        Tt[:3, :3]))])
    n = len(plan)
    parts = chunks(n, c.max_points.get("yaskawa"), plan.stop)
    blends = plan.blend_mm[plan.blend_mm > 0]
    v_weld, v_app = f"V={o.speed_mm_s:.1f}", f"V={c.approach_speed_mm_s:.1f}"
    files: dict[str, str] = {}

    def job(jname: str, pos: list[str], inst: list[str], comments: list[str]) -> str:
        head = ["/JOB", f"//NAME {jname}", "//POS", f"///NPOS {len(pos)},0,0,0,0,0"]
        if pos:
            head += [f"///USER {uf}", f"///TOOL {ut}", "///POSTYPE USER", "///RECTAN",
                     "///RCONF 0,0,0,0,0,0,0,0", *pos]
        return "\n".join([*head, "//INST", f"///DATE {when:%Y/%m/%d %H:%M}",
                          "///COMM seamteach", "///ATTR SC,RW,RJ", f"////FRAME USER {uf}",
                          "///GROUP1 RB1", "NOP", *comments, *inst, "END", ""])

    for part, rng in enumerate(parts):
        first, last = part == 0, part == len(parts) - 1
        jname = name if len(parts) == 1 else safe_name(f"{name[:28]}_{part + 1}", 32,
                                                       upper=True)
        pos: list[str] = []
        inst: list[str] = []
        comments = [f"'USER FRAME {uf} = {frame_text}", f"'TOOL {ut} = {tool_text}"]
        if first:
            comments = [f"'{h}" for h in header(o, plan, name, "yaskawa")] + comments
            if len(blends):
                comments.append(f"'PL={c.yaskawa_pl} distance must not exceed "
                                f"{blends.min():g} mm")
            pos.append(_c(len(pos), plan.approach_p, wpr(plan.approach_R)))
            inst.append(f"MOVJ C{len(pos) - 1:05d} VJ={c.joint_speed_percent:.2f}")
        for j, k in enumerate(rng):
            if j == 0 and not first:
                continue
            pos.append(_c(len(pos), plan.p[k], angles[k]))
            tag = f"C{len(pos) - 1:05d}"
            if k == 0:
                inst.append(f"MOVL {tag} {v_app} PL=0")
                if o.weld:
                    inst.append(f"ARCON ASF#({c.weld.yaskawa_condition})")
                continue
            pl = 0 if plan.stop[k] or j == len(rng) - 1 else c.yaskawa_pl
            speed = f"VR={c.reorient_speed_deg_s:.1f}" if plan.reorient[k] else v_weld
            inst.append(f"MOVL {tag} {speed} PL={pl}")
        if last:
            if o.weld:
                inst.append(f"ARCOF AEF#({c.weld.yaskawa_condition})")
            pos.append(_c(len(pos), plan.retract_p, wpr(plan.retract_R)))
            inst.append(f"MOVL C{len(pos) - 1:05d} {v_app} PL=0")
        files[f"{jname}.JBI"] = job(jname, pos, inst, comments)
    notes: tuple[str, ...] = ()
    if c.home_joints_deg is not None:
        notes += ("home not written: INFORM joint positions are encoder pulses (use the "
                  "controller's home job)",)
    if o.weld:
        notes += (f"arc on: ARCON ASF#({c.weld.yaskawa_condition}) / ARCOF",)
    if len(parts) == 1:
        return ExportResult(f"{name}.JBI", "text/plain", files[f"{name}.JBI"].encode(), notes,
                            plan)
    files[f"{name}.JBI"] = job(name, [], [f"CALL JOB:{f[:-4]}" for f in files], [])
    joins = [r[-1] for r in parts[:-1]]
    return ExportResult(f"{name}.zip", "application/zip", zip_files(files), notes + (
        f"{n} targets split into {len(parts)} jobs of at most {c.max_points['yaskawa']} "
        f"(the controller's limit), called from {name}; a CALL JOB ends the blending: the "
        f"robot stops at the joins (targets {', '.join(str(j) for j in joins)})",), plan)
