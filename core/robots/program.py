"""A program and its check together: the export's own motion plan checked on the robot,
and the export written again with the checked configurations where the controller takes
them (so the robot runs the branch the check verified)."""

from __future__ import annotations

from dataclasses import replace

from core.export import ExportError, ExportOptions, ExportResult, export_path
from core.robots.check import ProgramCheck, check_plan
from core.robots.models import RobotModel
from core.robots.suggest import suggest

#: the formats a robot runs (G-code is a gantry's; CSV and JSON have no motion)
ROBOT_FORMATS = ("abb", "fanuc", "kuka", "urscript", "yaskawa")
#: the formats whose programs carry the arm configuration
CONFIGURED_FORMATS = ("abb", "fanuc", "kuka", "urscript")


def check_program(path: dict, fmt: str, options: ExportOptions,
                  model: RobotModel, *, with_suggestion: bool = True,
                  step_mm: float = 1.0, step_deg: float = 1.0) -> ProgramCheck:
    """The check of the ``fmt`` program of ``path`` on ``model``, with a placement
    suggestion when one is found.

    Parameters
    ----------
    path : dict
        A path document (``seamteach-path/1``, docs/formats.md; workpiece frame, mm).
    fmt : str
        The program format (a robot controller's: abb, kuka, fanuc, yaskawa, urscript).
    options : ExportOptions
        The export's choices and the cell setup.
    model : RobotModel
        The robot (its limits and speeds overridden by the cell's robot setup).
    with_suggestion : bool
        Search for a work-object placement that removes what the placement causes.
    step_mm, step_deg : float
        The sampling of the motion (mm, degrees), as :func:`core.robots.check.check_plan`.

    Returns
    -------
    ProgramCheck
        As :func:`core.robots.check.check_plan`, with the arm configuration of each
        target and the suggestion (None when none is found or asked for).
    """
    if fmt not in ROBOT_FORMATS:
        raise ExportError(f"format: {fmt} is not a robot program (one of "
                          f"{', '.join(ROBOT_FORMATS)})")
    result = export_path(path, fmt, replace(options, configurations=None))
    model = model.with_setup(options.cell.robot)
    check = check_plan(result.plan, model, cell=options.cell, speed_mm_s=options.speed_mm_s,
                       step_mm=step_mm, step_deg=step_deg)
    if with_suggestion:
        found = suggest(check, result.plan, model, cell=options.cell,
                        speed_mm_s=options.speed_mm_s)
        check = replace(check, suggestion=found)
    return check


def runs_on(model: RobotModel, fmt: str) -> bool:
    """Does ``model``'s controller run ``fmt`` programs (a user URDF: any robot format)?"""
    return fmt in CONFIGURED_FORMATS and model.controller in ("", fmt)


def export_checked(path: dict, fmt: str, options: ExportOptions,
                   model: RobotModel) -> tuple[ExportResult, ProgramCheck | None]:
    """The export of ``path`` as ``fmt``; where ``model``'s controller runs that format,
    checked first and written with the targets' configurations when every target is in
    reach (with a note saying so or why not)."""
    if not runs_on(model, fmt):
        return export_path(path, fmt, options), None
    check = check_program(path, fmt, options, model, with_suggestion=False)
    if check.configurations is None:
        result = export_path(path, fmt, replace(options, configurations=None))
        return replace(result, notes=(*result.notes, f"a target is out of reach of "
                                      f"{model.title}: the configuration is left to the "
                                      "controller")), check
    result = export_path(path, fmt, replace(options, configurations=check.configurations))
    if not check.ok:
        result = replace(result, notes=(*result.notes, f"the check on {model.title} flags "
                                        + ", ".join(check.flags)))
    return result, check
