"""G-code for a gantry (``G21 G90 G17``, mm, feed in mm/min; LinuxCNC's dialect for the
blending: ``G64 P<tol>`` — the path stays within ``tol`` of the programmed one — and
``G61`` exact path for the blocks that end on a sharp corner). Positions of the tool tip
in the machine frame (the cell setup's work object ``T_base_workpiece``).

- 3-axis (``G1 X Y Z F``): the torch is the machine's −Z; approach and retract along it.
- 5-axis: A (about X) and B (about Y) rotary words, the tool direction
  v = R_x(A)·R_y(B)·(0, 0, −1), unwrapped along the path; the controller interpolates A
  and B linearly between blocks, which the targets are planned for, and must run with tool
  centre point control (RTCP/TCPM/TRAORI) so that X Y Z are the tool tip. Approach and
  retract along the tool axis of the first / last target; the corner turn is a block with
  the same X Y Z and the new A B at the reorientation feed (deg/min).
"""

from __future__ import annotations

import numpy as np

from core.export._base import ExportOptions, ExportResult, safe_name
from core.export._plan import header, plan_for
from core.export.motion import tool_angles
from core.formats.pathfile import PathFile

__all__ = ["tool_angles", "write_3axis", "write_5axis"]


def _n(v: float) -> str:
    return f"{round(float(v), 4) + 0.0:.4f}"


def _write(path: PathFile, o: ExportOptions, five_axis: bool) -> ExportResult:
    c = o.cell
    plan = plan_for(path, o, "axes" if five_axis else "position",
                    T_frame_workpiece=c.T_base_workpiece)
    name = safe_name(o.name, 40)
    p = plan.p
    ab = plan.ab_deg if plan.ab_deg is not None else np.zeros((len(p), 2))
    if five_axis:
        app, ret = plan.approach_p, plan.retract_p
    else:  # the torch is the machine's −Z
        up = np.array([0.0, 0.0, o.approach_mm])
        app, ret = p[0] + up, p[-1] + up
    f, f_app = o.speed_mm_s * 60.0, c.approach_speed_mm_s * 60.0
    blend = plan.tolerance_mm / 2
    lines = [f"( {name}: {len(p)} targets, {'5' if five_axis else '3'}-axis )",
             *(f"( {h.replace('(', '[').replace(')', ']')} )"
               for h in header(o, plan, name, "gcode5" if five_axis else "gcode")),
             "G21 G90 G17", f"G64 P{blend:g}"]
    if five_axis:
        lines.insert(1, "( X Y Z are the tool tip: run with tool centre point control )")

    def words(xyz: np.ndarray, k: int) -> str:
        s = f"X{_n(xyz[0])} Y{_n(xyz[1])} Z{_n(xyz[2])}"
        return s + (f" A{_n(ab[k, 0])} B{_n(ab[k, 1])}" if five_axis else "")

    lines.append(f"G0 {words(app, 0)}")
    lines.append(f"G61 G1 {words(p[0], 0)} F{f_app:.1f}")
    if o.weld:
        lines.append("M3 ( arc on )")
    mode = "G61"
    for k in range(1, len(p)):
        want = "G61" if plan.stop[k] else f"G64 P{blend:g}"
        prefix = "" if want == mode else want + " "
        mode = want
        if plan.reorient[k]:
            if not five_axis:
                continue  # 3 axes: the torch does not turn
            lines.append(f"{prefix}G1 {words(p[k], k)} F{c.reorient_speed_deg_s * 60:.1f}")
            lines.append(f"F{f:.1f}")
            continue
        lines.append(f"{prefix}G1 {words(p[k], k)}" + (f" F{f:.1f}" if k == 1 else ""))
    if o.weld:
        lines.append("M5 ( arc off )")
    lines.append(f"G61 G1 {words(ret, len(p) - 1)} F{f_app:.1f}")
    lines += ["M30", ""]
    ext = "5axis.nc" if five_axis else "nc"
    notes = ("arc on: M3 at the start of the seam, M5 at its end",) if o.weld else ()
    return ExportResult(f"{name}.{ext}", "text/plain", "\n".join(lines).encode(), notes, plan)


def write_3axis(path: PathFile, options: ExportOptions) -> ExportResult:
    return _write(path, options, False)


def write_5axis(path: PathFile, options: ExportOptions) -> ExportResult:
    return _write(path, options, True)
